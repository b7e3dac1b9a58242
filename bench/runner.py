"""Runs a list of case × repeat jobs on an executor and writes every result as it ends.

Executors (docs/architecture.md, "Executors"):
- ``serial``: one isolated worker process, jobs one after another (the quietest numbers);
- ``process``: N isolated worker processes (default: the core count), one thread each here;
- ``dask``: a Dask cluster (``--scheduler`` or a local one); each Dask worker keeps its own isolated
  worker subprocess, so a crash or a hang is still a row, not a lost task.
Every worker is single-threaded for BLAS/OpenMP (bench/worker.py sets the variables).

Noise at the source (docs/gate.md, "Noise at the source"): each row records the worker process
that ran it (``worker``: its pid); a case's repeats are spread over two worker *generations*
— the rounds before the middle run in one process, the rest in a fresh one
(:func:`generation`) — so a process's own luck (memory layout, the core it lands on) reaches
half of a case's repeats, which the median looks past, not all of them; and on a machine with
three cores or more each worker is pinned to a core of its own and the parent kept off them
(``os.sched_setaffinity``, :func:`placement`).
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time
from dataclasses import dataclass

from .case import CaseResult, CaseSpec, base_row
from .progress import Progress
from .results import RunWriter
from .worker import WorkerDied, WorkerProc, WorkerTimeout


@dataclass
class ExecutorInfo:
    executor: str
    workers: int
    scheduler: str = ""
    processes: dict | None = None  # how workers were placed: pinning, generations


#: measurement switches (scripts/bench_noise_source.py compares runs with and without):
#: TRAJBENCH_GENERATIONS=1 keeps one worker process per case's repeats, TRAJBENCH_PIN=0 never
#: pins
GENERATIONS_VAR, PIN_VAR = "TRAJBENCH_GENERATIONS", "TRAJBENCH_PIN"


def generation(repeat: int, repeats: int) -> int:
    """The worker generation of round ``repeat`` of ``repeats``: 0 for the first half of the
    rounds, 1 for the rest (a fresh process): every case with two repeats or more runs in two
    worker processes at least (one with ``TRAJBENCH_GENERATIONS=1``)."""
    if os.environ.get(GENERATIONS_VAR) == "1":
        return 0
    return 0 if repeats < 2 or repeat < math.ceil(repeats / 2) else 1


def placement(n: int, cores: set | None = None) -> tuple[int | None, list]:
    """(the parent's core, each of the ``n`` workers' core) when pinning applies: three
    usable cores or more (``os.sched_getaffinity``); the parent on the first, the workers
    round-robin on the others. (None, [None] * n) otherwise: with two cores, pinning would
    put a worker and the parent's bookkeeping on one core, or leave none for the machine."""
    try:
        avail = sorted(cores if cores is not None else os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return None, [None] * n
    if len(avail) < 3 or os.environ.get(PIN_VAR) == "0":
        return None, [None] * n
    rest = avail[1:]
    return avail[0], [rest[i % len(rest)] for i in range(n)]


def failure_result(spec: CaseSpec, run_id: str, status: str, message: str) -> CaseResult:
    from .case import _one_line

    try:
        label = spec.method_label
    except Exception:
        label = spec.method
    row = base_row(spec, run_id, label)
    row.update(status=status, message=_one_line(message), worker="")
    return CaseResult(row)


class TimedOut:
    """Cases that timed out once: their later repeats are recorded as skipped, not run again."""

    def __init__(self, known: dict[tuple, int] | None = None):
        self._keys: dict[tuple, int] = dict(known or {})  # resume: what the run already saw
        self._lock = threading.Lock()

    def note(self, spec: CaseSpec, res: CaseResult) -> None:
        if res.row.get("status") == "timeout":
            with self._lock:
                self._keys.setdefault(spec.key, spec.repeat)

    def skip(self, spec: CaseSpec, run_id: str) -> CaseResult | None:
        with self._lock:
            first = self._keys.get(spec.key)
        if first is None:
            return None
        return failure_result(
            spec,
            run_id,
            "skipped",
            f"not repeated: repeat {first} timed out after {spec.time_limit:g} s",
        )


def run_job(
    wp_holder: list,
    spec: CaseSpec,
    run_id: str,
    timed_out: TimedOut | None = None,
    gen: int | None = None,
    core: int | None = None,
) -> CaseResult:
    """Run one job on the worker in ``wp_holder[0]`` (replaced when it dies or hangs, and by
    a fresh one when ``gen``, the job's worker generation, differs from the worker's);
    ``core``: pin a new worker to it."""
    if timed_out is not None:
        skipped = timed_out.skip(spec, run_id)
        if skipped is not None:
            return skipped
        res = run_job(wp_holder, spec, run_id, None, gen, core)
        timed_out.note(spec, res)
        return res
    wp = wp_holder[0]
    if wp is not None and gen is not None and getattr(wp, "generation", gen) != gen:
        wp.close()
        wp_holder[0] = wp = None
    if wp is None or not wp.alive():
        wp_holder[0] = WorkerProc(core=core)
    wp = wp_holder[0]
    if gen is not None and not hasattr(wp, "generation"):
        wp.generation = gen
    t0 = time.perf_counter()
    pid = wp.proc.pid
    try:
        return wp.run((spec, run_id), spec.time_limit)
    except WorkerTimeout:
        wp.close()
        wp_holder[0] = None
        res = failure_result(
            spec,
            run_id,
            "timeout",
            f"no result after {spec.time_limit:g} s; worker killed and replaced",
        )
    except WorkerDied:
        desc = wp.exit_description()
        wp.close()
        wp_holder[0] = None
        res = failure_result(spec, run_id, "crash", f"{desc} during the case")
    res.row["wall_time_s"] = time.perf_counter() - t0
    res.row["worker"] = pid
    return res


def by_instance(jobs: list[CaseSpec]) -> list[list[CaseSpec]]:
    """Jobs grouped by instance and round (the repeat index), rounds in order: a worker caches
    the instances it has built, and a case's repeats run in different rounds (see
    :func:`in_rounds`)."""
    groups: dict[tuple, list[CaseSpec]] = {}
    for j in jobs:
        groups.setdefault((j.repeat, j.family, j.instance, j.params), []).append(j)
    return [groups[k] for k in sorted(groups, key=lambda k: k[0])]


def in_rounds(bundles: list[list[CaseSpec]]) -> list[list[CaseSpec]]:
    """Bundles round by round, the largest first within a round.

    Repeat r of every case runs in round r, so a case's repeats are spread over the whole run
    rather than back to back: a few seconds in which the machine is slower (a neighbour's
    burst, a lower clock) reach one repeat of the cases running then, which the median over
    the repeats ignores, instead of every repeat of a few cases (measured: two runs of
    unchanged code, 21 of one instance's cases ×1.5–1.9 slower in one of them). asv's
    interleaved rounds and pyperf's several processes answer the same noise.
    """
    return sorted(bundles, key=lambda b: (b[0].repeat, -len(b)))


class _Bundles:
    """Jobs grouped by instance and round (:func:`in_rounds`), so a worker builds each
    instance once per round at most (its cache is per process).

    A thread keeps drawing from its own bundle; an idle thread takes the next unstarted bundle
    (rounds in order, the largest first), and when none is left it steals from the end of the
    fullest running one.
    """

    def __init__(self, jobs: list[CaseSpec]):
        self.unstarted = in_rounds(by_instance(jobs))
        self.running: list[list[CaseSpec]] = []
        self.lock = threading.Lock()

    def next(self, mine: list | None) -> tuple[CaseSpec | None, list | None]:
        with self.lock:
            if mine:
                return mine.pop(0), mine
            if self.unstarted:
                b = self.unstarted.pop(0)
                self.running.append(b)
                return b.pop(0), b
            self.running = [b for b in self.running if b]
            if self.running:
                victim = max(self.running, key=len)
                return victim.pop(), None
            return None, None


_PRESTARTED: list[WorkerProc] = []


def prestart_workers(n: int) -> None:
    """Start ``n`` workers now, so their imports overlap the parent's suite expansion."""
    while len(_PRESTARTED) < n:
        _PRESTARTED.append(WorkerProc())


def discard_prestarted() -> None:
    while _PRESTARTED:
        _PRESTARTED.pop().kill()


def _repeats(jobs: list[CaseSpec]) -> dict:
    """{case key: its number of repeats} (the largest repeat index + 1)."""
    out: dict = {}
    for j in jobs:
        k = (j.family, j.instance, j.method, j.backend, j.settings, j.params)
        out[k] = max(out.get(k, 0), j.repeat + 1)
    return out


def _gen(spec: CaseSpec, reps: dict) -> int:
    k = (spec.family, spec.instance, spec.method, spec.backend, spec.settings, spec.params)
    return generation(spec.repeat, reps.get(k, 1))


def _thread_pool(
    jobs: list[CaseSpec],
    run_id: str,
    n: int,
    sink,
    known_timeouts: dict | None = None,
    info: ExecutorInfo | None = None,
    all_jobs: list[CaseSpec] | None = None,
) -> None:
    bundles = _Bundles(jobs)
    timed_out = TimedOut(known_timeouts)
    done: queue.Queue = queue.Queue()
    reps = _repeats(all_jobs or jobs)
    parent_core, cores = placement(max(1, n))
    pinned = parent_core is not None
    before = os.sched_getaffinity(0) if pinned else None
    if pinned:
        try:
            os.sched_setaffinity(0, {parent_core})  # the parent's threads, off the workers'
        except OSError:
            pinned, cores = False, [None] * max(1, n)
    spare = [_PRESTARTED.pop() for _ in range(min(n, len(_PRESTARTED)))]
    discard_prestarted()
    for i, wp in enumerate(spare):
        wp.generation = 0
        if cores[i] is not None:
            try:
                os.sched_setaffinity(wp.proc.pid, {cores[i]})
                wp.core = cores[i]
            except OSError:
                pass
    if info is not None:
        info.processes = {
            "pinned": pinned,
            "parent_core": parent_core,
            "worker_cores": cores if pinned else [],
            "generations": 2
            if max(reps.values(), default=1) >= 2 and os.environ.get(GENERATIONS_VAR) != "1"
            else 1,
            "rule": "a case's rounds before the middle run in one worker process, the rest in "
            "a fresh one; each row's 'worker' column names its process"
            + ("; workers pinned to their cores, the parent kept off them" if pinned else ""),
        }

    def loop(i: int):
        holder = [spare.pop() if spare else None]
        mine = None
        try:
            while True:
                spec, mine = bundles.next(mine)
                if spec is None:
                    return
                done.put(run_job(holder, spec, run_id, timed_out, _gen(spec, reps), cores[i]))
        finally:
            if holder[0] is not None:
                holder[0].close()
            done.put(None)

    threads = [threading.Thread(target=loop, args=(i,), daemon=True) for i in range(max(1, n))]
    for t in threads:
        t.start()
    finished = 0
    try:
        while finished < len(threads):
            item = done.get()
            if item is None:
                finished += 1
            else:
                sink(item)
    finally:
        if before is not None:
            try:
                os.sched_setaffinity(0, before)
            except OSError:
                pass


# ---------------------------------------------------------------- dask

_DASK_LOCAL = threading.local()  # one isolated worker subprocess per Dask worker thread


def _dask_task(specs: list[CaseSpec], run_id: str, gens: list | None = None) -> list[CaseResult]:
    """A chunk of one instance's jobs, in order, on this Dask thread's isolated worker (a
    fresh one when the chunk's worker generation changes, ``gens``)."""
    holder = getattr(_DASK_LOCAL, "holder", None)
    if holder is None:
        holder = _DASK_LOCAL.holder = [None]
    timed_out = TimedOut()  # a chunk holds one round: the parent skips later repeats
    gens = gens or [None] * len(specs)
    return [run_job(holder, spec, run_id, timed_out, g) for spec, g in zip(specs, gens)]


def _chunks(jobs: list[CaseSpec], slots: int) -> list[list[CaseSpec]]:
    """Jobs grouped by instance and round (one build per worker), cut so there are enough to
    balance; rounds in order (:func:`in_rounds`)."""
    size = max(1, min(16, len(jobs) // (6 * max(1, slots))))
    out = [g[i : i + size] for g in by_instance(jobs) for i in range(0, len(g), size)]
    return in_rounds(out)


def _dask_client(n: int, scheduler: str | None):
    """(client, cluster or None, worker count); bad addresses and empty clusters are InputError."""
    from .registry import InputError

    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError(
            "--executor dask needs the 'dask' extra: pip install -e '.[dask]'"
        ) from None
    if scheduler:
        scheduler = scheduler_address(scheduler)
        security = _tls_security(scheduler) if scheduler.startswith("tls://") else None
        try:
            client = Client(scheduler, timeout="20s", security=security)
        except (OSError, TimeoutError, ValueError) as e:
            raise InputError(
                f"cannot connect to the Dask scheduler at '{scheduler}': "
                f"{type(e).__name__}: {' '.join(str(e).split())[:200]} "
                "(expected tcp://HOST:PORT or tls://HOST:PORT of a running 'dask scheduler')"
            ) from None
        try:
            client.wait_for_workers(1, timeout=60)
        except (TimeoutError, OSError):
            client.close()
            raise InputError(
                f"the Dask scheduler at '{scheduler}' has no workers (start one "
                f"with: dask worker {scheduler} --nthreads 1)"
            ) from None
        workers = client.scheduler_info(n_workers=-1).get("workers", {})
        return client, None, sum(int(w.get("nthreads", 1)) for w in workers.values()) or 1
    # processes, one thread each; non-daemonic so the worker may own subprocesses
    dask.config.set({"distributed.worker.daemon": False})
    cluster = LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50
    )
    client = Client(cluster)
    return client, cluster, n


def scheduler_address(scheduler: str) -> str:
    """``--scheduler`` as a full address (HOST:PORT means tcp://); InputError for another
    scheme, or for tls:// without Dask's TLS configuration (checked before anything runs)."""
    from .registry import InputError

    if "://" not in scheduler:
        scheduler = "tcp://" + scheduler
    scheme = scheduler.split("://", 1)[0]
    if scheme not in ("tcp", "tls"):
        raise InputError(
            f"--scheduler '{scheduler}': accepted are tcp://HOST:PORT and tls://HOST:PORT"
        )
    if scheme == "tls":
        try:
            _tls_security(scheduler)
        except ImportError:
            raise InputError(
                "--executor dask needs the 'dask' extra: pip install -e '.[dask]'"
            ) from None
    return scheduler


def _tls_security(scheduler: str):
    """Dask's security object from its own configuration (``distributed.comm.tls.ca-file``,
    ``.client.cert``, ``.client.key``: a Dask YAML config file or the matching
    ``DASK_DISTRIBUTED__COMM__TLS__*`` variables, README); InputError when any is missing."""
    from distributed.security import Security

    from .registry import InputError

    sec = Security()
    missing = [
        name
        for name, v in (
            ("ca-file", sec.tls_ca_file),
            ("client.cert", sec.tls_client_cert),
            ("client.key", sec.tls_client_key),
        )
        if not v
    ]
    if missing:
        raise InputError(
            f"--scheduler {scheduler} needs Dask's TLS configuration: distributed.comm.tls."
            + ", distributed.comm.tls.".join(missing)
            + " not set (a Dask config file, or DASK_DISTRIBUTED__COMM__TLS__CA_FILE, "
            "..._CLIENT__CERT, ..._CLIENT__KEY; see the README)"
        )
    return sec


def _dask_pool(
    jobs,
    run_id,
    n,
    scheduler,
    sink,
    info: ExecutorInfo,
    known_timeouts: dict | None = None,
    all_jobs: list | None = None,
) -> None:
    from distributed import as_completed

    client, cluster, slots = _dask_client(n, scheduler)
    try:
        info.scheduler = scheduler or f"local cluster {client.scheduler.address}"
        info.workers = slots
        # bounded in-flight submissions keep the scheduler small and results streaming
        pending = _chunks(jobs, slots)[::-1]
        by_key: dict[str, list[CaseSpec]] = {}

        timed_out = TimedOut(known_timeouts)
        reps = _repeats(all_jobs or jobs)
        info.processes = {"pinned": False, "generations": 2 if max(reps.values(), default=1)
                          >= 2 else 1}  # fmt: skip

        def submit():
            chunk = pending.pop()
            for spec in [j for j in chunk if timed_out.skip(j, run_id) is not None]:
                chunk.remove(spec)
                sink(timed_out.skip(spec, run_id))
            key = f"trajbench-{run_id}-{len(pending)}-{time.monotonic_ns()}"
            by_key[key] = chunk
            gens = [_gen(j, reps) for j in chunk]
            return client.submit(_dask_task, chunk, run_id, gens, pure=False, key=key)

        ac = as_completed([submit() for _ in range(min(len(pending), 2 * slots))])
        for fut in ac:
            chunk = by_key.pop(fut.key)
            try:
                results = fut.result()
            except Exception as e:  # the Dask worker itself died: isolation at this level too
                results = [
                    failure_result(
                        spec, run_id, "crash", f"dask task lost: {type(e).__name__}: {e}"
                    )
                    for spec in chunk
                ]
            fut.release()
            if pending:
                ac.add(submit())
            for spec, res in zip(chunk, results):
                timed_out.note(spec, res)
                sink(res)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------- entry point


def execute_jobs(
    jobs: list[CaseSpec],
    run_id: str,
    writer: RunWriter,
    executor: str,
    workers: int | None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    on_result=None,
) -> ExecutorInfo:
    """Run the jobs not yet in ``writer.done``; every result is written as soon as it ends."""
    todo = [j for j in jobs if (tuple(str(x) for x in j.key), j.repeat) not in writer.done]
    n = 1 if executor == "serial" else (workers or os.cpu_count() or 1)
    info = ExecutorInfo(executor, n, scheduler or "")
    progress = progress or Progress(len(jobs), len(jobs) - len(todo))

    def sink(res: CaseResult) -> None:
        writer.write(res)
        progress.update(res.row)
        if on_result is not None:
            on_result(res)

    if executor in ("serial", "process"):
        _thread_pool(todo, run_id, n, sink, writer.timed_out, info, jobs)
    elif executor == "dask":
        _dask_pool(todo, run_id, n, scheduler, sink, info, writer.timed_out, jobs)
    else:
        from .registry import InputError

        raise InputError(f"unknown executor '{executor}'; accepted: serial, process, dask")
    progress.finish()
    return info
