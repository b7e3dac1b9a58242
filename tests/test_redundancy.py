"""Tests of the redundancy family: seed §2.4 identities, method claims, backend agreement, the
suite's own success verdict (the kernel's w and ∇w are tested in tests/test_kinematics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.case import get_instance, run_inline
from bench.registry import Ctx, InputError, get_family
from problems.kinematics import fk_jacobian_function, pose_error
from problems.redundancy.evaluate import evaluate
from problems.redundancy.instance import RedundancyOutput
from problems.redundancy.laws import (
    DamperBounds,
    damper_bounds,
    gradient_projection_velocity,
    null_space_projection,
    pinv_velocity,
)
from problems.redundancy.qp import QPStep
from problems.redundancy.scales import clik_gain, speed_gain
from problems.redundancy.steps import run_steps
from problems.robots import load_robot

FAM = "redundancy"


def _inst(name: str, **over):
    fam = get_family(FAM)
    p = fam.resolve_params({**fam.instances[name], **over}, name)
    return get_instance(fam, name, p), p


# ----------------------------------------------------------------- kernels


def test_null_space_term_leaves_task_velocity_unchanged():
    """Seed 2.66: J (1 − J⁺J) q̇₀ = 0, hence gradient projection still gives J q̇ = v (2.75)."""
    rng = np.random.default_rng(0)
    for robot, rows in (("panda", [0, 1, 2]), ("iiwa14", list(range(6))), ("planar3r", [0, 1])):
        r = load_robot(robot)
        q = r.random_q(rng, 0.1)
        Jr = r.jacobian(q)[rows]
        q0 = rng.normal(size=r.n)
        assert np.abs(Jr @ null_space_projection(Jr, q0)).max() < 1e-12
        v = rng.normal(size=len(rows))
        qd_min = pinv_velocity(Jr, v)
        qd = gradient_projection_velocity(Jr, v, q0)
        np.testing.assert_allclose(Jr @ qd, v, atol=1e-12)
        np.testing.assert_allclose(Jr @ qd_min, v, atol=1e-12)
        # the minimum-norm solution is orthogonal to the null space (2.71 is min-norm)
        assert abs(qd_min @ null_space_projection(Jr, q0)) < 1e-10
        assert np.linalg.norm(qd_min) <= np.linalg.norm(qd) + 1e-12


def test_velocity_damper_bounds():
    q_min, q_max, qd = np.array([-1.0]), np.array([1.0]), np.array([2.0])
    lb, ub = damper_bounds(np.array([0.0]), q_min, q_max, qd, 1.0, 0.9, 0.05)
    assert (lb[0], ub[0]) == (-2.0, 2.0)  # outside the influence distance
    lb, ub = damper_bounds(np.array([1.0 - 0.05]), q_min, q_max, qd, 1.0, 0.9, 0.05)
    assert ub[0] == pytest.approx(0.0, abs=1e-12) and lb[0] == -2.0
    lb, ub = damper_bounds(np.array([-1.0 + 0.475]), q_min, q_max, qd, 1.0, 0.9, 0.05)
    assert lb[0] == pytest.approx(-0.5)
    r = load_robot("panda")  # the loop's buffered version agrees with the plain one
    fast = DamperBounds(r.q_min, r.q_max, r.qd_max, 1.0, 0.9, 0.05)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = r.random_q(rng)
        for a, b in zip(fast(q), damper_bounds(q, r.q_min, r.q_max, r.qd_max, 1.0, 0.9, 0.05)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)


# ----------------------------------------------------------------- the control laws


def _task_velocity_residual(inst, out: RedundancyOutput, mp=None):
    """max |J(q_k) q̇_k − (ẋd_k + K e_k)| over steps where no velocity bound/damper is near."""
    r, rows = inst.robot, inst.rows
    fkj = fk_jacobian_function(r.model)
    K = clik_gain(inst, None)
    Q = out.q
    qd = np.diff(Q, axis=0) / inst.dt
    worst, used = 0.0, 0
    for k in range(len(qd)):
        T, J = fkj(Q[k])
        e = pose_error(T, inst.path.p[k], inst.path.R[k])[list(rows)]
        v = inst.v_des[k] + K * e
        if mp is not None:
            lb, ub = damper_bounds(
                Q[k], inst.q_min, inst.q_max, inst.qd_max, mp["eta"], mp["rho_i"], mp["rho_s"]
            )
            if (qd[k] - lb).min() < 1e-6 or (ub - qd[k]).min() < 1e-6:
                continue
        worst = max(worst, float(np.abs(J[list(rows)] @ qd[k] - v).max()))
        used += 1
    return worst, used


@pytest.mark.parametrize("name", ["planar3r_line", "panda_line", "panda_pose_line"])
def test_task_equality_holds_for_pinv_gradient_projection_and_qp(name):
    inst, _ = _inst(name, duration=0.6)
    mp = {p.name: p.default for p in get_family(FAM).methods["qp"].params}
    mp["gain"] = 0.25  # a gain that leaves most steps off the velocity bounds
    for law in ("pinv", "gradient_projection"):
        out = run_steps(inst, law, k_w=speed_gain(inst, 1.0))
        worst, used = _task_velocity_residual(inst, out)
        assert used > 50 and worst < 1e-9, (law, worst)
    step = QPStep(inst, "direct:daqp", "high_accuracy", None, mp)
    out = run_steps(inst, "qp", qp_step=step)
    assert out.failed_at is None and out.slack_steps == 0
    worst, used = _task_velocity_residual(inst, out, mp)
    assert used > 50 and worst < 1e-9, ("qp", worst)


@pytest.mark.parametrize("name", ["planar3r_line", "iiwa14_pose_line"])
def test_gradient_projection_and_qp_raise_mean_manipulability_over_pinv(name):
    rows = {m: run_inline(FAM, name, m).row for m in ("pinv", "gradient_projection", "qp")}
    base = rows["pinv"]["w_mean"]
    for m in ("gradient_projection", "qp"):
        assert rows[m]["status"] == "ok" and rows[m]["success"], rows[m]["message"]
        assert rows[m]["w_mean"] > 1.05 * base, (m, rows[m]["w_mean"], base)
        assert rows[m]["w_gain_vs_pinv_pct"] > 5.0


def test_qp_gain_on_panda_limits_with_damper_where_gradient_projection_violates():
    qp = run_inline(FAM, "panda_limits", "qp").row
    gp = run_inline(FAM, "panda_limits", "gradient_projection").row
    assert qp["success"] and qp["pos_limit_violation"] == 0.0 and qp["vel_limit_violation"] == 0
    assert qp["w_gain_vs_pinv_pct"] >= 30.0
    assert gp["pos_limit_violation"] > 1e-3 and not gp["success"]


def test_nlp_path_reaches_at_least_the_qp_value_on_planar3r():
    qp = run_inline(FAM, "planar3r_line", "qp").row
    nlp = run_inline(FAM, "planar3r_line", "nlp_path", backend="casadi:ipopt").row
    assert nlp["status"] == "ok" and nlp["success"], nlp["message"]
    assert nlp["w_mean"] >= qp["w_mean"]


# ----------------------------------------------------------------- QP backends agree


def _qp_backends():
    from bench.backends import expand

    return expand(("qp",))


#: backends that cannot reach the 1e-9 preset on this QP (observed here; reason given)
INACCURATE = {
    "casadi:ipqp": "casadi's ipqp stops at its iteration limit at tolerance 1e-9 on step 0",
    "casadi:superscs": "SuperSCS (first-order) reports success with answers ~5e-2 away at the "
    "1e-9 preset",
}


@pytest.mark.parametrize(
    "backend",
    [
        pytest.param(
            b, marks=pytest.mark.xfail(reason=INACCURATE[b], raises=AssertionError, strict=True)
        )
        if b in INACCURATE
        else b
        for b in _qp_backends()
    ],
)
def test_qp_trajectory_is_the_same_on_every_backend_at_high_accuracy(backend):
    # qd_scale 0.8: the velocity bounds are active on ~20 of the 100 steps (no slack step)
    over = {"duration": 0.5, "dt": 0.005, "qd_scale": 0.8}
    spec = "qp(k_w=20,K=10)"  # gains fixed: the QP this test was calibrated on
    ref = run_inline(
        FAM, "panda_limits", spec, backend="direct:daqp", settings="high_accuracy", overrides=over
    )
    res = run_inline(
        FAM, "panda_limits", spec, backend=backend, settings="high_accuracy", overrides=over
    )
    assert res.row["status"] == "ok", res.row["message"]
    dq = np.abs(res.series["ts/q"] - ref.series["ts/q"]).max()
    assert dq < 1e-6, dq


# ----------------------------------------------------------------- the suite's verdict


def test_no_success_while_a_limit_is_violated():
    fam = get_family(FAM)
    inst, p = _inst("planar3r_circle")
    row = run_inline(FAM, "planar3r_circle", "pinv").row  # pinv runs into joint 3's limit
    assert row["pos_limit_violation"] > 0.1 and not row["success"]
    m = fam.methods["pinv"]
    ctx = Ctx(fam, "planar3r_circle", inst, p, m, {}, "numpy", "default")
    good = run_steps(inst, "gradient_projection", k_w=speed_gain(inst, 2.0))
    assert evaluate(ctx, good).success
    pos = good.q.copy()
    pos[-1, 0] = inst.q_max[0] + 1e-4  # one sample past the position limit
    out = evaluate(ctx, RedundancyOutput(good.t, pos, good.step_ns))
    assert not out.success and out.metrics["pos_limit_violation"] == pytest.approx(1e-4, rel=1e-3)
    vel = good.q.copy()
    vel[5:, 1] += 1.05 * inst.qd_max[1] * inst.dt  # one step 5 % too fast on joint 2
    out = evaluate(ctx, RedundancyOutput(good.t, vel, good.step_ns))
    assert not out.success and out.metrics["vel_limit_violation"] > 0.0


@pytest.mark.parametrize(
    "name,method,backend,succeeds",
    [
        ("planar3r_circle", "qp", "direct:daqp", True),
        ("panda_limits", "qp", "direct:daqp", True),  # the dampers keep the limits
        ("planar3r_circle", "pinv", None, False),  # runs into joint 3's limit
        ("panda_limits", "gradient_projection", None, False),  # passes a joint limit
        # daqp's default 1e-6 is on pink's Δq = q̇Δt: up to 1e-3 rad/s past a speed limit
        ("panda_limits", "pink", "qpsolvers:daqp", False),
    ],
)
def test_success_is_exactly_the_instances_tolerances_met(name, method, backend, succeeds):
    """meets_task holds exactly when every re-measured quantity is within the *instance's*
    tolerances (tol_pos, tol_limit, the w gain), read from its resolved parameters, not
    hard-coded; success is meets_task and solved. The cases cover both outcomes, each for a
    known reason, so neither direction holds vacuously."""
    if method == "pink":
        pytest.importorskip("pink")
    from problems.redundancy.evaluate import W_GAIN_TOL_PCT

    _, p = _inst(name)
    assert p["task"] == "position"  # no orientation error to judge
    row = run_inline(FAM, name, method, backend=backend).row
    within = (
        row["status"] == "ok"
        and row["pos_limit_violation"] <= p["tol_limit"]
        and row["vel_limit_violation"] <= p["tol_limit"]
        and row["track_err_max"] <= p["tol_pos"]
        and row["w_gain_vs_pinv_pct"] >= -W_GAIN_TOL_PCT
    )
    assert row["meets_task"] == within, row["message"]
    assert row["success"] == (row["meets_task"] and row["solved"])
    assert row["success"] is succeeds, row["message"]


def test_bad_instances_are_rejected_with_one_sentence():
    fam = get_family(FAM)
    with pytest.raises(InputError, match="no redundancy"):
        fam.resolve_params({"robot": "planar3r", "task": "pose"}, "x")
    with pytest.raises(InputError, match="unknown robot"):
        fam.resolve_params({"robot": "nope"}, "x")
    with pytest.raises(InputError, match="rotation applies to a line"):
        fam.resolve_params({"path": "circle", "rotation": [0.0, 0.0, 0.1]}, "x")


def test_slack_variant_takes_over_when_the_hard_qp_is_infeasible():
    over = {"duration": 0.5, "dt": 0.005, "qd_scale": 0.3}  # the path needs more speed
    hard = run_inline(FAM, "panda_limits", "qp(slack=never)", overrides=over).row
    assert hard["status"] == "failed" and "QP failed at step" in hard["message"]
    soft = run_inline(FAM, "panda_limits", "qp", overrides=over).row
    assert soft["status"] == "ok" and "slack steps" in soft["message"]
    assert soft["vel_limit_violation"] <= 1e-9  # the slack relaxes the task, never the limits
    assert not soft["success"] and soft["track_err_max"] > 1e-3
