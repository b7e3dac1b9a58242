"""Plugins by entry point: the tiny distribution in tests/plugin (its committed dist-info put on
the path, for this process and for the workers) adds a QP backend, a family and a robot; its
broken entry point is listed as unavailable with the reason."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from bench import api
from bench.cli import main
from bench.settings import PRESETS, SETTINGS_TOL

PLUGIN = Path(__file__).resolve().parent / "plugin"


@pytest.fixture
def plugin(monkeypatch):
    monkeypatch.syspath_prepend(str(PLUGIN))
    path = os.pathsep.join([str(PLUGIN), *filter(None, [os.environ.get("PYTHONPATH")])])
    monkeypatch.setenv("PYTHONPATH", path)  # the workers find it too
    api.reload_plugins()
    yield
    monkeypatch.undo()
    api.reload_plugins()


def test_list_shows_each_plugin_with_its_package_and_the_broken_one_with_its_reason(plugin, capsys):
    main(["list", "plugins"])
    out = capsys.readouterr().out.splitlines()
    rows = {ln.split()[1]: ln for ln in out[1:]}
    for name in ("demo", "demo_lsq", "demo_arm3"):
        assert "trajbench-demo-plugin 0.1.0" in rows[name] and " ok " in rows[name]
    assert "unavailable" in rows["broken"]
    assert "No module named 'trajbench_demo_plugin_missing_dependency'" in rows["broken"]
    main(["list", "backends", "--all"])
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("demo:quadprog"))
    assert "yes" in line and "[plugin: trajbench-demo-plugin]" in line
    assert any(ln.startswith("broken:*") and " no " in ln for ln in out.splitlines())
    nlp = next(ln for ln in out.splitlines() if ln.startswith("demo:ipopt"))
    assert " nlp " in nlp and "[plugin: trajbench-demo-plugin]" in nlp
    main(["list", "families"])
    assert "demo_lsq" in capsys.readouterr().out
    main(["list", "robots"])
    assert "demo_arm3 (n = 3" in capsys.readouterr().out


def test_without_the_plugin_nothing_of_it_is_listed(capsys):
    api.reload_plugins()
    main(["list", "plugins"])
    assert "trajbench-demo-plugin" not in capsys.readouterr().out
    main(["list", "backends", "--all"])
    assert "demo:quadprog" not in capsys.readouterr().out


def test_plugin_backend_solves_the_qp_test_set(plugin):
    from bench.backends import make_qp
    from tests.test_backends import PROBLEMS, X_FACTOR, _infeasible

    for preset in PRESETS:
        b = make_qp("demo:quadprog", preset)
        tol = SETTINGS_TOL[preset]
        for name, make in PROBLEMS.items():
            qp, x_star = make()
            res = b.solve(qp)
            assert res.found, (name, res.status)
            assert np.abs(res.x - x_star).max() <= X_FACTOR * tol, name
            assert max(res.primal_residual, res.dual_residual, res.duality_gap) <= tol, name
    res = make_qp("demo:quadprog").solve(_infeasible())
    assert not res.found and "inconsistent" in res.status


def test_plugin_family_is_in_the_quick_suite_and_its_backend_runs_in_a_family(plugin, tmp_path):
    from bench.suites import builtin_suite

    quick = builtin_suite("quick")
    sel = [s for s in quick.selections if s.family == "demo_lsq"]
    assert [s.backends for s in sel] == [["demo:quadprog", "direct:daqp"], ["demo:ipopt"]]
    run = api.run(
        "quick", family="demo_lsq", executor="serial", out=tmp_path, run_id="q", rerun=False
    )
    df = run.frame("demo_lsq")  # the plugin's QP and NLP backends, and one of ours
    assert sorted(df["backend"]) == ["demo:ipopt", "demo:quadprog", "direct:daqp"]
    assert df["status"].eq("ok").all() and df["success"].all(), df["message"].tolist()
    assert (df["x_error"] <= 1e-6).all()
    # the plugin's backend in a built-in family (the workers load the plugin too)
    run = api.run(
        family="ik_tracking",
        instance="planar3r_shoulder_e0.01",
        method="qp",
        backend="demo:quadprog,direct:daqp",
        executor="serial",
        out=tmp_path,
        run_id="t",
        rerun=False,
    )
    df = run.frame("ik_tracking").set_index("backend")
    assert df.loc["demo:quadprog", "success"], df.loc["demo:quadprog", "message"]
    assert df.loc["demo:quadprog", "track_err_max"] == pytest.approx(
        df.loc["direct:daqp", "track_err_max"], rel=1e-6
    )


def test_plugin_robot_is_a_robot_name(plugin):
    from bench.registry import get_family
    from problems.robots import list_robots, load_robot

    assert "demo_arm3" in list_robots()
    r = load_robot("demo_arm3")
    assert r.n == 3
    T = r.fk(np.zeros(3))  # the DH table of the plugin at q = 0: x = 0.4 + 0.35, z = 0.3
    assert np.allclose(T[:3, 3], [0.75, 0.0, 0.3], atol=1e-4)
    # accepted where an instance names a robot, then judged by what the family needs
    with pytest.raises(api.TrajbenchError, match="robot demo_arm3 .n = 3. no redundancy"):
        get_family("redundancy").resolve_params({"robot": "demo_arm3"}, "redundancy/x")
