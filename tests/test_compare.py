"""``trajbench compare``: planted regressions are flagged, a run compared with itself is clean."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pandas as pd
import pytest

from bench.gate.compare import tolerance
from tests.helpers import bench_run


def bench(*args):
    return bench_run(*args)


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    p = bench(
        "run",
        "--family",
        "testqp",
        "--backend",
        "direct:daqp,qpsolvers:quadprog",
        "--repeat",
        "8",
        "--executor",
        "serial",
        "--no-rerun",
        "--out",
        str(out),
        "--run-id",
        "base",
    )
    assert p.returncode == 0, p.stderr
    return out / "base"


def edited(base: Path, tmp: Path, edit) -> Path:
    new = tmp / "new"
    shutil.copytree(base, new)
    df = pd.read_csv(new / "testqp.csv", dtype={"success": str}, keep_default_na=False)
    df = edit(df)
    df.to_csv(new / "testqp.csv", index=False)
    return new


def changes(base, new):
    p = bench("compare", str(base), str(new), "--json")
    assert p.returncode in (0, 1), p.stderr
    return p.returncode, json.loads(p.stdout)


def test_self_comparison_is_clean(base):
    p = bench("compare", str(base), str(base))
    assert p.returncode == 0, p.stdout + p.stderr
    assert "No regression" in p.stdout and "Nothing changed" in p.stdout
    code, js = changes(base, base)
    assert code == 0 and js["changes"] == [] and js["matched_cases"] == 6


def test_planted_failure_and_slowdown(base, tmp_path):
    def plant(df):
        failing = (df["instance"] == "box") & (df["backend"] == "direct:daqp")
        df.loc[failing, ["status", "success", "message"]] = ["failed", "False", "planted"]
        slow = (df["instance"] == "equality") & (df["backend"] == "qpsolvers:quadprog")
        for col in (
            "solve_time_s",
            "solve_cpu_s",
            "solve_proc_cpu_s",
        ):  # wall and CPU time both, as a real one
            df.loc[slow, col] = df.loc[slow, col].astype(float) * 10.0
        return df

    new = edited(base, tmp_path, plant)
    md = bench("compare", str(base), str(new))
    assert md.returncode == 1 and "REGRESSION" in md.stdout and "## Regressions" in md.stdout
    code, js = changes(base, new)
    assert code == 1 and js["regression"]
    got = {
        (c["kind"], c["key"]["instance"], c["key"]["backend"])
        for c in js["changes"]
        if c["severity"] == "regression"
    }
    assert ("status", "box", "direct:daqp") in got
    assert ("success", "box", "direct:daqp") in got
    assert ("timing", "equality", "qpsolvers:quadprog") in got
    assert len(got) == 3, got  # nothing else flagged
    t = next(c for c in js["changes"] if c["kind"] == "timing")
    assert "× 10.00 after the drift" in t["detail"] and "BH-adjusted p" in t["detail"]
    # six cases: too few to pool a spread, so the repeats decide (or the floor, when the
    # repeats of a quiet machine spread less than it)
    assert "(repeats)" in t["detail"] or "(floor 0.01)" in t["detail"], t["detail"]


def test_quality_gone_and_added(base, tmp_path):
    def plant(df):
        worse = (df["instance"] == "inequality") & (df["backend"] == "direct:daqp")
        df.loc[worse, "x_error"] = 1e-3  # far above x_error's tolerance
        df = df[~((df["instance"] == "box") & (df["backend"] == "qpsolvers:quadprog"))]
        extra = df[df["instance"] == "equality"].copy()
        extra["instance"] = "equality2"
        return pd.concat([df, extra])

    code, js = changes(base, edited(base, tmp_path, plant))
    assert code == 1
    by = {(c["kind"], c["key"]["instance"]): c["severity"] for c in js["changes"]}
    assert by[("quality", "inequality")] == "regression"
    assert by[("gone", "box")] == "regression"  # it was successful: a regression
    assert by[("added", "equality2")] == "change"


def test_memory_and_the_verdict_rates_are_watched(base, tmp_path):
    def plant(df):
        big = (df["instance"] == "box") & (df["backend"] == "qpsolvers:quadprog")
        df.loc[big, "peak_rss_mb"] = 500.0  # far beyond 32 MiB + 50 %
        unsolved = (df["instance"] == "inequality") & (df["backend"] == "direct:daqp")
        df.loc[unsolved, "solved"] = False
        short = (df["instance"] == "equality") & (df["backend"] == "direct:daqp")
        df.loc[short, "meets_task"] = False
        return df

    code, js = changes(base, edited(base, tmp_path, plant))
    assert code == 1
    got = {(c["kind"], c["key"]["instance"], c["severity"]) for c in js["changes"]}
    assert ("memory", "box", "regression") in got
    assert ("solved", "inequality", "regression") in got
    assert ("meets_task", "equality", "regression") in got


def _stats(status: str, wall: float, message: str = ""):
    from bench.gate.compare import CaseStats

    ok = status == "ok"
    return CaseStats(
        n=5,
        status=status,
        statuses={status: 5},
        success_rate=float(ok),
        times=[wall] * 5 if ok else [],
        wall_median=wall,
        failure="" if ok else message,
    )


def test_a_timeout_near_the_limit_is_not_a_regression_of_the_algorithm():
    """Issue 17 §7: base median above half the limit, then a timeout → "near the time limit";
    a fast case that times out, or a failure with another message, is a regression."""
    from bench.gate.compare import compare_cases

    k = ("f", "i", "m", "b", "default")
    timeout = _stats("timeout", 60.0, "no result after 60 s")
    timeout.metrics = {"duration_s": math.nan}  # a timeout has no answer to measure
    slow_ok = _stats("ok", 40.0)
    slow_ok.metrics = {"duration_s": 1.0}
    lower = {"duration_s": "lower"}
    near = compare_cases(k, slow_ok, timeout, lower, time_limit=60.0)
    assert [(c.kind, c.severity) for c in near] == [("near_limit", "change")]
    fast_ok = _stats("ok", 10.0)
    fast_ok.metrics = {"duration_s": 1.0}
    far = compare_cases(k, fast_ok, timeout, lower, time_limit=60.0)
    kinds = {(c.kind, c.severity) for c in far}
    assert ("status", "regression") in kinds and ("quality", "regression") in kinds, kinds
    other = compare_cases(
        k,
        _stats("failed", 1.0, "max iterations"),
        _stats("failed", 1.0, "infeasible"),
        None,
        None,
        60.0,
    )
    assert [(c.kind, c.severity, c.what) for c in other] == [
        ("status", "regression", "failure message")
    ]


def test_directions_come_from_run_json(base, tmp_path):
    """compare gates the metrics run.json declares with a direction, and only those; its
    tolerance table names only metrics some family declares so."""
    from bench.gate.compare import DEFAULT_TOL, TOLERANCES, load_run
    from bench.registry import _load_test_family, families

    run = load_run(base)
    assert run.directions["testqp"] == {
        "x_error": "lower",
        "primal_residual": "lower",
        "dual_residual": "lower",
    }
    fams = [*families().values(), _load_test_family()]
    directed = {m.name for f in fams for m in f.metrics if m.direction}
    assert set(TOLERANCES) <= directed, set(TOLERANCES) - directed
    assert tolerance("not_a_metric") == DEFAULT_TOL

    def worse(df):
        df.loc[df["instance"] == "inequality", "x_error"] = 1e-3
        df.loc[df["instance"] == "box", "solver_time_s"] = 1.0  # undirected: never compared
        return df

    new = edited(base, tmp_path, worse)
    code, js = changes(base, new)
    assert code == 1
    assert {c["what"] for c in js["changes"] if c["kind"] == "quality"} == {"x_error"}
    # a run folder whose run.json records no families: quality is not compared, and said so
    for d in (base, new):
        meta = json.loads((d / "run.json").read_text())
        meta.pop("families", None)
        old = tmp_path / f"old-{d.name}"
        shutil.copytree(d, old)
        (old / "run.json").write_text(json.dumps(meta))
    code, js = changes(tmp_path / "old-base", tmp_path / "old-new")
    assert code == 0 and not [c for c in js["changes"] if c["kind"] == "quality"]
    assert any("no metric directions recorded" in n for n in js["notes"])


def test_a_uniformly_slower_run_is_drift_not_regression(base, tmp_path):
    """Every case 40 % slower (a busier night): the drift is removed and said, nothing flagged."""

    def slower(df):
        for col in ("solve_time_s", "solve_cpu_s", "solve_proc_cpu_s"):
            df[col] = df[col].astype(float) * 1.4
        return df

    code, js = changes(base, edited(base, tmp_path, slower))
    assert code == 0 and js["counts"]["regression"] == 0
    assert js["drift"] == pytest.approx(1.4, rel=1e-6)
    assert any("run-wide drift × 1.400 removed" in n for n in js["notes"])


def test_a_run_folder_from_before_the_new_columns_still_compares(base, tmp_path):
    """A run folder written before the verdict, batch, CPU-time and memory columns (the
    nightly's history of an earlier version) opens: compared with itself nothing changes;
    compared with a planted ×10 of today's run, the slowdown is found on wall time."""
    from bench.results import OLDER_COMMON_COLUMNS

    gone = ["solved", "meets_task", "batch", "solve_cpu_s", "peak_rss_mb", "solve_proc_cpu_s"]
    old = edited(base, tmp_path, lambda df: df.drop(columns=gone))
    header = (old / "testqp.csv").read_text().splitlines()[0].split(",")
    assert tuple(header[: len(OLDER_COMMON_COLUMNS)]) == OLDER_COMMON_COLUMNS
    code, js = changes(old, old)
    assert code == 0 and js["matched_cases"] == 6 and js["changes"] == []

    def slow(df):
        sel = (df["instance"] == "equality") & (df["backend"] == "qpsolvers:quadprog")
        for col in ("solve_time_s", "solve_cpu_s", "solve_proc_cpu_s"):
            df.loc[sel, col] = df.loc[sel, col].astype(float) * 10.0
        return df

    newer = tmp_path / "slow"
    edited(base, tmp_path / "s", slow).rename(newer)
    code, js = changes(old, newer)
    timing = [c for c in js["changes"] if c["kind"] == "timing" and c["severity"] == "regression"]
    assert code == 1 and [(c["key"]["instance"], c["key"]["backend"]) for c in timing] == [
        ("equality", "qpsolvers:quadprog")
    ]


def test_clock_dependent_counts_are_judged_as_binomial_proportions():
    """Issue 17: IK targets reached within a time budget move with the machine's load. A move
    within the binomial noise of n targets is no regression; a real loss of targets is."""
    from bench.gate.compare import CaseStats, judge_trials, trial_tests

    def case(rate, over, n):
        return CaseStats(
            n=1, status="ok", statuses={"ok": 1}, success_rate=1.0, times=[1e-3],
            metrics={"success_rate": rate, "over_budget": over, "targets": n},
        )  # fmt: skip

    dirs = {"success_rate": "higher", "over_budget": "lower"}
    tri = {"success_rate": ("targets", True), "over_budget": ("targets", False)}
    k = ("ik_targets", "panda_10000", "tracik", "trac_ik:pytracik", "default")
    # measured on two nightlies of unchanged code: 46 → 75 targets over 5 ms of 10,000
    noisy = trial_tests(k, case(0.9951, 46, 10000), case(0.9948, 75, 10000), dirs, {}, tri)
    assert {t.metric for t in noisy} == {"success_rate", "over_budget"}
    assert all(t.worse for t in noisy)
    # one case among many unchanged ones: BH over 200 changed counts
    k2 = k[:1] + ("ur5_1000",) + k[2:]
    quiet = [
        t
        for i in range(100)
        for t in trial_tests(k2, case(0.99, 3, 1000), case(0.99 - (i % 3) * 0.001, 3 + i % 2,
                                                               1000), dirs, {}, tri)
    ]  # fmt: skip
    assert judge_trials(noisy + quiet) == []
    # a real loss: 2 % of 10,000 targets no longer reached
    lost = trial_tests(k, case(0.995, 46, 10000), case(0.975, 46, 10000), dirs, {}, tri)
    (flagged,) = judge_trials(lost + quiet)
    assert flagged.metric == "success_rate" and flagged.worse
    assert (flagged.kb, flagged.kn, flagged.nb) == (9950, 9750, 10000)
    # significant but within the metric's practical tolerance (0.005): not flagged
    small = trial_tests(k, case(0.999, 46, 10000), case(0.996, 46, 10000), dirs, {}, tri)
    assert small and small[0].p < 1e-3 and judge_trials(small) == []


def test_cpu_figure_is_process_cpu_time_where_both_runs_recorded_it(base, tmp_path):
    """The gate's CPU figure is the process CPU time (every thread of the worker): a solve
    whose work moved onto a thread it starts is slower there, not on the calling thread. A
    run folder from before that column is compared on thread CPU time with either side."""

    def proc_slower(df):
        sel = (df["instance"] == "equality") & (df["backend"] == "qpsolvers:quadprog")
        for col in ("solve_time_s", "solve_proc_cpu_s"):  # the calling thread's CPU unchanged
            df.loc[sel, col] = df.loc[sel, col].astype(float) * 10.0
        return df

    new = edited(base, tmp_path / "n", proc_slower)
    code, js = changes(base, new)
    timing = [c for c in js["changes"] if c["kind"] == "timing" and c["severity"] == "regression"]
    assert code == 1 and [(c["key"]["instance"], c["key"]["backend"]) for c in timing] == [
        ("equality", "qpsolvers:quadprog")
    ]
    assert any("6 process" in n for n in js["notes"])
    previous = edited(base, tmp_path / "p", lambda df: df.drop(columns=["solve_proc_cpu_s"]))
    code, js = changes(previous, new)  # thread CPU time on both sides: unchanged
    assert code == 0 and not [c for c in js["changes"] if c["kind"] == "timing"]
    assert any("6 thread" in n for n in js["notes"])
