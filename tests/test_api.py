"""The Python API (bench/api.py): a run through the API equals the CLI's with the same
arguments on every deterministic column; typed frames, series, compare, one error type."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench import api
from bench.results import KEY_COLUMNS
from tests.helpers import bench_run

#: one quick-suite instance, a closed form and a QP method, on one QP backend
ARGS = dict(
    family="ik_tracking",
    instance="planar3r_shoulder_e0.01",
    method=["dls", "qp"],
    backend="numpy,direct:daqp",
    executor="serial",
    rerun=False,
)
CLI = ["--family", "ik_tracking", "--instance", "planar3r_shoulder_e0.01", "--method",
       "dls,qp", "--backend", "numpy,direct:daqp", "--executor", "serial", "--no-rerun"]  # fmt: skip


#: the environment of the API calls in this process (no test fixtures), for the CLI's too
PLAIN = {k: v for k, v in os.environ.items() if k != "TRAJBENCH_TEST_BACKENDS"}


def _timing(df: pd.DataFrame) -> list[str]:
    """Columns that hold a measurement of time or memory (or the run's name): not compared."""
    return [
        c
        for c in df.columns
        if c == "run_id"
        or "time" in c
        or c in ("solve_cpu_s", "solve_proc_cpu_s", "peak_rss_mb", "batch", "worker")
    ]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("api")
    a = api.run(out=out, run_id="api", **ARGS)
    p = bench_run("run", *CLI, "--out", str(out), "--run-id", "cli", env=PLAIN, timeout=300)
    assert p.returncode == 0, p.stderr
    return a, api.load(out / "cli")


def test_api_and_cli_give_equal_deterministic_columns(runs):
    a, c = runs
    fa, fc = a.frame("ik_tracking"), c.frame("ik_tracking")
    assert len(fa) == 2 and set(fa["method"]) == {"dls", "qp"}
    assert list(fa.columns) == list(fc.columns)
    det = [x for x in fa.columns if x not in _timing(fa)]
    assert {"success", "track_err_max", "qd_peak", "status"} <= set(det)
    key = [*KEY_COLUMNS, "repeat"]
    pd.testing.assert_frame_equal(
        fa[det].sort_values(key).reset_index(drop=True),
        fc[det].sort_values(key).reset_index(drop=True),
    )
    # the API records the command line that reproduces it
    assert a.meta["command"].startswith("trajbench run --family ik_tracking")
    assert "--method dls,qp" in a.meta["command"]


def test_frame_columns_are_typed(runs):
    a, _ = runs
    df = a.frame("ik_tracking")
    assert df["success"].dtype == bool and df["solved"].dtype == bool
    assert df["track_err_max"].dtype == float and df["solve_time_s"].dtype == float
    assert df["method"].map(type).eq(str).all()
    assert df["track_err_max"].notna().all()
    assert a.path.name == "api" and a.families == ["ik_tracking"]


def test_text_metrics_stay_text_and_numbers_become_floats():
    # synthesis declares text metrics (grashof, nlp_kept) beside numeric ones; both as read
    # from a CSV (every value a string, empty cells missing)
    raw = pd.DataFrame(
        {
            "grashof": ["crank-rocker", np.nan, "double-rocker"],
            "nlp_kept": [np.nan, "LS start", np.nan],
            "struct_err_deg": ["0.25", np.nan, "1e-3"],
            "solve_time_s": ["1e-4", "2e-4", np.nan],
        }
    )
    df = api._typed(raw.copy(), {"grashof": "", "nlp_kept": "", "struct_err_deg": "deg"})
    assert list(df["grashof"]) == ["crank-rocker", "", "double-rocker"]
    assert list(df["nlp_kept"]) == ["", "LS start", ""]
    assert df["struct_err_deg"].dtype == float and df["struct_err_deg"].iloc[2] == 1e-3
    assert np.isnan(df["struct_err_deg"].iloc[1]) and np.isnan(df["solve_time_s"].iloc[2])


def test_series_of_a_case_by_row_or_key(runs):
    a, _ = runs
    row = a.frame("ik_tracking").iloc[0]
    s = a.series(row)
    assert s["t"].ndim == 1 and len(s["t"]) > 10
    same = a.series(tuple(row[c] for c in KEY_COLUMNS))
    assert np.array_equal(s["t"], same["t"])
    with pytest.raises(api.TrajbenchError, match="no series"):
        a.series(("ik_tracking", "nope", "dls", "numpy", "default"))


def test_compare_a_run_with_itself_and_the_cli_run(runs):
    a, c = runs
    same = api.compare(a, a.path)
    assert same.verdict == "no regression" and not same.regression
    assert "Comparison" in same.markdown()
    ch = api.compare(a, c).changes  # timings may move on a shared machine; nothing else may
    assert list(ch.columns[:7]) == ["kind", "severity", *KEY_COLUMNS]
    assert set(ch["kind"]) <= {"timing", "memory"}, ch[["kind", "what", "detail"]]


def test_report_writes_tables_and_summary(runs):
    a, _ = runs
    md = a.report()
    assert md.is_file()
    summ = a.summary()
    assert summ["families"]["ik_tracking"]["runs"] == 2


@pytest.mark.parametrize(
    "kw, words",
    [
        (dict(family="ik_trackin"), "did you mean 'ik_tracking'"),
        (dict(family="ik_tracking", executor="threads"), "executor 'threads'"),
        (dict(family="ik_tracking", repeat=0), "--repeat must be a positive integer"),
    ],
)
def test_errors_raise_one_type_with_the_cli_line(tmp_path, kw, words):
    with pytest.raises(api.TrajbenchError, match=words) as e:
        api.run(out=tmp_path, **kw)
    assert "\n" not in str(e.value)
    if "executor" not in kw:  # the CLI prints the same line (argparse checks --executor itself)
        flag = [f"--{k}={v}" for k, v in kw.items()]
        p = bench_run("run", *flag, "--out", str(tmp_path), env=PLAIN)
        assert p.returncode == 2 and p.stderr.strip() == f"trajbench: error: {e.value}"


def test_load_refuses_a_folder_that_is_no_run(tmp_path):
    with pytest.raises(api.TrajbenchError, match="no run.json"):
        api.load(tmp_path)
    with pytest.raises(api.TrajbenchError, match="does not exist"):
        api.load(tmp_path / "missing")


def _readme_block(heading: str) -> str:
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text.split(f"## {heading}\n", 1)[1]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


def test_readme_api_example_runs(tmp_path):
    code = _readme_block("Python API").replace('out="results"', f'out="{tmp_path}"')
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert "no regression" in p.stdout and "track_err_max" in p.stdout


def test_readme_own_solver_snippet_makes_a_backend(monkeypatch):
    """The README's ten lines, with ``my_solve`` a solver of the test plugin's."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent / "plugin"))
    from trajbench_demo_plugin import DemoQuadprog

    from bench.backends.base import make_from
    from bench.backends.qp import QP
    from tests.test_backends import PROBLEMS

    def my_solve(P, q, G, h, A, b, lb, ub):
        x, _, _, it, t, y, z, zb = DemoQuadprog()._solve(QP(P, q, G, h, A, b, lb, ub), None)
        return x, y, z, zb, it, t

    ns = {"my_solve": my_solve}
    exec(_readme_block("Benchmark your own solver"), ns)  # noqa: S102 - the README's own code
    infos = {i.name: i for i in ns["register"]()}
    backend = make_from(infos, "mine:solver", "QP", settings="default", time_limit=None)
    for make in PROBLEMS.values():
        qp, x_star = make()
        res = backend.solve(qp)
        assert res.found and np.abs(res.x - x_star).max() < 1e-9
        assert max(res.primal_residual, res.dual_residual, res.duality_gap) < 1e-9


def test_detail_reads_an_extra_table_typed(tmp_path):
    run = api.run(family="ik_targets", instance="planar3r_100", method="dls", backend="numpy",
                  executor="serial", out=tmp_path, rerun=False)  # fmt: skip
    assert run.tables == ["ik_targets_detail"]
    d = run.detail("ik_targets_detail")
    row = run.frame("ik_targets").iloc[0]
    assert len(d) == 100 and d["target"].nunique() == 100
    assert d["success"].dtype == bool and d["time_s"].dtype == float
    assert d["success"].mean() == pytest.approx(row["success_rate"])
    with pytest.raises(api.TrajbenchError, match="no table 'nope'; it has ik_targets_detail"):
        run.detail("nope")
