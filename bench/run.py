"""One run from options to a complete run folder: expand the suite (every name checked before
anything runs), write ``run.json`` (the machine, the command, and what each family of the run
declares, with every instance's resolved parameters) and ``jobs.json``, execute the jobs on
the executor, then finish ``run.json`` and write the rerun recordings. The CLI's ``run`` and
``nightly`` both call :func:`start_run`.

A run folder stays true: ``--resume`` keeps the original ``run.json`` and appends each resume
(date, command, executor, commit) to its ``resumes`` list; it reads the job list back from
``jobs.json`` (plain JSON, every entry checked: nothing in a run folder executes code when it
is read); a resume with another suite or with filters is refused; a run stopped by a signal
(Ctrl-C, SIGTERM, SIGHUP) records ``"status": "interrupted"``.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import signal
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .case import BATCH_STEPS, BATCHES, TARGET_SAMPLE_S, CaseSpec, thaw
from .registry import InputError, families
from .results import OutputError, RunWriter, describe_family, read_jobs, write_jobs, write_json
from .suites import Filters

JOBS_FILE = "jobs.json"


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal (SIGTERM, SIGHUP); Ctrl-C is a KeyboardInterrupt."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@dataclass
class RunOptions:
    """What to run and where: the suite, the filters on it, the executor and the output."""

    suite: str | None = None  # None: "all" if a filter selects, else "quick"; resume: its own
    filters: Filters = field(default_factory=Filters)
    executor: str = "process"
    workers: int | None = None
    scheduler: str | None = None
    out: str = "results"
    run_id: str | None = None
    resume: bool = False
    rerun: bool = True  # write the .rrd recordings

    @classmethod
    def from_args(cls, a, filters: Filters) -> RunOptions:
        """From parsed ``run`` / ``nightly`` arguments (argparse attribute names)."""
        return cls(
            suite=a.suite,
            filters=filters,
            executor=a.executor,
            workers=a.workers,
            scheduler=a.scheduler,
            out=a.out,
            run_id=a.run_id,
            resume=a.resume,
            rerun=not a.no_rerun,
        )


def cores() -> int:
    return os.cpu_count() or 1


def family_records(jobs: list[CaseSpec]) -> dict[str, dict]:
    """run.json's ``families``: each family of the jobs, in registry order, with the resolved
    parameters of its instances in this run."""
    insts: dict[str, dict[str, dict]] = {}
    for j in jobs:
        insts.setdefault(j.family, {}).setdefault(j.instance, {k: thaw(v) for k, v in j.params})
    from .gate.compare import tolerance

    out = {}
    for name, fam in families().items():
        if name not in insts:
            continue
        rec = describe_family(fam, insts[name])
        for m in rec["metrics"]:  # the tolerance compare will apply, recorded with the run
            if m.get("direction") and not m.get("tolerance"):
                tol = tolerance(m["name"])
                m["tolerance"] = [tol.rel, tol.abs]
        out[name] = rec
    return out


def timing_record() -> dict:
    """run.json ``timing``: how solve_time_s, solve_cpu_s, batch and peak_rss_mb are taken."""
    from . import memory

    return {
        "solve_time_s": "wall time per call (perf_counter_ns); a solve shorter than "
        f"{TARGET_SAMPLE_S * 1e3:g} ms is timed as {BATCHES} batches of k back-to-back calls (k "
        "in column 'batch', chosen once per case in a worker) and solve_time_s = the fastest "
        "batch's time / k",
        "solve_cpu_s": "thread CPU time per call (thread_time_ns), the fastest of the same batches",
        "solve_proc_cpu_s": "the worker process's CPU time per call (process_time_ns: every "
        "thread, those the solver starts included), the fastest of the same batches; the "
        "timing gate's CPU figure",
        "batches": BATCHES,
        "target_sample_s": TARGET_SAMPLE_S,
        "batch_steps": list(BATCH_STEPS),
        "single_calls": "a method with Method.single_shot, or a case whose backend keeps state "
        "it cannot reset (casadi:qpoases, casadi:osqp, an SQP with either inside)",
        "peak_rss_mb": memory.method(),
    }


def _check_resume(opts: RunOptions, meta: dict, run_dir: Path) -> None:
    """A resume completes the run as it was started: another suite or a filter is refused."""
    if opts.suite is not None:
        from .suites import load_suite

        asked = load_suite(opts.suite).name
        if asked != meta.get("suite"):
            raise InputError(
                f"--resume: run '{run_dir}' is of suite '{meta.get('suite')}', not "
                f"'{asked}'; a resume completes a run as it was started (leave out --suite)"
            )
    given = [k for k, v in asdict(opts.filters).items() if v not in (None, [], ())]
    if given:
        raise InputError(
            f"--resume: a resume completes run '{run_dir}' as it was started; "
            f"--{given[0]} is not accepted with --resume"
        )


def _on_signals():
    """SIGTERM and SIGHUP raise :class:`Interrupted` (main thread only); returns a restorer."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, _frame):
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)}
    return lambda: [signal.signal(s, h) for s, h in old.items()]


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def plan(opts: RunOptions) -> str:
    """The line ``run`` prints first — cases, runs and the estimated duration — for the
    selection ``opts`` makes, without running or writing anything (``run --dry-run``)."""
    from .estimate import estimate
    from .suites import expand, load_suite

    jobs = expand(load_suite(opts.suite, opts.filters), opts.filters)
    n_workers = 1 if opts.executor == "serial" else (opts.workers or cores())
    est = estimate(jobs, Path(opts.out), n_workers)
    return est.line(opts.run_id or "(dry run)", opts.executor, Path(opts.out)) + "; nothing run"


def start_run(opts: RunOptions, argv: list[str]) -> Path:
    """Run ``opts`` to completion and return the run folder (InputError on bad input, before
    anything is measured; OutputError when the folder cannot be written)."""
    from .metadata import _git, run_metadata
    from .runner import execute_jobs
    from .suites import expand, load_suite

    run_id = opts.run_id or _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    if not all(ch.isalnum() or ch in "-_." for ch in run_id):
        raise InputError(f"--run-id '{run_id}' may only hold letters, digits, '-', '_' and '.'")
    if opts.workers is not None and opts.workers < 1:
        raise InputError(f"--workers must be a positive integer, got {opts.workers}")
    if opts.filters.repeat is not None and opts.filters.repeat < 1:
        raise InputError(f"--repeat must be a positive integer, got {opts.filters.repeat}")
    if opts.scheduler and opts.executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    if opts.scheduler:
        from .runner import scheduler_address

        scheduler_address(opts.scheduler)
    from .backends.faults import SLOWDOWN_VAR, slowdown_factors

    try:
        planted = slowdown_factors()
    except ValueError as e:
        raise InputError(str(e)) from None
    run_dir = Path(opts.out) / run_id
    jobs_file = run_dir / JOBS_FILE
    n_workers = 1 if opts.executor == "serial" else (opts.workers or cores())
    if opts.resume:
        meta = _read_meta(run_dir)
        _check_resume(opts, meta, run_dir)
        jobs = read_jobs(jobs_file, meta)
    else:
        if run_dir.exists() and any(run_dir.iterdir()):
            raise InputError(
                f"run folder '{run_dir}' already exists; use --resume to complete "
                "it or choose another --run-id"
            )
        suite = load_suite(opts.suite, opts.filters)  # no --suite: quick, or all if filtered
        jobs = expand(suite, opts.filters)
    if opts.executor in ("serial", "process"):  # workers import while the folder is prepared
        from .runner import prestart_workers

        prestart_workers(n_workers)
    writer = RunWriter(run_dir, opts.resume)
    command = " ".join(["trajbench", *argv])
    if opts.resume:
        meta.setdefault("resumes", []).append(
            {
                "date": _now(),
                "command": command,
                "executor": opts.executor,
                "workers": n_workers,
                "scheduler": opts.scheduler or "",
                "commit": _git("rev-parse", "HEAD"),
                "jobs_done_before": len(writer.done),
            }
        )
        meta["status"] = "running"
    else:
        try:
            write_jobs(jobs_file, jobs)
        except OSError as e:
            raise OutputError(f"cannot write to output folder '{run_dir}': {e.strerror}") from None
        meta = run_metadata(
            run_id, suite.name, argv, opts.executor, n_workers, opts.scheduler or ""
        )
        meta["status"] = "running"
        meta["cases"] = len({j.key for j in jobs})
        meta["jobs"] = len(jobs)
        meta["selection"] = {k: v for k, v in asdict(opts.filters).items() if v is not None}
        meta["time_limit"] = opts.filters.timeout or suite.timeout
        meta["timeout"] = (
            max((j.time_limit or 0.0 for j in jobs), default=0.0) or None
        )  # per job, s
        meta["timing"] = timing_record()
        if planted:
            meta["planted_slowdown"] = planted
            meta["timing"]["planted_slowdown"] = (
                f"{SLOWDOWN_VAR}: every solve on these backends busy-waits to take the factor "
                "times as long (a test of the regression gate, not a measurement)"
            )
        meta["families"] = family_records(jobs)
        if suite.tuning:  # a tuned.toml: the study behind its tuned rows (bench/tune/)
            meta["tuning"] = suite.tuning
    write_json(run_dir / "run.json", meta)
    from .estimate import estimate

    todo = [j for j in jobs if (tuple(str(x) for x in j.key), j.repeat) not in writer.done]
    est = estimate(todo, Path(opts.out), n_workers, exclude=run_dir)
    try:  # a reader that has gone (``run … 2>&1 | head -1``) must not stop the run
        print(
            est.line(run_id, opts.executor, Path(opts.out), len(jobs) - len(todo))
            + f"; output {run_dir}",
            file=sys.stderr,
            flush=True,
        )
    except (BrokenPipeError, OSError, ValueError):
        pass
    restore = _on_signals()
    try:
        info = execute_jobs(jobs, run_id, writer, opts.executor, opts.workers, opts.scheduler)
    except KeyboardInterrupt as e:
        meta.update(
            status="interrupted",
            interrupted={
                "date": _now(),
                "signal": str(e) or "SIGINT",
                "jobs_done": len(writer.done),
            },
        )
        writer.close()
        write_json(run_dir / "run.json", meta)
        raise
    finally:
        restore()
        writer.close()
    meta.pop("interrupted", None)
    meta.update(status="complete", finished=_now())
    if opts.resume:
        meta["resumes"][-1].update(workers=info.workers, scheduler=info.scheduler)
    else:
        meta.update(workers=info.workers, scheduler=info.scheduler)
    meta["worker_processes"] = info.processes or {}
    if opts.rerun:
        from .rerun_log import LAST_CUT, write_family_recording

        rrds, cut = [], {}
        for fam in sorted({j.family for j in jobs}):
            p = write_family_recording(run_dir, fam, run_id)
            if p:
                rrds.append(p.name)
                cut[p.name] = dict(LAST_CUT)
        meta["recordings"] = rrds
        meta["recordings_cut"] = cut  # what the recordings left out (bench/rerun_log.py)
    write_json(run_dir / "run.json", meta)
    try:
        (Path(opts.out) / "LATEST").write_text(str(run_dir) + "\n")
    except OSError:
        pass
    return run_dir


def _read_meta(run_dir: Path) -> dict:
    """run.json of a run to resume (InputError when there is none to resume)."""
    mp = run_dir / "run.json"
    if not mp.is_file():
        raise InputError(
            f"--resume: no interrupted run at '{run_dir}' (give the --out and "
            "--run-id of the run to complete)"
        )
    if not (run_dir / JOBS_FILE).is_file():
        if (run_dir / "jobs.pkl").exists():
            raise InputError(
                f"--resume: '{run_dir}' was made by an older trajbench (jobs.pkl); its "
                "pickle file is never loaded (it could run code): start a new run"
            )
        raise InputError(f"--resume: '{run_dir}' has no {JOBS_FILE}: nothing to resume")
    try:
        meta = json.loads(mp.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise InputError(f"--resume: '{mp}' is not readable JSON ({e})") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("families"), dict):
        raise InputError(f"--resume: '{mp}' is not a trajbench run.json")
    if meta.get("status") == "complete":
        raise InputError(f"--resume: run '{run_dir}' is complete; nothing to resume")
    return meta


def summary_lines(run_dir: Path) -> list[str]:
    """One line per family CSV of the run folder: its case × repeat runs, how many the suite
    judged ``solved`` and ``meets_task``, and the statuses (bench/progress.py ``Counts``: an
    "infeasible" answer on an instance the suite proves infeasible is counted as correct)."""
    import csv

    from .progress import count_rows

    lines = []
    for fam in sorted(families()):
        p = Path(run_dir) / f"{fam}.csv"
        if not p.exists():
            continue
        with p.open(newline="") as f:
            c = count_rows(csv.DictReader(f))
        lines.append(f"{fam:12s} {c.line()}")
    return lines + [f"results in {run_dir}"]
