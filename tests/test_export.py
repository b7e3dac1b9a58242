"""``trajbench export qp-testset``: the written problems are exactly the QPs the ``qp`` methods
solve (read back through qpbenchmark's own test-set class), the metadata traces each to its
instance and QP call, and qpbenchmark's unchanged command line runs the set offline and
writes its results."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.export import NAME, record_case
from tests.helpers import bench_run

CASES = {"ik_tracking": "planar3r_shoulder_e0.01", "redundancy": "planar3r_line"}
EVERY = 1000


@pytest.fixture(scope="module")
def testset(tmp_path_factory):
    d = tmp_path_factory.mktemp("qpset") / "set"
    p = bench_run(
        "export", "qp-testset", "--family", ",".join(CASES), "--instance",
        ",".join(CASES.values()), "--every", str(EVERY), "--out", str(d),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert "6 QPs (ik_tracking 5, redundancy 1)" in p.stdout
    return d


def test_problems_are_the_qps_the_methods_solve_read_back_by_qpbenchmark(testset):
    from qpbenchmark.benchmark import load_test_set

    problems = {p.name: p for p in load_test_set(str(testset / f"{NAME}.py"))}
    meta = pd.read_csv(testset / "data" / f"{NAME}_meta.csv")
    assert sorted(problems) == sorted(meta["problem"])
    assert (meta["call"] % EVERY == 0).all()
    for fam, inst in CASES.items():
        recs = record_case(fam, inst)  # independent of the files: run the method again
        rows = meta[meta["family"] == fam]
        assert (rows["instance"] == inst).all() and (rows["calls_in_solve"] == len(recs)).all()
        for _, row in rows.iterrows():
            qp, pb = recs[row["call"]].qp, problems[row["problem"]]
            for k in ("P", "q", "A", "b", "lb", "ub"):
                want, got = getattr(qp, k), getattr(pb, k)
                assert (want is None) == (got is None), (row["problem"], k)
                if want is not None:
                    assert np.array_equal(np.asarray(got).reshape(want.shape), want), k
            assert pb.G is None and qp.G is None


def test_qpbenchmark_cli_runs_the_set_offline_with_two_solvers(testset):
    exe = Path(sys.executable).with_name("qpbenchmark")
    offline = ["unshare", "-n"] if shutil.which("unshare") else []
    if offline and subprocess.run([*offline, "true"], check=False).returncode != 0:
        offline = []  # no user namespace here: run without the network cut
    results = testset / "results" / f"{NAME}.csv"
    for solver in ("daqp", "proxqp"):
        p = subprocess.run(
            [*offline, str(exe), f"{NAME}.py", "--results-path", str(results), "run",
             "--solver", solver, "--author", "trajbench"],
            cwd=testset, capture_output=True, text=True, timeout=300, check=False,
        )  # fmt: skip
        assert p.returncode == 0, p.stderr[-2000:]
    df = pd.read_csv(results)
    meta = pd.read_csv(testset / "data" / f"{NAME}_meta.csv")
    settings = {"default", "high_accuracy", "low_accuracy", "mid_accuracy"}
    assert set(df["solver"]) == {"daqp", "proxqp"} and set(df["settings"]) == settings
    assert len(df) == len(meta) * 2 * len(settings)
    assert set(df["problem"]) == set(meta["problem"])
    assert (df["runtime"] > 0).all()
    # these small strictly convex QPs are feasible: daqp solves every one at high accuracy
    hi = df[(df["solver"] == "daqp") & (df["settings"] == "high_accuracy")]
    assert hi["found"].all() and (hi["primal_residual"] < 1e-9).all()
    assert (testset / "results" / f"{NAME}.md").is_file()  # qpbenchmark's own report


@pytest.mark.parametrize(
    "args, words",
    [
        (["--family", "synthesis"], "is not one of redundancy, ik_tracking, ik_targets"),
        (["--family", "ik_tracking", "--instance", "nope"], "instance 'nope' is in none"),
        (["--family", "ik_tracking", "--every", "0"], "--every must be a positive integer"),
    ],
)
def test_bad_export_arguments_are_one_line(tmp_path, args, words):
    p = bench_run("export", "qp-testset", *args, "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and words in p.stderr and len(p.stderr.strip().splitlines()) == 1
