"""How long a run will take, said before it starts (issue 28 §7): its cases, runs and an
estimate of its duration from the history of earlier runs in the same ``--out`` folder (each
case's median wall time there), else from the run count at a default time per run.

The estimate is the sum of the runs' expected wall times (``wall_time_s``: set-up, solve and
evaluation in the worker) divided by the workers, plus the workers' start-up; it cannot know
the machine's load, so it says what it rests on."""

from __future__ import annotations

import csv
import statistics
from dataclasses import dataclass
from pathlib import Path

from .case import CaseSpec

#: expected wall time of a run no earlier run measured (s): the quick suite's mean on a
#: 2-core machine is ≈ 0.15 s, the nightly's ≈ 1 s; a round figure between them
DEFAULT_RUN_S = 0.5
#: start-up of the workers and the run folder (imports, pre-started processes), s
STARTUP_S = 3.0
#: earlier run folders read, newest first, and the largest CSV read (bytes)
MAX_FOLDERS = 20
MAX_CSV_BYTES = 50 * 2**20


@dataclass
class Estimate:
    cases: int
    runs: int
    families: int
    seconds: float
    known: int  # runs whose case an earlier run measured
    folders: int  # earlier run folders the history came from
    workers: int

    def line(self, run_id: str, executor: str, out: Path, done: int = 0) -> str:
        """``run q1: 90 cases, 90 runs (…); estimated 0:20 …``, the line printed first."""
        src = (
            f"from {self.folders} earlier run{'s' * (self.folders != 1)} in {out} for "
            f"{self.known} of them"
            + (
                f", the other {self.runs - self.known} at {DEFAULT_RUN_S:g} s each"
                if self.known < self.runs
                else ""
            )
            if self.known
            else f"no earlier run in {out} measured these cases: {DEFAULT_RUN_S:g} s per run"
        )
        left = f", {done} already done" if done else ""
        return (
            f"run {run_id}: {self.cases} case{'s' * (self.cases != 1)} in {self.families} "
            f"famil{'ies' if self.families != 1 else 'y'}, {self.runs} run"
            f"{'s' * (self.runs != 1)} (case × repeat){left} on {executor} with {self.workers} "
            f"worker{'s' * (self.workers != 1)}; estimated duration {hms(self.seconds)} ({src})"
        )


def hms(s: float) -> str:
    s = int(round(s))
    return (
        f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"
        if s >= 3600
        else f"{s // 60:d}:{s % 60:02d}"
    )


def history(out: Path, exclude: Path | None = None) -> tuple[dict[tuple, list[float]], int]:
    """Case key (family, instance, method, backend, settings) -> the wall times of its runs in
    the newest :data:`MAX_FOLDERS` run folders under ``out`` (``exclude``: the folder being
    written), and how many folders gave any."""
    times: dict[tuple, list[float]] = {}
    try:
        dirs = [d for d in Path(out).iterdir() if (d / "run.json").is_file()]
    except OSError:
        return times, 0
    if exclude is not None:
        dirs = [d for d in dirs if d.resolve() != Path(exclude).resolve()]
    dirs.sort(key=lambda d: (d / "run.json").stat().st_mtime, reverse=True)
    used = 0
    for d in dirs[:MAX_FOLDERS]:
        got = False
        for p in d.glob("*.csv"):
            try:
                if p.stat().st_size > MAX_CSV_BYTES:
                    continue
                with p.open(newline="") as f:
                    rd = csv.DictReader(f)
                    if not rd.fieldnames or "wall_time_s" not in rd.fieldnames:
                        continue
                    for r in rd:
                        try:
                            t = float(r["wall_time_s"])
                        except (TypeError, ValueError):
                            continue
                        key = tuple(
                            r.get(k, "")
                            for k in ("family", "instance", "method", "backend", "settings")
                        )
                        times.setdefault(key, []).append(t)
                        got = True
            except (OSError, UnicodeDecodeError, csv.Error):
                continue
        used += got
    return times, used


def estimate(
    jobs: list[CaseSpec], out: Path, workers: int, exclude: Path | None = None
) -> Estimate:
    """The estimate of running ``jobs`` on ``workers`` workers (see the module docstring)."""
    times, folders = history(out, exclude)
    med = {k: statistics.median(v) for k, v in times.items() if v}
    total, known = 0.0, 0
    for j in jobs:
        t = med.get(tuple(str(x) for x in j.key))
        if t is None:
            total += DEFAULT_RUN_S
        else:
            total += t
            known += 1
    return Estimate(
        cases=len({j.key for j in jobs}),
        runs=len(jobs),
        families=len({j.family for j in jobs}),
        seconds=total / max(1, workers) + STARTUP_S,
        known=known,
        folders=folders if known else 0,
        workers=workers,
    )
