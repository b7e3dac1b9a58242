"""Runs a list of case × repeat jobs on an executor and writes every result as it ends.

Executors (DESIGN.md §6–7):
- ``serial``: one isolated worker process, jobs one after another (the quietest numbers);
- ``process``: N isolated worker processes (default: the core count), one thread each here;
- ``dask``: a Dask cluster (``--scheduler`` or a local one); each Dask worker keeps its own isolated
  worker subprocess, so a crash or a hang is still a row, not a lost task.
Every worker is single-threaded for BLAS/OpenMP (bench/worker.py sets the variables).
"""

from __future__ import annotations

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


def failure_result(spec: CaseSpec, run_id: str, status: str, message: str) -> CaseResult:
    from .case import _one_line

    try:
        label = spec.method_label
    except Exception:
        label = spec.method
    row = base_row(spec, run_id, label)
    row.update(status=status, message=_one_line(message))
    return CaseResult(row)


def run_job(wp_holder: list, spec: CaseSpec, run_id: str) -> CaseResult:
    """Run one job on the worker in ``wp_holder[0]`` (replaced when it dies or hangs)."""
    if wp_holder[0] is None or not wp_holder[0].alive():
        wp_holder[0] = WorkerProc()
    wp = wp_holder[0]
    t0 = time.perf_counter()
    try:
        return wp.run((spec, run_id), spec.time_limit)
    except WorkerTimeout:
        wp.close()
        wp_holder[0] = None
        res = failure_result(spec, run_id, "timeout",
                             f"no result after {spec.time_limit:g} s; worker killed and replaced")
    except WorkerDied:
        desc = wp.exit_description()
        wp.close()
        wp_holder[0] = None
        res = failure_result(spec, run_id, "crash", f"{desc} during the case")
    res.row["wall_time_s"] = time.perf_counter() - t0
    return res


class _Bundles:
    """Jobs grouped by instance, so a worker builds each instance once (its cache is per process).

    A thread keeps drawing from its own bundle; an idle thread takes the largest unstarted
    bundle, and when none is left it steals from the end of the fullest running one.
    """

    def __init__(self, jobs: list[CaseSpec]):
        groups: dict[tuple, list[CaseSpec]] = {}
        for j in jobs:
            groups.setdefault((j.family, j.instance, j.params), []).append(j)
        self.unstarted = sorted(groups.values(), key=len, reverse=True)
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


def _thread_pool(jobs: list[CaseSpec], run_id: str, n: int, sink) -> None:
    bundles = _Bundles(jobs)
    done: queue.Queue = queue.Queue()
    spare = [_PRESTARTED.pop() for _ in range(min(n, len(_PRESTARTED)))]
    discard_prestarted()

    def loop():
        holder = [spare.pop() if spare else None]
        mine = None
        try:
            while True:
                spec, mine = bundles.next(mine)
                if spec is None:
                    return
                done.put(run_job(holder, spec, run_id))
        finally:
            if holder[0] is not None:
                holder[0].close()
            done.put(None)

    threads = [threading.Thread(target=loop, daemon=True) for _ in range(max(1, n))]
    for t in threads:
        t.start()
    finished = 0
    while finished < len(threads):
        item = done.get()
        if item is None:
            finished += 1
        else:
            sink(item)


# ---------------------------------------------------------------- dask

_DASK_LOCAL = threading.local()  # one isolated worker subprocess per Dask worker thread


def _dask_task(spec: CaseSpec, run_id: str) -> CaseResult:
    holder = getattr(_DASK_LOCAL, "holder", None)
    if holder is None:
        holder = _DASK_LOCAL.holder = [None]
    return run_job(holder, spec, run_id)


def _dask_client(n: int, scheduler: str | None):
    """(client, cluster or None, worker count); bad addresses and empty clusters are InputError."""
    from .registry import InputError

    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--executor dask needs the 'dask' extra: pip install -e '.[dask]'") \
            from None
    if scheduler:
        if "://" not in scheduler:
            scheduler = "tcp://" + scheduler
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as e:
            raise InputError(f"cannot connect to the Dask scheduler at '{scheduler}': "
                             f"{type(e).__name__}: {' '.join(str(e).split())[:200]} "
                             "(expected tcp://HOST:PORT of a running 'dask scheduler')") from None
        try:
            client.wait_for_workers(1, timeout=60)
        except (TimeoutError, OSError):
            client.close()
            raise InputError(f"the Dask scheduler at '{scheduler}' has no workers (start one "
                             f"with: dask worker {scheduler} --nthreads 1)") from None
        workers = client.scheduler_info(n_workers=-1).get("workers", {})
        return client, None, sum(int(w.get("nthreads", 1)) for w in workers.values()) or 1
    # processes, one thread each; non-daemonic so the worker may own subprocesses
    dask.config.set({"distributed.worker.daemon": False})
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=50)
    client = Client(cluster)
    return client, cluster, n


def _dask_pool(jobs, run_id, n, scheduler, sink, info: ExecutorInfo) -> None:
    from distributed import as_completed

    client, cluster, slots = _dask_client(n, scheduler)
    try:
        info.scheduler = scheduler or f"local cluster {client.scheduler.address}"
        info.workers = slots
        # bounded in-flight submissions keep the scheduler small and results streaming
        pending = list(enumerate(jobs))[::-1]
        by_key: dict[str, CaseSpec] = {}

        def submit():
            i, j = pending.pop()
            key = f"trajbench-{run_id}-{i}-{time.monotonic_ns()}"
            by_key[key] = j
            return client.submit(_dask_task, j, run_id, pure=False, key=key)

        ac = as_completed([submit() for _ in range(min(len(pending), 2 * slots))])
        for fut in ac:
            spec = by_key.pop(fut.key)
            try:
                res = fut.result()
            except Exception as e:  # the Dask worker itself died: isolation at this level too
                res = failure_result(spec, run_id, "crash",
                                     f"dask task lost: {type(e).__name__}: {e}")
            fut.release()
            if pending:
                ac.add(submit())
            sink(res)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------- entry point

def execute_jobs(jobs: list[CaseSpec], run_id: str, writer: RunWriter, executor: str,
                 workers: int | None, scheduler: str | None = None,
                 progress: Progress | None = None, on_result=None) -> ExecutorInfo:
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
        _thread_pool(todo, run_id, n, sink)
    elif executor == "dask":
        _dask_pool(todo, run_id, n, scheduler, sink, info)
    else:
        from .registry import InputError

        raise InputError(f"unknown executor '{executor}'; accepted: serial, process, dask")
    progress.finish()
    return info
