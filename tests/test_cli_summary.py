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


def test_the_estimate_takes_each_case_s_median_from_earlier_runs_else_the_default(tmp_path):
    """issue 28 §7: before a run starts, its cases, runs and duration: each run at its case's
    median wall time over the earlier run folders of --out, a case never measured at the
    default, summed over the workers."""
    import csv
    import json

    from bench.estimate import DEFAULT_RUN_S, STARTUP_S, estimate

    flt = Filters(family=["synthesis"], instance=["sin_m10"], method=["svd", "qr"], repeat=2)
    jobs = expand(load_suite(None, flt), flt)
    keys = sorted({j.key for j in jobs})
    assert len(keys) == 2 and len(jobs) == 4
    for run, walls in (("a", [1.0, 3.0]), ("b", [2.0, 10.0])):  # median 2.5, mean 4
        d = tmp_path / run
        d.mkdir()
        (d / "run.json").write_text(json.dumps({"run_id": run}))
        with (d / "synthesis.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["family", "instance", "method", "backend", "settings", "wall_time_s"])
            for t in walls:
                w.writerow([*keys[1], t])  # the second case only (svd sorts after qr)
    est = estimate(jobs, tmp_path, workers=2)
    assert (est.cases, est.runs, est.known, est.folders) == (2, 4, 2, 2)
    assert est.seconds == (2 * 2.5 + 2 * DEFAULT_RUN_S) / 2 + STARTUP_S
    line = est.line("x", "process", tmp_path)
    assert (
        line.startswith("run x: 2 cases in 1 family, 4 runs (case × repeat)")
        and "2 of them" in line
    )
    bare = estimate(jobs, tmp_path / "nowhere", workers=1)
    assert bare.known == 0 and bare.seconds == 4 * DEFAULT_RUN_S + STARTUP_S
    assert "no earlier run" in bare.line("x", "serial", tmp_path / "nowhere")


def test_a_reader_that_has_gone_silences_the_progress_not_the_run():
    """``trajbench run 2>&1 | head -1``: the progress stops writing; the run goes on."""

    class Gone(io.StringIO):
        def write(self, s):
            raise BrokenPipeError

    p = Progress(len(ROWS), stream=Gone(), every_s=0.0)
    for r in ROWS:
        p.update(r)  # raises nothing
    p.finish()
    assert p.stream is None and p.done == len(ROWS)
