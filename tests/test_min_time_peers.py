"""The min_time peers against independent references: Drake's plant against pinocchio's
dynamics, Drake's TOPP-RA against toppra on the same grid, ruckig against the closed-form
1-D optimum of a line; where each cannot run it says so; every method's solve() called twice
does the same work (the harness may batch calls, issue 17)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.case import run_inline
from bench.registry import Ctx, get_family, resolve_method
from problems.min_time import instance as mt
from problems.robots import load_robot
from tests.helpers import with_grid

FAM = "min_time"


def row(instance, method, backend=None, gridpoints=None, **over):
    """One case in-process; ``gridpoints`` is the method's parameter (its discretisation)."""
    spec = with_grid(FAM, method, gridpoints)
    return run_inline(FAM, instance, spec, backend=backend, overrides=over or None).row


def ctx_for(instance, method, backend=None, **over):
    fam = get_family(FAM)
    params = fam.resolve_params(dict(mt.INSTANCES.get(instance, {}), **over), "t")
    inst = mt.build(params)
    m, mp, _ = resolve_method(fam, method)
    return Ctx(fam, instance, inst, params, m, mp, backend or m.default_backend, "default")


# ---------------------------------------------------------------- Drake


@pytest.mark.parametrize("robot", ["planar2r", "planar3r", "puma560", "panda", "ur5"])
def test_drake_plant_has_the_suites_dynamics(robot):
    """Drake's M v̇ + C v − τ_g on the plant drake_toppra builds (the URDF, or the DH table)
    equals pinocchio's RNEA of the suite's model at random states."""
    pytest.importorskip("pydrake")
    import pinocchio as pin

    from problems.min_time.drake_method import drake_plant

    r = load_robot(robot)
    dp = drake_plant(r)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, v, a = r.random_q(rng), rng.normal(size=r.n), rng.normal(size=r.n)
        ref = pin.rnea(r.model, r.data, q, v, a)
        assert np.allclose(dp.inverse_dynamics(q, v, a), ref, atol=1e-10, rtol=0)


@pytest.mark.parametrize(
    "instance,N", [("panda_spline", 200), ("puma560_spline", 200), ("ur5_line", 300)]
)
def test_drake_and_toppra_agree_on_the_same_grid(instance, N):
    pytest.importorskip("pydrake")
    t = row(instance, "toppra", gridpoints=N)
    d = row(instance, "drake_toppra", gridpoints=N)
    assert d["status"] == "ok", d["message"]
    assert d["duration_s"] == pytest.approx(t["duration_s"], rel=1e-3)
    assert d["gap_vs_ref_pct"] == pytest.approx(0.0, abs=0.1)  # the suite's same-grid reference


def test_drake_torque_excess_at_the_final_grid_point_is_caught():
    """Drake repeats the last interval's own constraint at the final grid point instead of the
    final point's: decelerating into the end, the re-sampled torque exceeds the limit (by 1 %
    at N = 200 on planar2r_spline), and the suite's check says so."""
    pytest.importorskip("pydrake")
    d = row("planar2r_spline", "drake_toppra", gridpoints=200)
    assert d["status"] == "ok" and not d["solved"]
    assert d["torque_violation"] > 5e-3 and "torque_violation" in d["message"]


def test_drake_grid_and_discretisation_are_parameters():
    pytest.importorskip("pydrake")
    a = row("panda_spline", "drake_toppra(gridpoints=400)")
    b = row("panda_spline", "drake_toppra(discretisation=collocation)")
    assert a["method"] == "drake_toppra(gridpoints=400)" and a["gridpoints"] == 400
    ref = row("panda_spline", "toppra", gridpoints=400)
    assert a["duration_s"] == pytest.approx(ref["duration_s"], rel=1e-3)
    assert b["status"] == "ok" and b["gap_vs_ref_pct"] == pytest.approx(0.0, abs=0.1), b["message"]


def test_drake_skips_what_it_cannot_run(monkeypatch):
    pytest.importorskip("pydrake")
    r = row("panda_line_jerk", "drake_toppra")
    assert r["status"] == "skipped" and "cannot honour a jerk limit" in r["message"]
    from problems.min_time import drake_method

    monkeypatch.setattr(drake_method, "robot_urdf", lambda robot: None)
    monkeypatch.setattr(drake_method, "_PLANTS", {})
    ctx = ctx_for("panda_spline", "drake_toppra")
    out = ctx.method.prepare(ctx)()
    assert out.status == "skipped" and "neither a URDF file nor a DH table" in out.message


# ---------------------------------------------------------------- ruckig


@pytest.mark.parametrize(
    "instance", ["single_joint_trapezoid", "panda_line_jerk", "ur5_line_jerk", "panda_line_accel"]
)
def test_ruckig_on_lines_is_the_closed_form(instance):
    pytest.importorskip("ruckig")
    inst = mt.build(get_family(FAM).resolve_params(dict(mt.INSTANCES[instance]), "t"))
    r = row(instance, "ruckig")
    assert r["status"] == "ok" and r["success"], r["message"]
    assert r["duration_s"] == pytest.approx(inst.known_optimum, rel=1e-7)
    assert r["path_deviation"] <= 1e-9


def test_ruckig_skips_curves_and_torque_limits():
    pytest.importorskip("ruckig")
    for inst, why in (("panda_spline_jerk", "not a straight"), ("ur5_line", "a torque limit")):
        r = row(inst, "ruckig")
        assert r["status"] == "skipped" and why in r["message"]


# ---------------------------------------------------------------- re-entrant solve()

REENTRANT = [
    ("planar2r_spline", "toppra", None),
    ("planar2r_spline", "toppra(normalise=false)", None),
    ("planar2r_spline", "convex", "direct:clarabel-socp"),
    ("planar2r_spline", "convex(tuning=fast,build=setup)", "direct:clarabel-socp"),
    ("planar2r_spline", "convex", "direct:ecos-socp"),
    ("planar2r_spline", "convex", "casadi:ipopt"),
    ("planar2r_spline", "collocation(codegen=false)", None),
    ("planar2r_spline", "collocation(codegen=false,warm_start=path)", None),
    ("planar2r_spline", "poly345", None),
    ("planar2r_spline", "drake_toppra", None),
    ("single_joint_trapezoid", "ruckig", None),
]


@pytest.mark.parametrize("instance,method,backend", REENTRANT)
def test_solve_called_twice_does_the_same_work(instance, method, backend):
    if method.startswith("drake"):
        pytest.importorskip("pydrake")
    if method.startswith("ruckig"):
        pytest.importorskip("ruckig")
    ctx = ctx_for(instance, method, backend)
    solve = ctx.method.prepare(ctx)
    a, b = solve(), solve()
    assert a.status == b.status == "ok"
    assert a.duration == b.duration and a.iterations == b.iterations
    t = np.linspace(0.0, a.duration, 97)
    for x, y in zip(a.sample(t), b.sample(t)):
        assert np.array_equal(x, y)
    assert math.isfinite(a.duration)
