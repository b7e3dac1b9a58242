"""Tests of the min_time family (issue 7): closed forms, cross-method agreement on the same
discretisation, the seed's 3-4-5 / cycloidal baselines, grid convergence, infeasibility.

Instances with dynamics are checked at 1000 grid points on three of them (planar2r_accel,
puma560_spline, panda_spline) to keep the file fast; scripts/bench_min_time.py covers all."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from bench.case import run_inline
from bench.registry import InputError, get_family
from problems.min_time import instance as mt
from problems.min_time.cartesian import joint_waypoints
from problems.min_time.scaled import scaled_duration
from problems.min_time.trajectory import (
    PEAKS,
    NaturalSpline,
    cycloidal,
    poly345,
)
from tests.helpers import with_grid

FAM = "min_time"


def row(instance, method, backend=None, gridpoints=None, **over):
    """One case in-process; ``gridpoints`` is the method's parameter (its discretisation)."""
    spec = with_grid(FAM, method, gridpoints)
    return run_inline(FAM, instance, spec, backend=backend, overrides=over or None).row


# ---------------------------------------------------------------- primitives (seed §5.2–§5.5)


def test_natural_spline_matches_scipy_and_seed_end_conditions():
    rng = np.random.default_rng(3)
    W = rng.normal(size=(6, 3))
    sp = NaturalSpline.through(W)
    ref = CubicSpline(sp.knots, W, bc_type="natural")
    s = np.linspace(0, 1, 777)
    for order in range(3):
        assert np.allclose(sp(s, order), ref(s, order), atol=1e-10)
    assert np.allclose(sp(sp.knots), W, atol=1e-12)
    assert np.allclose(sp(np.array([0.0, 1.0]), 2), 0.0, atol=1e-10)  # s''_1 = s''_N = 0


def test_two_waypoints_give_a_straight_line_linear_in_s():
    sp = NaturalSpline.through([[0.0, 1.0], [2.0, -1.0]])
    s = np.linspace(0, 1, 11)
    assert np.allclose(sp(s), np.outer(1 - s, [0, 1]) + np.outer(s, [2, -1]))
    assert np.allclose(sp(s, 2), 0.0)


@pytest.mark.parametrize("form,fn", [("poly345", poly345), ("cycloidal", cycloidal)])
def test_normal_forms_boundary_conditions_and_peaks(form, fn):
    t = np.linspace(0, 1, 200001)
    s, ds, dds = fn(t)
    assert np.allclose(
        [s[0], s[-1], ds[0], ds[-1], dds[0], dds[-1]], [0, 1, 0, 0, 0, 0], atol=1e-12
    )
    assert np.max(ds) == pytest.approx(PEAKS[form][0], rel=1e-9)  # eqs 5.3 / 5.5
    assert np.max(np.abs(dds)) == pytest.approx(PEAKS[form][1], rel=1e-8)  # eqs 5.4 / 5.6
    # derivatives consistent with s itself
    assert np.allclose(np.gradient(s, t), ds, atol=1e-4)


# ---------------------------------------------------------------- closed form: trapezoid


def _trapezoid_T():
    p = mt.INSTANCES["single_joint_trapezoid"]
    d = abs(p["waypoints"][1][0] - p["waypoints"][0][0])
    from problems.robots import load_robot

    v = p["velocity_scale"] * load_robot("planar2r").qd_max[0]
    a = p["acceleration_limit"]
    assert d > v * v / a  # the trapezoid has a cruise phase
    return d / v + v / a


@pytest.mark.parametrize(
    "method,backend",
    [("toppra", None), ("convex", "casadi:ipopt"), ("convex", "direct:clarabel-socp")],
)
def test_single_joint_trapezoid_matches_closed_form(method, backend):
    r = row("single_joint_trapezoid", method, backend, gridpoints=1000)
    assert r["status"] == "ok" and r["success"], r["message"]
    assert r["duration_s"] == pytest.approx(_trapezoid_T(), rel=5e-3)


# ---------------------------------------------------------------- toppra vs convex, dynamics

DYN_CASES = [
    ("planar2r_accel", "casadi:ipopt"),
    ("puma560_spline", "direct:clarabel-socp"),
    ("panda_spline", "direct:clarabel-socp"),
]


def _toppra_and_convex_agree(instance: str, backend: str, gridpoints: int) -> None:
    """Both pass the re-sampled checks and find the same duration to 0.5 %."""
    a = row(instance, "toppra", gridpoints=gridpoints)
    b = row(instance, "convex", backend, gridpoints=gridpoints)
    for r in (a, b):
        assert r["status"] == "ok" and r["success"], (r["method"], r["message"])
        assert r["torque_violation"] <= 1e-3 and r["vel_violation"] <= 1e-3
        assert r["path_deviation"] <= 1e-6 and r["endpoint_error"] <= 1e-6
    assert b["duration_s"] == pytest.approx(a["duration_s"], rel=5e-3)


@pytest.mark.parametrize("instance,backend", DYN_CASES)
def test_toppra_and_convex_agree_and_pass_resampled_checks(instance, backend):
    _toppra_and_convex_agree(instance, backend, 1000)


def test_socp_backends_and_ipopt_agree():
    d = [
        row("planar2r_spline", "convex", be)["duration_s"]
        for be in ("casadi:ipopt", "direct:clarabel-socp", "direct:ecos-socp")
    ]
    assert max(d) - min(d) <= 1e-4 * min(d)


def test_collocation_close_to_toppra():
    a = row("planar2r_spline", "toppra")
    c = row("planar2r_spline", "collocation")
    assert c["status"] == "ok" and c["success"], c["message"]
    assert c["duration_s"] == pytest.approx(a["duration_s"], rel=5e-3)


# ---------------------------------------------------------------- baselines (seed §5.2–§5.3)


@pytest.mark.parametrize(
    "instance",
    [i for i in mt.INSTANCES if "infeasible" not in i and i not in mt.JERK_INSTANCES],
)
def test_baselines_never_faster_than_toppra(instance):
    t = row(instance, "toppra")
    assert t["status"] == "ok"
    for m in ("poly345", "cycloidal"):
        r = row(instance, m)
        # solved: feasible at the minimal T of its shape; never the task (≥ 20 % too slow)
        assert r["status"] == "ok" and r["solved"], (m, r["message"])
        assert r["duration_s"] >= t["duration_s"]


def test_poly345_is_20_1_percent_slower_on_acceleration_limited_line():
    p = mt.INSTANCES["panda_line_accel"]
    dq = np.subtract(p["waypoints"][1], p["waypoints"][0])
    acc = np.asarray(p["acceleration_limit"])
    T_opt = 2.0 * math.sqrt(np.max(np.abs(dq) / acc))  # bang-bang optimum
    t = row("panda_line_accel", "toppra", gridpoints=1000)
    assert t["duration_s"] == pytest.approx(T_opt, rel=1e-3)
    r = row("panda_line_accel", "poly345")
    # seed 5.4: q̈ peak = (10/√3) Δq / T², independent of the suite's min_duration_straight
    assert r["duration_s"] == pytest.approx(
        math.sqrt(np.max(10.0 / math.sqrt(3.0) * np.abs(dq) / acc)), rel=1e-12
    )
    slow = 100.0 * (r["duration_s"] / t["duration_s"] - 1.0)
    assert slow == pytest.approx(20.1, abs=0.5)
    c = row("panda_line_accel", "cycloidal")
    assert 100.0 * (c["duration_s"] / T_opt - 1.0) == pytest.approx(25.3, abs=0.5)


# ---------------------------------------------------------------- grid convergence


def _toppra_called_directly(instance: str, gridpoints: int, **over) -> float:
    """toppra's own API, the way its users call it, on the instance's definition read here:
    scipy's natural cubic spline through the waypoints on chord-length knots (through
    ``toppra.SplineInterpolator``), the limits computed from the robot's published
    qd_max / tau_max and the instance's scales, pinocchio's RNEA, TOPPRA with
    ParametrizeConstAccel on a uniform grid. Independent of the suite's toppra wrapper, its
    normalisation and its spline."""
    import pinocchio as pin
    import toppra as ta
    import toppra.algorithm as algo
    from toppra import constraint

    from problems.robots import load_robot

    p = dict(mt.INSTANCES[instance], **over)
    robot = load_robot(p["robot"])
    W = np.asarray(p["waypoints"], float)
    seg = np.linalg.norm(np.diff(W, axis=0), axis=1)
    path = ta.SplineInterpolator(np.r_[0, np.cumsum(seg)] / seg.sum(), W, bc_type="natural")
    cons = []
    if p.get("velocity_scale", 1.0) > 0:
        v = p.get("velocity_scale", 1.0) * robot.qd_max
        cons.append(constraint.JointVelocityConstraint(np.vstack([-v, v]).T))
    if p.get("acceleration_limit") is not None:
        a = np.broadcast_to(np.asarray(p["acceleration_limit"], float), (robot.n,))
        cons.append(
            constraint.JointAccelerationConstraint(
                np.vstack([-a, a]).T, constraint.DiscretizationType.Interpolation
            )
        )
    if p.get("torque_scale"):
        e = p["torque_scale"] * robot.tau_max
        model = robot.model
        data = model.createData()

        def inv_dyn(q, qd, qdd):
            return pin.rnea(model, data, q, qd, qdd)

        cons.append(
            constraint.JointTorqueConstraint(
                inv_dyn,
                np.vstack([-e, e]).T,
                np.zeros(robot.n),
                constraint.DiscretizationType.Interpolation,
            )
        )
    alg = algo.TOPPRA(
        cons, path, gridpoints=np.linspace(0, 1, gridpoints), parametrizer="ParametrizeConstAccel"
    )
    return float(alg.compute_trajectory(0, 0).duration)


@pytest.mark.parametrize("instance", ["planar2r_accel", "panda_spline", "puma560_spline"])
def test_suite_toppra_and_convex_equal_toppra_called_directly(instance):
    """The suite's toppra (normalised, its own spline and limits) and its convex SOCP on the
    same grid reach the duration of toppra's own API called on the instance's definition."""
    ref = _toppra_called_directly(instance, 1000)
    t = row(instance, "toppra", gridpoints=1000)
    c = row(instance, "convex", "direct:clarabel-socp", gridpoints=1000)
    for r in (t, c):
        assert r["status"] == "ok" and r["success"], (r["method"], r["message"])
        assert r["duration_s"] == pytest.approx(ref, rel=1e-3), r["method"]


def test_durations_converge_as_grid_is_refined():
    """toppra's duration approaches the continuous optimum at about first order in N, the
    limit taken from two other algorithms: the convex SOCP at 4000 grid points and the
    collocation (a time-domain NLP, no path grid) at 1000 time nodes."""
    grids = (50, 100, 200, 500, 1000, 2000)
    T = np.array([row("planar2r_spline", "toppra", gridpoints=n)["duration_s"] for n in grids])
    socp = row("planar2r_spline", "convex", "direct:clarabel-socp", gridpoints=4000)
    coll = row("planar2r_spline", "collocation", gridpoints=1000)
    for r in (socp, coll):
        assert r["status"] == "ok" and r["success"], (r["method"], r["message"])
    T_inf = socp["duration_s"]
    assert coll["duration_s"] == pytest.approx(T_inf, rel=1e-3)
    err = np.abs(T - T_inf)
    assert np.all(np.diff(err) < 0)  # monotone convergence
    assert err[-1] < 0.2 * err[0]
    rate = np.polyfit(np.log(grids[:-1]), np.log(err[:-1]), 1)[0]
    assert rate < -0.7  # at least ~first order (TOPP-RA's Interpolation scheme)


# ---------------------------------------------------------------- infeasible instance

ALL_METHODS = [
    ("toppra", None),
    ("convex", "casadi:ipopt"),
    ("convex", "direct:clarabel-socp"),
    ("convex", "direct:ecos-socp"),
    ("collocation", None),
    ("poly345", None),
    ("cycloidal", None),
]


@pytest.mark.parametrize("method,backend", ALL_METHODS)
def test_infeasible_instance_reports_infeasible(method, backend):
    r = row("planar2r_infeasible", method, backend, gridpoints=60)
    assert r["status"] == "infeasible", r
    assert not r["success"]
    assert math.isnan(r["duration_s"])
    assert "gravity load" in r["message"]


# ---------------------------------------------------------------- the suite's own checks


@pytest.mark.parametrize("vscale,key", [(1.0, "vel_violation"), (0.0, "torque_violation")])
def test_resampled_checks_catch_a_too_fast_trajectory(vscale, key):
    fam = get_family(FAM)
    params = fam.resolve_params(dict(mt.INSTANCES["planar2r_spline"], velocity_scale=vscale), "t")
    inst = mt.build(params)
    _, T, _, _ = scaled_duration(inst, "poly345")
    from bench.registry import Ctx
    from problems.min_time.trajectory import ScaledTimeLaw, joint_motion

    ctx = Ctx(fam, "planar2r_spline", inst, params, fam.methods["poly345"], {}, "numpy", "default")
    for scale, ok in ((1.0, True), (0.97, False)):
        law = ScaledTimeLaw("poly345", scale * T)
        out = mt.MinTimeOutput(
            "ok", duration=scale * T, sample=lambda t, law=law: joint_motion(inst.path, law, t)
        )
        o = fam.evaluate(ctx, out)
        assert o.solved is ok, o.message  # feasible (and minimal for its shape) or not
        assert o.meets_task is False  # a 3-4-5 profile is far from the optimum
        if not ok:
            assert o.metrics[key] > 1e-2
    # a trajectory off the path is caught too
    law = ScaledTimeLaw("poly345", T)

    def off(t):
        q, qd, qdd = joint_motion(inst.path, law, t)
        return q + 1e-3 * np.sin(np.pi * t / T)[:, None], qd, qdd

    o = fam.evaluate(ctx, mt.MinTimeOutput("ok", duration=T, sample=off))
    assert not o.solved and o.metrics["path_deviation"] > 1e-4


def test_torque_recomputation_matches_closed_form_planar2r():
    """The RNEA used by the checks equals the closed-form 2R rod dynamics (seed §3.3)."""
    from problems.robots import load_robot

    r = load_robot("planar2r")
    q, qd, qdd = np.array([0.3, -0.7]), np.array([1.1, -0.4]), np.array([0.5, 2.0])
    m, a, g = 1.0, 1.0, 9.81
    I = m * a * a / 12
    c2 = math.cos(q[1])
    M11 = 2 * I + m * (a / 2) ** 2 + m * (a * a + (a / 2) ** 2 + 2 * a * (a / 2) * c2)
    M12 = I + m * ((a / 2) ** 2 + a * (a / 2) * c2)
    M22 = I + m * (a / 2) ** 2
    h = m * a * (a / 2) * math.sin(q[1])
    C = np.array([-h * qd[1] * (2 * qd[0] + qd[1]), h * qd[0] ** 2])
    G = np.array(
        [
            m * g * (a / 2) * math.cos(q[0])
            + m * g * (a * math.cos(q[0]) + a / 2 * math.cos(q[0] + q[1])),
            m * g * a / 2 * math.cos(q[0] + q[1]),
        ]
    )
    tau = np.array([[M11, M12], [M12, M22]]) @ qdd + C + G
    assert np.allclose(r.rnea(q, qd, qdd), tau, atol=1e-9)


def test_bad_parameters_are_rejected_with_one_sentence():
    fam = get_family(FAM)
    with pytest.raises(InputError, match="waypoints"):
        fam.resolve_params({"robot": "planar2r", "waypoints": [[0, 0, 0], [1, 1, 1]]}, "x")
    with pytest.raises(InputError, match="acceleration_limit"):
        fam.resolve_params(
            {
                "robot": "planar2r",
                "waypoints": [[0, 0], [1, 1]],
                "acceleration_limit": [1.0, 2.0, 3.0],
            },
            "x",
        )
    with pytest.raises(InputError, match="no dynamics"):
        fam.resolve_params(
            {
                "robot": "stanford",
                "waypoints": [[0, 0, 0.5, 0, 0, 0], [0.3, 0.2, 0.6, 0, 0, 0]],
                "torque_scale": 1.0,
            },
            "x",
        )


# ---------------------------------------------------------------- Cartesian paths (IK-mapped)


def _cartesian_line_instance():
    fam = get_family(FAM)
    params = fam.resolve_params(mt.INSTANCES["panda_cartesian_line"], "t")
    return params, joint_waypoints(params)


def test_cartesian_line_ik_path_lies_on_the_line_at_fixed_orientation():
    from scipy.spatial.transform import Rotation

    from problems.robots import load_robot

    params, W = _cartesian_line_instance()
    robot = load_robot("panda")
    T0 = robot.fk(robot.q_nominal)
    p0, R0 = T0[:3, 3], T0[:3, :3]
    d = np.asarray(params["displacement"])
    assert np.linalg.norm(d) == pytest.approx(0.3)
    assert W.shape == (params["ik_points"], 7)
    assert np.allclose(W[0], robot.q_nominal, atol=1e-9)
    u = d / np.linalg.norm(d)
    sig = []
    for q in W:
        assert robot.within_limits(q)
        T = robot.fk(q)
        r = T[:3, 3] - p0
        assert np.linalg.norm(r - (r @ u) * u) <= 1e-6  # on the line
        assert Rotation.from_matrix(R0 @ T[:3, :3].T).magnitude() <= 1e-6  # orientation fixed
        sig.append(r @ u)
    assert sig[0] == pytest.approx(0.0, abs=1e-9) and sig[-1] == pytest.approx(0.3, abs=1e-9)
    assert np.all(np.diff(sig) > 0)  # monotone along the line
    # the spline every method sees interpolates exactly these joint samples
    inst_path = NaturalSpline.through(W)
    assert np.allclose(inst_path(inst_path.knots), W, atol=1e-12)


def test_toppra_and_convex_agree_on_cartesian_line():
    _toppra_and_convex_agree("panda_cartesian_line", "direct:clarabel-socp", 200)


def test_cartesian_and_waypoints_together_or_bad_cartesian_rejected():
    fam = get_family(FAM)
    user = {
        "robot": "panda",
        "waypoints": mt.INSTANCES["panda_spline"]["waypoints"],
        "cartesian": "line",
        "displacement": [0.0, 0.3, 0.0],
        "torque_scale": 0.4,
    }
    with pytest.raises(InputError, match="either as 'waypoints' or as 'cartesian', not both"):
        fam.resolve_params(user, "x")
    with pytest.raises(InputError, match="'waypoints' is required"):
        fam.resolve_params({"robot": "panda"}, "x")
    with pytest.raises(InputError, match="needs 'displacement'"):
        fam.resolve_params({"robot": "panda", "cartesian": "line"}, "x")
    with pytest.raises(InputError, match="only applies to a 'cartesian' path"):
        fam.resolve_params(dict(mt.INSTANCES["panda_spline"], displacement=[0.1, 0, 0]), "x")
    with pytest.raises(InputError, match="IK of the Cartesian path"):  # out of reach
        fam.resolve_params(
            {"robot": "panda", "cartesian": "line", "displacement": [2.0, 0.0, 0.0]}, "x"
        )


def test_cartesian_circle_returns_to_its_start_point():
    from problems.robots import load_robot

    fam = get_family(FAM)
    params = fam.resolve_params(
        {
            "robot": "panda",
            "cartesian": "circle",
            "radius": 0.08,
            "normal": [0.0, 0.0, 1.0],
            "ik_points": 40,
            "torque_scale": 0.4,
        },
        "t",
    )
    W = joint_waypoints(params)
    robot = load_robot("panda")
    P = np.array([robot.fk(q)[:3, 3] for q in W])
    c = P[:-1].mean(axis=0)  # evenly spaced over one turn: the centre
    assert np.allclose(P[0], P[-1], atol=1e-9)
    assert np.allclose(np.linalg.norm(P[:-1] - c, axis=1), 0.08, atol=1e-6)
    assert np.allclose(P[:, 2], P[0, 2], atol=1e-9)  # in the plane ⟂ normal


# ---------------------------------------------------------------- issue 25 §4, §5


def _case(instance: str, method: str, settings: str = "default"):
    """(Ctx, output) of one min_time case, as bench/case.py runs it."""
    from bench.case import get_instance
    from bench.registry import Ctx, resolve_method

    fam = get_family(FAM)
    m, mp, _ = resolve_method(fam, method)
    params = fam.resolve_params(dict(mt.INSTANCES[instance]), instance)
    inst = get_instance(fam, instance, params)
    ctx = Ctx(fam, instance, inst, params, m, mp, m.default_backend, settings)
    return ctx, m.prepare(ctx)()


def test_suite_differences_are_means_of_the_derivative_within_their_bound():
    """The suite's central differences against closed forms: on q = sin(ωt) within the stated
    h²/6·ω³, h²/12·ω⁴, h²/8·ω⁵ (+ rounding); on a triangle velocity profile (q̈ = ±a, piecewise)
    never above a (the mean-value property: a feasible motion is never flagged), a at the
    samples away from the switch and the ends; a motion that leaves its start at speed v (not
    at rest) shows ≈ v/h."""
    from problems.min_time.checks import differentiate

    h, w = 1e-3, 7.0
    t = np.arange(0.0, 2.0 + h / 2, h)
    d = differentiate(np.sin(w * t)[:, None], h)
    inner = slice(3, -3)
    assert (
        np.abs(d.qd[inner, 0] - w * np.cos(w * t[inner])).max() <= h**2 * w**3 / 6 + d.rounding[0]
    )
    assert np.abs(d.qdd[inner, 0] + w**2 * np.sin(w * t[inner])).max() <= (
        h**2 * w**4 / 12 + d.rounding[1]
    )
    mid = t[inner] + h / 2  # jerk[j] is at the midpoint t_j − h/2
    jer = d.jerk[4:-3, 0]
    assert np.abs(jer + w**3 * np.cos(w * mid)).max() <= h**2 * w**5 / 8 + d.rounding[2] + 1e-9
    a, T = 3.0, 1.0  # rest-to-rest triangle: q̈ = a on [0, T/2), −a after
    tt = np.arange(0.0, T + h / 2, h)
    q = np.where(tt < T / 2, 0.5 * a * tt**2, a * T**2 / 4 - 0.5 * a * (T - tt) ** 2)
    d = differentiate(q[:, None], h)
    assert np.abs(d.qdd).max() <= a * (1 + 1e-9)
    away = (np.abs(tt - T / 2) > 1.5 * h) & (tt > h / 2) & (tt < T - h / 2)
    assert np.allclose(np.abs(d.qdd[away, 0]), a, rtol=1e-6)
    # at 0 and T the stencil reaches into the rest outside: half its weight sees q̈ = 0
    assert d.qdd[0, 0] == pytest.approx(a / 2) and d.qdd[-1, 0] == pytest.approx(-a / 2)
    moving = differentiate((0.5 * tt)[:, None], h)  # leaves q = 0 at 0.5 rad/s
    assert moving.qdd[0, 0] == pytest.approx(0.5 / h)


@pytest.mark.parametrize(
    "instance,method", [("single_joint_trapezoid", "toppra"), ("panda_line_accel", "ruckig")]
)
def test_every_method_is_judged_on_its_q_not_on_the_derivatives_it_reports(instance, method):
    """The same motion whose sample() reports q̇ = q̈ = 0 (hiding a too-fast motion) or twice
    its derivatives (claiming excesses it has not): the suite's checks are unchanged, and a
    motion run 2 % faster is flagged whatever its sample() says of its speed."""
    from dataclasses import replace

    if method == "ruckig":
        pytest.importorskip("ruckig")
    ctx, out = _case(instance, method)
    fam = get_family(FAM)
    honest = fam.evaluate(ctx, out)
    assert honest.solved and honest.meets_task

    def lying(k):
        return replace(
            out, sample=lambda t: (out.sample(t)[0], *(k * x for x in out.sample(t)[1:]))
        )

    keys = ("vel_violation", "acc_violation", "torque_violation", "jerk_violation")
    for k in (0.0, 2.0):
        o = fam.evaluate(ctx, lying(k))
        assert {m: o.metrics[m] for m in keys} == {m: honest.metrics[m] for m in keys}
        assert o.solved and o.meets_task
    f = 1.02
    fast = replace(
        out, duration=out.duration / f, sample=lambda t: (out.sample(f * np.asarray(t))[0], 0, 0)
    )
    o = fam.evaluate(ctx, fast)
    # time scaled by f: q̇ by f, q̈ by f², at the limits they reach (no velocity limit on
    # panda_line_accel)
    vel = f - 1 if ctx.instance.qd_max is not None else 0.0
    assert o.metrics["vel_violation"] == pytest.approx(vel, abs=1e-5)
    assert o.metrics["acc_violation"] == pytest.approx(f * f - 1, abs=1e-5)
    assert not o.solved and not o.meets_task


def test_meets_task_does_not_depend_on_the_solver_preset():
    """One trajectory (toppra's, run 2e-4 faster: an excess of ~4e-4 of a limit) judged at
    every preset: meets_task is the instance's (limit_tolerance 1e-3) at all three; solved
    follows the preset (1e-2 and 1e-3 pass, 1e-4 does not)."""
    from dataclasses import replace

    fam = get_family(FAM)
    f = 1.0002
    verdicts = {}
    for settings in ("low_accuracy", "default", "high_accuracy"):
        ctx, out = _case("single_joint_trapezoid", "toppra", settings)

        def sample(t, o=out):  # q(f t) and its derivatives f q̇(f t), f² q̈(f t)
            q, qd, qdd = o.sample(f * np.asarray(t))
            return q, f * qd, f * f * qdd

        fast = replace(out, duration=out.duration / f, sample=sample)
        o = fam.evaluate(ctx, fast)
        verdicts[settings] = (o.solved, o.meets_task)
        excess = max(o.metrics["vel_violation"], o.metrics["acc_violation"])
        assert 1e-4 < excess < 1e-3, excess
    assert verdicts == {
        "low_accuracy": (True, True),
        "default": (True, True),
        "high_accuracy": (False, True),
    }
