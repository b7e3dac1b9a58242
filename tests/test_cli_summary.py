"""What a run prints (issue 28 §2): the progress line and the end-of-run summary count the
suite's verdicts — `solved`, `meets_task` — and the statuses, and an "infeasible" answer on an
instance the suite proves infeasible is said to be correct, not lumped with failures."""

from __future__ import annotations

import io

from bench.case import execute
from bench.progress import Progress, count_rows
from bench.registry import PROVEN_INFEASIBLE
from bench.suites import Filters, expand, load_suite


def _row(status="ok", solved=True, meets=True, message="", instance="i"):
    return {"status": status, "solved": solved, "meets_task": meets, "message": message,
            "instance": instance}  # fmt: skip


ROWS = [
    _row(),
    _row(meets=False),  # an answer outside the instance's tolerance
    _row(solved="False", meets="False"),  # as a CSV reader gives them
    _row("infeasible", False, False, f"x; {PROVEN_INFEASIBLE}rest", "planar2r_infeasible"),
    _row("infeasible", False, False, "the solver reports the instance infeasible"),
    _row("error", False, False, "ValueError: boom"),
]


def test_the_summary_counts_verdicts_and_statuses_and_says_a_proven_infeasible_answer_is_correct():
    c = count_rows(ROWS)
    assert (c.runs, c.solved, c.meets) == (6, 2, 1)
    line = c.line()
    assert line.startswith("6 runs: 2 solved, 1 meets the task (2 ok answers miss")
    assert "status ok 3, infeasible 2 (1 correct: planar2r_infeasible is proven infeasible" in line
    assert line.endswith("error 1")
    assert "not successful" not in line


def test_the_progress_line_counts_the_same():
    out = io.StringIO()
    p = Progress(len(ROWS), stream=out, every_s=0.0)
    for r in ROWS:
        p.update(r)
    last = out.getvalue().splitlines()[-1]
    assert last.startswith("6/6 runs: 2 solved, 1 meet the task; ok 3, infeasible 2 (1 correct")
    assert "error 1" in last


def test_min_time_marks_its_proven_infeasible_instance_as_the_summary_reads_it():
    """The convention the summary relies on, on the real family: poly345 on the instance whose
    end points cannot be held at rest."""
    flt = Filters(family=["min_time"], instance=["planar2r_infeasible"], method=["poly345"])
    (spec,) = expand(load_suite(None, flt), flt)
    row = execute(spec).row
    assert row["status"] == "infeasible" and PROVEN_INFEASIBLE in row["message"], row
    assert count_rows([row]).proven_infeasible == 1
