"""Tests of issue 15's min_time work against independent references: closed-form 1-D
time-optimal durations (trapezoid, triangle, jerk-limited s-curve), ruckig, toppra on the same
grid; scale invariance; toppra's robustness problems; jerk limits; failed infeasibility
claims; the SOCP's row pruning and the collocation's row selection (both exact)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.case import run_inline
from bench.registry import Ctx, InputError, get_family, resolve_method
from problems import codegen
from problems.min_time import evaluate as ev
from problems.min_time import instance as mt
from problems.min_time import socp
from problems.min_time.checks import check_trajectory
from problems.min_time.path_data import path_coefficients, second_order_rows, time_scale
from problems.min_time.reference import known_optimum, rest_to_rest_time
from tests.helpers import method_with, with_grid

FAM = "min_time"
NOCG = "collocation(codegen=false)"


def row(instance, method, backend=None, gridpoints=None, **over):
    """One case in-process; ``gridpoints`` is the method's parameter (its discretisation)."""
    spec = with_grid(FAM, method, gridpoints)
    return run_inline(FAM, instance, spec, backend=backend, overrides=over or None).row


def build(instance, **over):
    fam = get_family(FAM)
    return mt.build(fam.resolve_params(dict(mt.INSTANCES.get(instance, {}), **over), "t"))


# ---------------------------------------------------------------- closed forms, ruckig


def test_rest_to_rest_special_cases():
    d, v, a, j = 2.5, 1.5, 2.0, 8.0
    assert rest_to_rest_time(d, v, a) == pytest.approx(d / v + v / a)  # trapezoid
    assert rest_to_rest_time(0.5, v, a) == pytest.approx(2 * math.sqrt(0.5 / a))  # triangle
    assert rest_to_rest_time(1e-3, 10.0, 100.0, 50.0) == pytest.approx((32e-3 / 50.0) ** (1 / 3))
    # velocity and acceleration reached: T = d/v + v/a + a/j
    assert rest_to_rest_time(10.0, v, a, j) == pytest.approx(10.0 / v + v / a + a / j)
    # monotone and continuous in d across the branches
    ds = np.geomspace(1e-6, 10.0, 400)
    T = np.array([rest_to_rest_time(x, v, a, j) for x in ds])
    assert np.all(np.diff(T) > 0)
    assert np.max(np.abs(np.diff(T) / T[:-1])) < 0.05


def test_rest_to_rest_matches_ruckig_in_1d():
    ruckig = pytest.importorskip("ruckig")
    rng = np.random.default_rng(0)
    for _ in range(200):
        d, v = 10 ** rng.uniform(-6, 1), 10 ** rng.uniform(-1, 1)
        a, j = 10 ** rng.uniform(-1, 2), 10 ** rng.uniform(0, 3)
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [d]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
        traj = ruckig.Trajectory(1)
        ruckig.Ruckig(1).calculate(inp, traj)
        assert rest_to_rest_time(d, v, a, j) == pytest.approx(traj.duration, rel=1e-9)


def test_ruckig_phase_sync_with_line_limits_is_the_1d_reduction():
    """ruckig's phase-synchronised multi-joint trajectory with every joint's limits
    proportional to its share of the motion is the straight line, and its duration the 1-D
    closed form on the reduced limits; with raw per-joint limits ruckig is exact whenever it
    stays on the line, and leaves the line (time synchronisation) in other cases."""
    pytest.importorskip("ruckig")
    from problems.min_time.reference import ruckig_line

    rng = np.random.default_rng(1)
    left = 0
    for _ in range(60):
        n = 6
        dq = rng.normal(size=n) * 10 ** rng.uniform(-3, 0)
        V, A, J = rng.uniform(0.5, 3, n), rng.uniform(2, 20, n), rng.uniform(50, 2000, n)
        T_ref, src = known_optimum(np.array([np.zeros(n), dq]), V, A, J)
        assert "s-curve" in src
        T, dev = ruckig_line(dq, V, A, J)
        assert dev < 1e-9 and T == pytest.approx(T_ref, rel=1e-9)
        T_raw, dev_raw = ruckig_line(dq, V, A, J, proportional=False)
        if dev_raw < 1e-9:
            assert T_raw == pytest.approx(T_ref, rel=1e-9)
        else:
            left += 1
            assert T_raw < T_ref  # off the line it is no answer to the path problem
    assert left > 0


def test_known_optima_of_toppra_problems():
    two2 = build("toppra_two_points_2")
    assert two2.known_optimum == pytest.approx(0.002, rel=1e-12)  # the file's optimum
    assert two2.known_optimum == pytest.approx(2 * math.sqrt(1e-4 / 100.0))
    assert build("toppra_two_points_1").known_optimum == pytest.approx(0.2, rel=1e-12)
    sj2 = build("toppra_small_joint_2")  # out and back: two rest-to-rest legs of 1e-5 rad
    assert sj2.known_optimum == pytest.approx(4 * math.sqrt(1e-5 / 1e4), rel=1e-9)
    assert "2 legs" in sj2.known_source
    assert math.isnan(build("planar2r_spline", torque_scale=0.0).known_optimum)  # curved


# ---------------------------------------------------------------- the SOCP


@pytest.mark.parametrize("instance", ["panda_accel", "planar2r_spline", "ur5_line"])
def test_socp_row_pruning_keeps_the_optimum(instance):
    inst = build(instance)
    s = np.linspace(0.0, 1.0, 300)
    rows = second_order_rows(inst, path_coefficients(inst, s))
    B = time_scale(rows)
    full = socp.two_point_rows(rows, s, B, prune=False, loose_vmax=np.inf)
    kept = socp.two_point_rows(rows, s, B)
    assert kept.count + kept.vel.size < 0.5 * (full.count + full.vel.size)
    T = []
    for tp in (full, kept):
        d = socp.assemble(tp, s, B)
        r = socp.solve_clarabel(d, {})
        assert r.ok, r.status
        assert not tp.loose_violated(r.x[: d.nb])
        T.append(socp.duration(d, r.x))
    assert T[1] == pytest.approx(T[0], rel=1e-7)


@pytest.mark.parametrize("instance", ["ur5_line", "panda_spline"])
def test_convex_backends_match_toppra_on_the_same_grid(instance):
    t = row(instance, "toppra", gridpoints=200)
    for be in ("direct:clarabel-socp", "direct:ecos-socp", "casadi:ipopt"):
        c = row(instance, "convex", be, gridpoints=200)
        assert c["status"] == "ok" and c["success"], (be, c["message"])
        assert c["duration_s"] == pytest.approx(t["duration_s"], rel=1e-3)
        assert c["solver_time_s"] > 0  # the solver's own time is recorded
    assert math.isnan(t["solver_time_s"])  # toppra reports none


# ---------------------------------------------------------------- robustness, scale

# collocation on 401 nodes (its discretisation error there is well below 0.5 %)
ROBUST_METHODS = [
    ("toppra", None, {}),
    ("convex", "direct:clarabel-socp", {}),
    ("convex", "direct:ecos-socp", {}),
    ("convex", "casadi:ipopt", {}),
    (NOCG, None, {"gridpoints": 401}),
]


@pytest.mark.parametrize("instance", list(mt.ROBUSTNESS_INSTANCES))
def test_toppra_robustness_problems_solved_at_their_optimum(instance):
    T_opt = build(instance).known_optimum
    assert math.isfinite(T_opt)
    for method, be, over in ROBUST_METHODS:
        r = row(instance, method, be, **over)
        assert r["status"] == "ok" and r["success"], (method, be, r["message"])
        assert r["duration_s"] == pytest.approx(T_opt, rel=5e-3), (method, be)
    for m in ("poly345", "cycloidal"):  # verified feasible, never below the optimum
        r = row(instance, m)
        assert r["solved"] and r["duration_s"] >= T_opt * (1 - 1e-9), r["message"]
        assert not r["meets_task"] and "task not met" in r["message"]  # 20 % or more too slow


@pytest.mark.parametrize("instance", ["toppra_two_points_2", "toppra_small_joint_2"])
def test_false_infeasibility_claim_is_labelled(instance):
    """toppra without the normalisation calls these 'not controllable'; the suite holds a
    verified trajectory (the 3-4-5 baseline passes its checks), so it is a failed claim."""
    r = row(instance, "toppra(normalise=false)")
    assert r["status"] == "failed" and not r["success"]
    assert r["message"].startswith(ev.CLAIM_FAILED)
    assert "poly345" in r["message"]


def test_raw_toppra_is_wrong_on_small_joint_3_and_normalised_toppra_right():
    T_opt = build("toppra_small_joint_3").known_optimum
    raw = row("toppra_small_joint_3", "toppra(normalise=false)")
    norm = row("toppra_small_joint_3", "toppra")
    assert norm["duration_s"] == pytest.approx(T_opt, rel=5e-3)
    assert raw["duration_s"] > 2 * T_opt  # toppra 0.6.10 on the raw problem: 5× the optimum


@pytest.mark.parametrize("instance", ["panda_line_accel", "planar2r_spline", "ur5_line"])
def test_same_answer_at_every_scale(instance):
    over = {"torque_scale": 0.0} if mt.INSTANCES[instance].get("torque_scale") else {}
    for method, be, rel in (
        ("toppra", None, 1e-6),
        ("convex", "direct:clarabel-socp", 1e-6),
        ("convex", "direct:ecos-socp", 1e-6),
        ("poly345", None, 1e-9),
        (NOCG, None, 1e-4),
    ):
        T = []
        for sc in (1.0, 1e-3, 1e-6):
            r = row(instance, method, be, gridpoints=200, scale=sc, **over)
            assert r["status"] == "ok" and r["solved"], (method, sc, r["message"])
            T.append(r["duration_s"])
        assert max(T) / min(T) - 1 < rel, (method, T)


def test_scale_with_a_torque_limit_is_rejected():
    with pytest.raises(InputError, match="torque limit does not scale"):
        get_family(FAM).resolve_params(dict(mt.INSTANCES["panda_spline"], scale=1e-3), "x")


def test_velocity_limit_is_absolute_and_exclusive_with_velocity_scale():
    from problems.robots import load_robot

    qd = load_robot("planar2r").qd_max
    a = row("single_joint_trapezoid", "toppra")
    b = row(
        "single_joint_trapezoid", "toppra", velocity_scale=1.0, velocity_limit=(0.75 * qd).tolist()
    )
    assert b["duration_s"] == pytest.approx(a["duration_s"], rel=1e-12)
    with pytest.raises(InputError, match="either 'velocity_limit'"):
        get_family(FAM).resolve_params(
            dict(mt.INSTANCES["single_joint_trapezoid"], velocity_limit=1.0), "x"
        )
    with pytest.raises(InputError, match="'velocity_limit' must be a scalar or 2 values"):
        get_family(FAM).resolve_params(
            dict(
                mt.INSTANCES["single_joint_trapezoid"], velocity_scale=1.0, velocity_limit=[1, 2, 3]
            ),
            "x",
        )


# ---------------------------------------------------------------- jerk


def _independent_jerk(out, T, dt=1e-4):
    """Peak |q⃛| from central differences of the method's q̇ at 0.1 ms (q̈' by a second
    difference), independent of the suite's 1 ms forward difference of q̈."""
    t = np.arange(0.0, T, dt)
    _, qd, _ = out.sample(t)
    return np.abs(np.diff(qd, 2, axis=0)) / dt**2


@pytest.mark.parametrize("instance", ["panda_line_jerk", "ur5_line_jerk"])
def test_collocation_matches_ruckig_on_jerk_limited_lines(instance):
    pytest.importorskip("ruckig")
    from problems.min_time.reference import ruckig_line

    inst = build(instance)
    dq = inst.path.waypoints[-1] - inst.path.waypoints[0]
    T_ruckig, dev = ruckig_line(dq, inst.qd_max, inst.qdd_max, inst.qddd_max)
    assert dev < 1e-9
    assert inst.known_optimum == pytest.approx(T_ruckig, rel=1e-9)
    r = row(instance, NOCG, gridpoints=500)
    assert r["status"] == "ok" and r["success"], r["message"]
    assert r["duration_s"] == pytest.approx(T_ruckig, rel=5e-3)
    for k in ("jerk_violation", "acc_violation", "vel_violation"):
        assert r[k] <= 1e-3, k


def test_jerk_limited_spline_every_successful_method_passes_the_checks():
    fam = get_family(FAM)
    rows = {
        m: row("panda_spline_jerk", m, be, gridpoints=300)
        for m, be in (
            ("toppra", None),
            ("convex", "direct:clarabel-socp"),
            (NOCG, None),
            ("poly345", None),
            ("cycloidal", None),
        )
    }
    for m in ("toppra", "convex"):  # second-order methods: not run, never successful
        assert rows[m]["status"] == "skipped" and not rows[m]["success"]
        assert "cannot honour a jerk limit" in rows[m]["message"]
    for m in (NOCG, "poly345", "cycloidal"):
        r = rows[m]
        assert r["status"] == "ok" and r["solved"], (m, r["message"])
        for k in ("jerk_violation", "acc_violation", "vel_violation"):
            assert r[k] <= 1e-3, (m, k)
    assert rows[NOCG]["duration_s"] < rows["poly345"]["duration_s"]
    # the only verified duration is poly345's, an upper bound: it credits no method with the
    # task (poly345 would meet it against itself; the collocation is 30 % shorter)
    for m in (NOCG, "poly345"):
        assert not rows[m]["meets_task"] and "task not judged" in rows[m]["message"], m
    assert rows[NOCG]["gap_vs_best_pct"] < -20.0
    # the suite's jerk check against an independent one, on the collocation trajectory
    params = fam.resolve_params(dict(mt.INSTANCES["panda_spline_jerk"]), "t")
    inst = mt.build(params)
    m, mp, _ = resolve_method(fam, method_with(NOCG, gridpoints=300))
    out = m.prepare(Ctx(fam, "t", inst, params, m, mp, "casadi:ipopt", "default"))()
    jk = _independent_jerk(out, out.duration)
    assert np.max(jk / inst.qddd_max) <= 1 + 2e-3


def test_poly345_and_cycloidal_scale_exactly_to_a_jerk_limit():
    """A straight line where only jerk binds: T = (peak|σ‴| |Δq| / J)^(1/3), the re-sampled
    jerk reaches the limit, and 3 % faster fails the jerk check."""
    W = [[0.0, 0.0], [0.4, -0.2]]
    J = 5.0
    for form, peak in (("poly345", 60.0), ("cycloidal", 4 * math.pi**2)):
        r = row(
            "x",
            form,
            robot="planar2r",
            waypoints=W,
            velocity_scale=0.0,
            torque_scale=0.0,
            jerk_limit=J,
        )
        T = (peak * 0.4 / J) ** (1 / 3)
        assert r["solved"] and r["duration_s"] == pytest.approx(T, rel=1e-12), r["message"]
        assert r["jerk_violation"] <= 1e-3 and r["jerk_peak"] >= 0.99 * J
    fam = get_family(FAM)
    params = fam.resolve_params(
        {
            "robot": "planar2r",
            "waypoints": W,
            "velocity_scale": 0.0,
            "torque_scale": 0.0,
            "jerk_limit": J,
        },
        "t",
    )
    inst = mt.build(params)
    from problems.min_time.trajectory import ScaledTimeLaw, joint_motion

    T = (60.0 * 0.4 / J) ** (1 / 3)
    law = ScaledTimeLaw("poly345", 0.97 * T)
    chk = check_trajectory(inst, 0.97 * T, lambda t: joint_motion(inst.path, law, t))
    assert chk.metrics["jerk_violation"] > 0.05 and any("jerk" in f for f in chk.fails)


# ---------------------------------------------------------------- collocation machinery


def test_collocation_codegen_and_warm_start_give_the_same_answer():
    if not codegen.probe()[0]:
        pytest.skip("no C compiler: " + codegen.probe()[2])
    a = row("planar2r_spline", NOCG)
    b = row("planar2r_spline", "collocation")
    c = row("planar2r_spline", "collocation(warm_start=path)")
    assert c["method"] == "collocation(warm_start=path)"  # the parameter is recorded
    for r in (a, b, c):
        assert r["status"] == "ok" and r["success"], r["message"]
    assert b["duration_s"] == pytest.approx(a["duration_s"], rel=1e-9)
    assert c["duration_s"] == pytest.approx(a["duration_s"], rel=1e-5)


def test_collocation_puts_back_rows_it_left_out_when_violated(monkeypatch):
    """The NLP carries only the rows that can bind; a row left out and violated by the
    solution is added back and the problem re-solved (exact, whatever the selection)."""
    from problems.min_time import collocation_nlp as mc

    orig = mc.binding_rows
    monkeypatch.setattr(
        mc, "binding_rows", lambda inst, grid, src=None: dict(orig(inst, grid, src), tau=())
    )
    r = row("ur5_line", NOCG, gridpoints=150)
    ref = row("ur5_line", "toppra", gridpoints=150)
    assert r["status"] == "ok" and r["success"], r["message"]
    assert "solves" in r["message"] and r["torque_violation"] <= 1e-3
    assert r["duration_s"] == pytest.approx(ref["duration_s"], rel=5e-3)
