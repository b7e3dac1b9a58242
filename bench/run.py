"""One run from options to a complete run folder: expand the suite (every name checked before
anything runs), write ``run.json`` (the machine, the command, and what each family of the run
declares, with every instance's resolved parameters), execute the jobs on the executor, then
finish ``run.json`` and write the rerun recordings. The CLI's ``run`` and ``nightly`` both call
:func:`start_run`.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import pickle
import sys
from dataclasses import dataclass, field
from pathlib import Path

from .case import CaseSpec, thaw
from .registry import InputError, families
from .results import OutputError, RunWriter, describe_family, write_json
from .suites import Filters


@dataclass
class RunOptions:
    """What to run and where: the suite, the filters on it, the executor and the output."""

    suite: str | None = "quick"  # None: "all" when a filter selects, else "quick"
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
    return {
        name: describe_family(fam, insts[name]) for name, fam in families().items() if name in insts
    }


def start_run(opts: RunOptions, argv: list[str]) -> Path:
    """Run ``opts`` to completion and return the run folder (InputError on bad input, before
    anything is measured; OutputError when the folder cannot be written)."""
    from .metadata import run_metadata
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
    run_dir = Path(opts.out) / run_id
    jobs_file = run_dir / "jobs.pkl"
    n_workers = 1 if opts.executor == "serial" else (opts.workers or cores())
    if opts.executor in ("serial", "process"):  # workers import while the suite is expanded
        from .runner import prestart_workers

        prestart_workers(n_workers)
    if opts.resume:
        if not jobs_file.exists():
            raise InputError(
                f"--resume: no interrupted run at '{run_dir}' (give the --out and "
                "--run-id of the run to complete)"
            )
        jobs = pickle.loads(jobs_file.read_bytes())
        meta = json.loads((run_dir / "run.json").read_text())
        suite_name = meta.get("suite", opts.suite)
    else:
        if run_dir.exists() and any(run_dir.iterdir()):
            raise InputError(
                f"run folder '{run_dir}' already exists; use --resume to complete "
                "it or choose another --run-id"
            )
        suite = load_suite(opts.suite, opts.filters)  # no --suite: quick, or all if filtered
        jobs = expand(suite, opts.filters)
        suite_name = suite.name
    writer = RunWriter(run_dir, opts.resume)
    if not opts.resume:
        try:
            jobs_file.write_bytes(pickle.dumps(jobs))
        except OSError as e:
            raise OutputError(f"cannot write to output folder '{run_dir}': {e.strerror}") from None
    meta = run_metadata(run_id, suite_name, argv, opts.executor, n_workers, opts.scheduler or "")
    meta["status"] = "running"
    meta["cases"] = len({j.key for j in jobs})
    meta["jobs"] = len(jobs)
    meta["timeout"] = max((j.time_limit or 0.0 for j in jobs), default=0.0) or None  # per job, s
    meta["families"] = family_records(jobs)
    write_json(run_dir / "run.json", meta)
    print(
        f"run {run_id}: {len(jobs)} case × repeat jobs "
        f"({len(writer.done)} already done) on {opts.executor}, output {run_dir}",
        file=sys.stderr,
    )
    try:
        info = execute_jobs(jobs, run_id, writer, opts.executor, opts.workers, opts.scheduler)
    finally:
        writer.close()
    meta.update(
        status="complete",
        workers=info.workers,
        scheduler=info.scheduler,
        finished=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    )
    if opts.rerun:
        from .rerun_log import write_family_recording

        rrds = []
        for fam in sorted({j.family for j in jobs}):
            p = write_family_recording(run_dir, fam, run_id)
            if p:
                rrds.append(p.name)
        meta["recordings"] = rrds
    write_json(run_dir / "run.json", meta)
    try:
        (Path(opts.out) / "LATEST").write_text(str(run_dir) + "\n")
    except OSError:
        pass
    return run_dir


def summary_lines(run_dir: Path) -> list[str]:
    """One line per family CSV of the run folder: rows, successes and the status counts."""
    import pandas as pd

    lines = []
    for fam in sorted(families()):
        p = Path(run_dir) / f"{fam}.csv"
        if not p.exists():
            continue
        df = pd.read_csv(p)
        counts = df["status"].value_counts().to_dict()
        ok = int(df["success"].astype(str).eq("True").sum())
        lines.append(
            f"{fam:12s} {len(df):5d} rows, {ok} successful; status "
            + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
        )
    return lines + [f"results in {run_dir}"]
