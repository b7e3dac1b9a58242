"""Progress of a run and its end-of-run summary, both in the suite's own verdicts: how many
case × repeat runs the suite judged ``solved`` and ``meets_task``, and their statuses — never
one "not successful" count that lumps a crash with a correct "infeasible" answer or with an
answer a hair outside its instance's tolerance (issue 28 §2). A bar on a terminal, plain
periodic lines otherwise (on stderr)."""

from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from .registry import PROVEN_INFEASIBLE, STATUSES


def _true(v) -> bool:
    return v is True or str(v).strip().lower() in ("true", "1", "1.0")


@dataclass
class Counts:
    """Verdict and status counts of a set of case × repeat runs (CSV rows)."""

    runs: int = 0
    solved: int = 0
    meets: int = 0
    statuses: Counter = field(default_factory=Counter)
    proven_infeasible: int = 0  # status infeasible on an instance the suite proves infeasible
    ok_misses_task: int = 0  # status ok, but the answer is outside the instance's tolerance
    proven_instances: set = field(default_factory=set)

    def add(self, row: dict) -> None:
        self.runs += 1
        self.solved += _true(row.get("solved"))
        meets = _true(row.get("meets_task"))
        self.meets += meets
        st = str(row.get("status") or "")
        self.statuses[st] += 1
        if st == "infeasible" and PROVEN_INFEASIBLE in str(row.get("message") or ""):
            self.proven_infeasible += 1
            self.proven_instances.add(str(row.get("instance", "")))
        if st == "ok" and not meets:
            self.ok_misses_task += 1

    def status_text(self) -> str:
        """``ok 19, infeasible 6 (6 correct: ...)``: every status present, in STATUSES order."""
        order = [s for s in STATUSES if s in self.statuses]
        order += sorted(set(self.statuses) - set(order))
        parts = []
        for s in order:
            t = f"{s} {self.statuses[s]}"
            if s == "infeasible" and self.proven_infeasible:
                n = self.proven_infeasible
                insts = ", ".join(sorted(self.proven_instances))
                t += (
                    f" ({'all' if n == self.statuses[s] else n} correct: "
                    f"{insts} {'is' if len(self.proven_instances) == 1 else 'are'} proven "
                    "infeasible by the suite)"
                )
            parts.append(t)
        return ", ".join(parts)

    def line(self) -> str:
        """``25 runs: 19 solved, 13 meet the task (6 answers outside ...); status ...``."""
        miss = (
            f" ({self.ok_misses_task} ok answer{'s' * (self.ok_misses_task != 1)} miss{'es' * (self.ok_misses_task == 1)} the "
            "instance's tolerance)"
            if self.ok_misses_task
            else ""
        )
        return (
            f"{self.runs} run{'s' * (self.runs != 1)}: {self.solved} solved, {self.meets} "
            f"meet{'s' * (self.meets == 1)} the task{miss}; status {self.status_text()}"
        )


def count_rows(rows: Iterable[dict]) -> Counts:
    c = Counts()
    for r in rows:
        c.add(r)
    return c


class Progress:
    """The run's progress: runs done of the total, their verdict and status counts (of the
    runs done in this process: a resumed run's earlier ones are counted in ``already``),
    elapsed time and an estimate of the time left."""

    def __init__(self, total: int, already: int = 0, stream=None, every_s: float = 10.0):
        self.total, self.done, self.already = total, already, already
        self.counts = Counts()
        self.start = time.monotonic()
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s
        self._last = 0.0
        self._fresh = 0  # runs done in this process (for the ETA)

    def update(self, row: dict) -> None:
        self.done += 1
        self._fresh += 1
        self.counts.add(row)
        now = time.monotonic()
        if self.tty or now - self._last >= self.every_s or self.done == self.total:
            self._last = now
            self._show(now)

    def message(self, now: float | None = None) -> str:
        now = time.monotonic() if now is None else now
        el = now - self.start
        left = self.total - self.done
        eta = el / self._fresh * left if self._fresh else 0.0
        c = self.counts
        before = f" (+{self.already} before)" if self.already else ""
        return (
            f"{self.done}/{self.total} runs{before}: {c.solved} solved, {c.meets} meet the "
            f"task; {c.status_text() or 'none yet'}; elapsed {_hms(el)}, ETA {_hms(eta)}"
        )

    def _show(self, now: float) -> None:
        msg = self.message(now)
        if self.tty:
            w = 30
            k = int(w * self.done / max(1, self.total))
            self._write(f"\r[{'#' * k}{'.' * (w - k)}] {msg}\033[K")
        else:
            self._write(msg + "\n")

    def _write(self, text: str) -> None:
        """Write and flush; a reader that has gone (``run … 2>&1 | head``) silences the
        progress, never the run."""
        if self.stream is None:
            return
        try:
            self.stream.write(text)
            self.stream.flush()
        except (BrokenPipeError, OSError, ValueError):
            self.stream = None

    def finish(self) -> None:
        if self.tty:
            self._show(time.monotonic())
            self._write("\n")


def _hms(s: float) -> str:
    s = int(s)
    return (
        f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"
        if s >= 3600
        else f"{s // 60:d}:{s % 60:02d}"
    )
