"""``trajbench compare`` on synthetic run folders whose timings the test writes
(tests/gate_folders.py): planted regressions of known size are reported, and only they, the
run drift and group drifts of the measured size are not, a whole backend slowed is one group
regression with its cases listed. Nothing here depends on how busy the machine is."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from bench.gate.compare import compare_runs, tolerance
from tests.gate_folders import repeats, run_pair, simulate, synthesis_like_keys, write_run
from tests.helpers import bench_run

SMALL = [
    ("testqp", inst, "qp", be, "default")
    for inst in ("box", "equality", "inequality")
    for be in ("direct:daqp", "qpsolvers:quadprog")
]
METRICS = {
    "testqp": [
        {"name": "x_error", "unit": "", "direction": "lower", "caption": "distance to x*"},
        {"name": "solver_time_s", "unit": "s", "direction": "", "caption": "solver time"},
    ]
}


def small_run(folder, rng, factor=None, **kw):
    """Six testqp-like cases at 0.1–1 ms, 8 repeats each (scatter 3 %), ``factor`` {key: ×}."""
    ys = {k: math.log(1e-4 * (1 + i)) for i, k in enumerate(SMALL)}
    times = {k: repeats(y + math.log((factor or {}).get(k, 1.0)), rng, 8) for k, y in ys.items()}
    values = {k: {"x_error": 1e-9, "solver_time_s": 1e-5} for k in SMALL}
    values.update(kw.pop("values", {}))
    return write_run(folder, times, metrics=METRICS, values=values, **kw)


def changes(base, new):
    p = bench_run("compare", str(base), str(new), "--json")
    assert p.returncode in (0, 1), p.stderr
    return p.returncode, json.loads(p.stdout)


def regs(cmp) -> set:
    return {(c.kind, c.key[1], c.key[3]) for c in cmp.changes if c.severity == "regression"}


def test_two_runs_of_unchanged_code_compare_clean(tmp_path):
    """Two synthetic runs with different repeat scatter and a drift of × 1.35 (651 cases,
    σ 0.18, backend and instance drifts within ±10 %): exit 0, the drift found and said."""
    rng = np.random.default_rng(11)
    keys = synthesis_like_keys()
    b, n = run_pair(tmp_path, *simulate(keys, rng), rng)
    code, js = changes(b, n)
    assert code == 0 and js["counts"]["regression"] == 0, [
        c for c in js["changes"] if c["severity"] == "regression"
    ]
    assert js["drift"] == pytest.approx(1.35, rel=0.06)
    assert any("groups" in n and "fitted robustly" in n for n in js["notes"])


def test_a_backend_slowed_by_half_is_one_group_regression_with_its_cases(tmp_path):
    """× 1.5 on one backend's 21 cases in noise of the measured size: exit 1, one regression
    — the backend's group, × 1.5 within its confidence interval, its 21 cases listed — and no
    case flagged on its own."""
    rng = np.random.default_rng(12)
    keys = synthesis_like_keys()
    plant = {k: 1.5 for k in keys if k[3] == "qp:b07"}
    b, n = run_pair(tmp_path, *simulate(keys, rng, plant=plant), rng)
    md = bench_run("compare", str(b), str(n))
    assert md.returncode == 1 and "backend qp:b07" in md.stdout
    assert "Cases of the groups that moved" in md.stdout
    code, js = changes(b, n)
    regs_ = [c for c in js["changes"] if c["severity"] == "regression"]
    assert code == 1 and [c["kind"] for c in regs_] == ["group"], regs_
    (g,) = regs_
    assert g["key"] == {"family": "*", "instance": "*", "method": "*", "backend": "qp:b07",
                        "settings": "*"}  # fmt: skip
    assert sorted(map(tuple, g["cases"])) == sorted(plant)
    lo, hi = (float(x) for x in g["detail"].split("CI × ")[1].split(")")[0].split("–× "))
    assert lo < 1.5 * 1.1 and hi > 1.5 / 1.1


def test_planted_failure_and_slowdown(tmp_path):
    """One case fails, another is × 10 slower (six cases: too few for groups, the repeats
    and the floor decide): the status, the verdict rates and the timing, nothing else."""
    rng = np.random.default_rng(1)
    base = small_run(tmp_path / "base", rng)
    slow = ("testqp", "equality", "qp", "qpsolvers:quadprog", "default")
    fail = ("testqp", "box", "qp", "direct:daqp", "default")
    new = small_run(tmp_path / "new", rng, {slow: 10.0}, status={fail: "failed"})
    cmp = compare_runs(base, new)
    assert regs(cmp) == {
        ("status", "box", "direct:daqp"),
        ("success", "box", "direct:daqp"),
        ("solved", "box", "direct:daqp"),
        ("meets_task", "box", "direct:daqp"),
        ("timing", "equality", "qpsolvers:quadprog"),
    }
    t = next(c for c in cmp.changes if c.kind == "timing")
    assert "× 10.00 on its own" in t.detail and "BH-adjusted p" in t.detail


def test_quality_gone_and_added(tmp_path):
    rng = np.random.default_rng(2)
    base = small_run(tmp_path / "base", rng)
    worse = ("testqp", "inequality", "qp", "direct:daqp", "default")
    new = small_run(tmp_path / "new", rng, values={worse: {"x_error": 1e-3}})
    csv = (new / "testqp.csv").read_text().splitlines()
    gone = [ln for ln in csv if ",box,qp,qpsolvers:quadprog," in ln]
    added = [ln.replace(",equality,", ",equality2,") for ln in csv if ",equality," in ln]
    (new / "testqp.csv").write_text("\n".join([ln for ln in csv if ln not in gone] + added) + "\n")
    cmp = compare_runs(base, new)
    by = {(c.kind, c.key[1]): c.severity for c in cmp.changes}
    assert by[("quality", "inequality")] == "regression"
    assert by[("gone", "box")] == "regression"  # it was successful: a regression
    assert by[("added", "equality2")] == "change"


def test_memory_and_the_verdict_rates_are_watched(tmp_path):
    rng = np.random.default_rng(3)
    base = small_run(tmp_path / "base", rng)
    k_mem, k_solved, k_task = (
        ("testqp", "box", "qp", "qpsolvers:quadprog", "default"),
        ("testqp", "inequality", "qp", "direct:daqp", "default"),
        ("testqp", "equality", "qp", "direct:daqp", "default"),
    )
    new = small_run(
        tmp_path / "new",
        rng,
        values={k_mem: {"peak_rss_mb": 500.0}, k_solved: {"solved": False},
                k_task: {"meets_task": False}},
    )  # fmt: skip
    got = {(c.kind, c.key[1], c.severity) for c in compare_runs(base, new).changes}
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
    """Base median above half the limit, then a timeout → "near the time limit"; a fast case
    that times out, or a failure with another message, is a regression."""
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
        k, _stats("failed", 1.0, "max iterations"), _stats("failed", 1.0, "infeasible"),
        None, None, 60.0,
    )  # fmt: skip
    assert [(c.kind, c.severity, c.what) for c in other] == [
        ("status", "regression", "failure message")
    ]


def test_directions_come_from_run_json(tmp_path):
    """compare gates the metrics run.json declares with a direction, and only those; its
    tolerance table names only metrics some family declares so; a run.json without family
    records compares no quality, and says so."""
    from bench.gate.compare import DEFAULT_TOL, TOLERANCES, load_run
    from bench.registry import _load_test_family, families

    rng = np.random.default_rng(4)
    base = small_run(tmp_path / "base", rng)
    assert load_run(base).directions["testqp"] == {"x_error": "lower"}
    fams = [*families().values(), _load_test_family()]
    directed = {m.name for f in fams for m in f.metrics if m.direction}
    assert set(TOLERANCES) <= directed, set(TOLERANCES) - directed
    assert tolerance("not_a_metric") == DEFAULT_TOL
    worse = {k: {"x_error": 1e-3, "solver_time_s": 1.0} for k in SMALL if k[1] == "inequality"}
    new = small_run(tmp_path / "new", rng, values=worse)
    cmp = compare_runs(base, new)
    assert {c.what for c in cmp.changes if c.kind == "quality"} == {"x_error"}
    for d in (base, new):
        meta = json.loads((d / "run.json").read_text())
        meta.pop("families")
        old = tmp_path / f"old-{d.name}"
        shutil.copytree(d, old)
        (old / "run.json").write_text(json.dumps(meta))
    cmp = compare_runs(tmp_path / "old-base", tmp_path / "old-new")
    assert not [c for c in cmp.changes if c.kind == "quality"]
    assert any("no metric directions recorded" in n for n in cmp.notes)


def test_a_uniformly_slower_run_is_drift_not_regression(tmp_path):
    """Every case × 1.4 slower (a busier night): the drift is removed and said, nothing
    flagged."""
    rng = np.random.default_rng(5)
    keys = synthesis_like_keys(instances=4, backends=6, numpy_methods=1)
    ys = {k: math.log(10 ** rng.uniform(-5, -1)) for k in keys}
    b = write_run(tmp_path / "b", {k: repeats(y, rng) for k, y in ys.items()})
    n = write_run(tmp_path / "n", {k: repeats(y + math.log(1.4), rng) for k, y in ys.items()})
    cmp = compare_runs(b, n)
    assert not cmp.regression and math.exp(cmp.drift) == pytest.approx(1.4, rel=0.02)
    assert any("drift × 1.4" in n for n in cmp.notes)


def test_a_run_folder_from_before_the_new_columns_still_compares(tmp_path):
    """A run folder written before the verdict, batch, CPU-time and memory columns (the
    nightly's history of an earlier version) opens: against itself nothing changes; against a
    planted × 10 of today's, the slowdown is found on wall time."""
    import pandas as pd

    from bench.results import OLDER_COMMON_COLUMNS

    rng = np.random.default_rng(6)
    base = small_run(tmp_path / "base", rng)
    old = tmp_path / "old"
    shutil.copytree(base, old)
    df = pd.read_csv(old / "testqp.csv", dtype=str, keep_default_na=False)
    gone = ["solved", "meets_task", "batch", "solve_cpu_s", "peak_rss_mb", "solve_proc_cpu_s"]
    df.drop(columns=gone).to_csv(old / "testqp.csv", index=False)
    header = (old / "testqp.csv").read_text().splitlines()[0].split(",")
    assert tuple(header[: len(OLDER_COMMON_COLUMNS)]) == OLDER_COMMON_COLUMNS
    same = compare_runs(old, old)
    assert same.matched == 6 and same.changes == []
    slow = ("testqp", "equality", "qp", "qpsolvers:quadprog", "default")
    newer = small_run(tmp_path / "new", rng, {slow: 10.0})
    timing = [c.key for c in compare_runs(old, newer).regressions if c.kind == "timing"]
    assert timing == [slow]


def test_clock_dependent_counts_are_judged_as_binomial_proportions():
    """IK targets reached within a time budget move with the machine's load. A move within
    the binomial noise of n targets is no regression; a real loss of targets is."""
    from bench.gate.compare import CaseStats, judge_trials, trial_tests

    def case(rate, over, n):
        return CaseStats(
            n=1, status="ok", statuses={"ok": 1}, success_rate=1.0, times=[1e-3],
            metrics={"success_rate": rate, "over_budget": over, "targets": n},
        )  # fmt: skip

    dirs = {"success_rate": "higher", "over_budget": "lower"}
    tri = {"success_rate": ("targets", True), "over_budget": ("targets", False)}
    k = ("ik_targets", "panda_10000", "tracik", "trac_ik:pytracik", "default")
    noisy = trial_tests(k, case(0.9951, 46, 10000), case(0.9948, 75, 10000), dirs, {}, tri)
    assert {t.metric for t in noisy} == {"success_rate", "over_budget"}
    assert all(t.worse for t in noisy)
    k2 = k[:1] + ("ur5_1000",) + k[2:]
    quiet = [
        t
        for i in range(100)
        for t in trial_tests(k2, case(0.99, 3, 1000), case(0.99 - (i % 3) * 0.001, 3 + i % 2,
                                                               1000), dirs, {}, tri)
    ]  # fmt: skip
    assert judge_trials(noisy + quiet) == []
    lost = trial_tests(k, case(0.995, 46, 10000), case(0.975, 46, 10000), dirs, {}, tri)
    (flagged,) = judge_trials(lost + quiet)
    assert flagged.metric == "success_rate" and flagged.worse
    assert (flagged.kb, flagged.kn, flagged.nb) == (9950, 9750, 10000)
    small = trial_tests(k, case(0.999, 46, 10000), case(0.996, 46, 10000), dirs, {}, tri)
    assert small and small[0].p < 1e-3 and judge_trials(small) == []


def test_cpu_figure_is_process_cpu_time_where_both_runs_recorded_it(tmp_path):
    """The gate's CPU figure is the process CPU time (every thread of the worker): a solve
    whose work moved onto a thread it starts is slower there, not on the calling thread. A
    run folder from before that column is compared on thread CPU time with either side."""
    import pandas as pd

    rng = np.random.default_rng(7)
    base = small_run(tmp_path / "base", rng)
    new = small_run(tmp_path / "new", rng)
    slow = ("testqp", "equality", "qp", "qpsolvers:quadprog", "default")
    df = pd.read_csv(new / "testqp.csv", dtype=str, keep_default_na=False)
    sel = (df["instance"] == "equality") & (df["backend"] == "qpsolvers:quadprog")
    for col in ("solve_time_s", "solve_proc_cpu_s"):  # the calling thread's CPU unchanged
        df.loc[sel, col] = (df.loc[sel, col].astype(float) * 10.0).astype(str)
    df.to_csv(new / "testqp.csv", index=False)
    cmp = compare_runs(base, new)
    assert [c.key for c in cmp.regressions if c.kind == "timing"] == [slow]
    assert any("6 process" in n for n in cmp.notes)
    prev = tmp_path / "prev"
    shutil.copytree(base, prev)
    d0 = pd.read_csv(prev / "testqp.csv", dtype=str, keep_default_na=False)
    d0.drop(columns=["solve_proc_cpu_s"]).to_csv(prev / "testqp.csv", index=False)
    cmp = compare_runs(prev, new)  # thread CPU time on both sides: unchanged
    assert not cmp.regression and not [c for c in cmp.changes if c.kind == "timing"]
    assert any("6 thread" in n for n in cmp.notes)


def test_self_comparison_of_a_real_run_is_clean(tmp_path):
    """The one real run here (testqp, serial): compared with itself every ratio is 1 —
    what this checks is that a real run folder parses, not the gate's judgement."""
    p = bench_run(
        "run", "--family", "testqp", "--backend", "direct:daqp", "--repeat", "2",
        "--executor", "serial", "--no-rerun", "--out", str(tmp_path), "--run-id", "r",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    code, js = changes(tmp_path / "r", tmp_path / "r")
    assert code == 0 and js["changes"] == [] and js["matched_cases"] == 3
