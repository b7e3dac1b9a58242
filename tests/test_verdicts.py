"""The two verdicts (issue 18, docs/verdicts.md): ``solved`` — the method solved the problem it
poses — apart from ``meets_task`` — the answer meets the instance's engineering tolerance.

Every family listed in ``CONVERTED`` must set both verdicts on every outcome (the transitional
fallback in bench/case.py takes both from ``success`` for the others; extend the list as the
families are converted). The verdicts are checked against independent references: scipy's
bounded-variable least squares and numpy's lstsq for the least-squares designs, the closed-form
pseudo-inverse peak speed v/ε near the planar 3R's shoulder singularity, FK of a deliberately
perturbed IK answer.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from bench.case import get_instance, run_inline
from bench.registry import Ctx, get_family, resolve_method
from problems.synthesis.reference import exact_least_squares, qp_bounds

#: families whose evaluate sets both verdicts (the lead extends this list)
CONVERTED = ("synthesis", "ik_tracking", "ik_targets", "redundancy", "min_time")
#: per converted family, the (instance, method) cases the check runs (each method once, on
#: a small instance, on its default backend), plus a failure path where one exists
CASES = {
    "synthesis": [
        ("exp_m3", "exact"),
        ("sin_m10", "exact"),  # no design: m ≠ 3
        ("sin_m10", "normal_equations"),
        ("sin_m10", "qr"),
        ("sin_m10", "svd"),
        ("sin_m10", "qp_ls"),
        ("sin_m10", "nlp_structural"),
        ("sin_m10", "nlp_minimax"),
    ],
    "ik_tracking": [
        ("planar3r_shoulder_e0.1", "jacobian_inverse"),
        ("planar3r_shoulder_e0.1", "dls"),
        ("planar3r_shoulder_e0.1", "dls_adaptive"),
        ("planar3r_shoulder_e0.01_dt5ms", "qp"),
    ],
    "ik_targets": [
        ("planar3r_20", "newton_pinv"),
        ("planar3r_20", "dls"),
        ("planar3r_20", "lm"),
        ("planar3r_20", "qp"),
        ("planar3r_20", "nlp"),
        ("planar3r_20", "rtb_ik_lm"),
        ("panda_20", "tracik"),  # TRAC-IK needs a 6-D pose (planar robots are refused)
    ],
    "redundancy": [
        ("planar3r_line", "pinv"),
        ("planar3r_line", "gradient_projection"),
        ("planar3r_line", "qp"),
        ("planar3r_line", "qp_tube"),
        ("planar3r_line", "nlp_path(knots=30)"),
        ("panda_line_coarse", "pink"),
    ],
    "min_time": [
        ("single_joint_trapezoid", "toppra"),
        ("single_joint_trapezoid", "convex"),
        ("planar2r_spline", "collocation"),
        ("planar2r_infeasible", "collocation"),  # the failure path
        ("single_joint_trapezoid", "poly345"),
        ("single_joint_trapezoid", "cycloidal"),
        ("single_joint_trapezoid", "drake_toppra"),
        ("single_joint_trapezoid", "ruckig"),
    ],
}


def outcome(family: str, instance: str, method: str, backend: str | None = None, **over):
    """The Outcome ``family.evaluate`` returns for one case (as bench/case.py runs it, without
    the fallback that fills a verdict left None), with its Ctx and the method's output."""
    fam = get_family(family)
    m, mp, _ = resolve_method(fam, method)
    params = fam.resolve_params({**fam.instances.get(instance, {}), **over}, instance)
    inst = get_instance(fam, instance, params)
    ctx = Ctx(fam, instance, inst, params, m, mp, backend or m.default_backend, "default")
    out = m.prepare(ctx)()
    return fam.evaluate(ctx, out), ctx, out


def test_every_built_in_family_is_converted():
    """Each family problems.FAMILIES registers is on CONVERTED (so the test below checks it):
    a new built-in family without both verdicts fails here instead of being skipped."""
    import problems
    from bench.registry import _load_entry

    assert {_load_entry(e).name for e in problems.FAMILIES} <= set(CONVERTED)


@pytest.mark.parametrize("family", CONVERTED)
def test_a_converted_family_sets_both_verdicts(family):
    cases = CASES[family]
    checked = {m.split("(")[0] for _, m in cases}
    assert checked == set(get_family(family).methods), "a method is not checked"
    for inst, method in cases:
        o, _, _ = outcome(family, inst, method)
        assert isinstance(o.solved, bool) and isinstance(o.meets_task, bool), (inst, method)
        assert o.success == (o.solved and o.meets_task and o.status == "ok"), (inst, method)


def test_every_converted_family_documents_its_verdicts():
    for name in CONVERTED:
        fam = get_family(name)
        assert fam.primary and fam.solved_doc and fam.meets_task_doc, name
        assert fam.evaluate.__doc__ and "solved" in fam.evaluate.__doc__, name


# ------------------------------------------------------------------------------ synthesis


def test_exact_reference_agrees_with_scipy_bvls_and_lstsq():
    """The exact active-set enumeration against two independent solvers on random tasks."""
    rng = np.random.default_rng(7)
    for _ in range(30):
        T = rng.normal(size=(int(rng.integers(3, 40)), 3))
        b = rng.normal(size=len(T))
        lb, ub = qp_bounds(np.sign(rng.normal(size=3)))
        lb, ub = lb * rng.uniform(0.001, 1), ub * rng.uniform(0.001, 1)
        ref = exact_least_squares(T, b, lb, ub)
        scipy = lsq_linear(T, b, bounds=(lb, ub), method="bvls", tol=1e-15).x
        np.testing.assert_allclose(ref.k, scipy, atol=1e-9)
        free = exact_least_squares(T, b)
        np.testing.assert_allclose(free.k, np.linalg.lstsq(T, b, rcond=None)[0], atol=1e-10)
        assert ref.cost_error(ref.k) == pytest.approx(0.0, abs=1e-15)
        assert ref.cost_error(scipy) >= -1e-15  # nothing in the box beats the optimum


@pytest.mark.parametrize("backend", ["direct:daqp", "qpsolvers:quadprog"])
def test_qp_ls_solved_although_its_design_misses_the_task(backend):
    """sin_m50: the bounded LS design (k3 at its bound) is 11.5° off, far beyond the task's 5°:
    the QP was solved exactly all the same."""
    from bench.backends import is_available

    if not is_available(backend):
        pytest.skip(f"{backend} not available")
    fam = get_family("synthesis")
    task = fam.build(fam.resolve_params(fam.instances["sin_m50"], "sin_m50"))
    lb, ub = qp_bounds(np.ones(3))
    ref = lsq_linear(task.T, task.b, bounds=(lb, ub), method="bvls", tol=1e-15).x
    row = run_inline("synthesis", "sin_m50", "qp_ls", backend=backend).row
    np.testing.assert_allclose([row["k1"], row["k2"], row["k3"]], ref, atol=1e-8)
    assert row["status"] == "ok" and row["solved"] and not row["meets_task"]
    assert row["structural_error_max_deg"] > 5.0 and not row["success"]
    assert row["residual"] <= 1e-6 and abs(row["ref_cost_error"]) < 1e-9


def test_a_wrong_least_squares_answer_is_not_solved():
    o, ctx, out = outcome("synthesis", "exp_m50", "svd")
    assert o.solved and o.meets_task
    fam = get_family("synthesis")
    k_ref = np.linalg.lstsq(ctx.instance.T, ctx.instance.b, rcond=None)[0]
    near = fam.evaluate(ctx, replace(out, k=k_ref + 1e-12))
    assert near.solved  # rounding-level differences pass
    wrong = fam.evaluate(ctx, replace(out, k=k_ref + np.array([1e-3, 0.0, 0.0])))
    assert wrong.solved is False and "not solved" in wrong.message
    # the design itself is still fine: meets_task judges the linkage, not the solve
    assert wrong.meets_task is True


def test_a_qp_answer_with_doctored_multipliers_is_not_solved():
    """A point on a bound it should not be on, with multipliers chosen to cancel the gradient
    (dual residual 0): the duality gap and the reference both expose it."""
    o, ctx, out = outcome("synthesis", "crank_rocker_pairs", "qp_ls", "direct:daqp")
    assert o.solved and "active bounds: none" in o.message
    qp = out.qp
    x = out.qp_raw.x.copy()
    x[1] = qp.lb[1]  # k2 = 0.01 although the optimum has k2 ≈ 2.5
    raw = replace(out.qp_raw, x=x, z_box=-(qp.P @ x + qp.q), y=None, z=None)
    bad = get_family("synthesis").evaluate(ctx, replace(out, k=x, qp_raw=raw))
    assert bad.solved is False and "gap" in bad.message


def test_nlp_verdicts_stationary_answer_and_kept_start():
    o, ctx, out = outcome("synthesis", "sin_m50", "nlp_minimax")
    assert o.solved and o.meets_task  # ipopt's minimax design: 4.4° < 5°
    fam = get_family("synthesis")
    moved = fam.evaluate(ctx, replace(out, k=out.k + np.array([0.0, 0.0, -1e-3])))
    assert moved.solved is False and "not stationary" in moved.message
    # the LS start (what a failing NLP returns) is no KKT point of the NLP
    start = fam.evaluate(ctx, replace(out, k=ctx.instance.k_lstsq, kept="LS start"))
    assert start.solved is False


# ------------------------------------------------------------------------------ ik_tracking


def test_jacobian_inverse_solved_but_not_meets_task_near_the_singularity():
    """planar 3R, wrist point at ε = 0.01 m from the base axis: J⁻¹ tracks the path (its
    equations are solved at every step) with a peak speed ≈ v/ε = 25 rad/s (closed form),
    12× the joint limit."""
    o, ctx, _ = outcome("ik_tracking", "planar3r_shoulder_e0.01", "jacobian_inverse")
    m = o.metrics
    assert o.status == "ok" and o.solved is True and o.meets_task is False
    assert m["track_err_max"] <= ctx.instance.tol_pos
    assert abs(m["qd_peak"] * 0.01 / 0.25 - 1.0) < 0.35 and m["qd_limit_ratio"] > 1.0
    d, _, _ = outcome("ik_tracking", "planar3r_shoulder_e0.01", "dls")
    assert d.solved is True and d.metrics["qd_limit_ratio"] <= 1.0
    assert d.metrics["track_err_max"] <= ctx.instance.tol_pos
    # the path folds joint 2 to π: it runs on planar3r_fold (±2π), inside whose range DLS
    # stays (position limits judged from q, issue 25 §2), so DLS meets the task
    assert ctx.instance.robot.name == "planar3r_fold"
    assert d.metrics["pos_limit_violation"] <= 0.0 and d.meets_task is True


@pytest.mark.parametrize(
    "instance,method",
    [("planar3r_shoulder_e0.1", "jacobian_inverse"), ("planar3r_shoulder_e0.01_dt5ms", "qp")],
)
def test_a_step_off_its_problem_is_not_solved(instance, method):
    o, ctx, out = outcome("ik_tracking", instance, method)
    assert o.solved is True
    qd = out.qd.copy()
    qd[len(qd) // 2] += 1e-2  # one step's q̇ off by 0.01 rad/s (the state is left as it was)
    bad = get_family("ik_tracking").evaluate(ctx, replace(out, qd=qd))
    assert bad.solved is False and bad.metrics["steps_unsolved"] == 1


# ------------------------------------------------------------------------------ ik_targets


def test_an_ik_target_claimed_but_off_by_1e_3_is_not_solved():
    fam = get_family("ik_targets")
    o, ctx, out = outcome("ik_targets", "panda_20", "lm", time_budget=60.0)  # load-independent
    inst = ctx.instance
    assert o.solved and o.meets_task
    q = inst.q_true.copy()
    i = 3
    r = inst.robot
    # move joint 1 (base) until the tool is 1e-3 m from the target, checked by FK here
    J = r.jacobian(q[i])[:3, 0]
    q[i, 0] += 1e-3 / np.linalg.norm(J)
    err = np.linalg.norm(r.fk(q[i])[:3, 3] - inst.targets[i][:3, 3])
    assert 5e-4 < err < 2e-3 and r.within_limits(q[i])
    claimed = np.ones(inst.n_targets, bool)
    lying = fam.evaluate(ctx, replace(out, q=q, claimed=claimed))
    assert lying.solved is False and lying.meets_task is False  # 19/20 < 99.9 %
    assert lying.metrics["false_claims"] == 1 and "target 3" in lying.message
    claimed[i] = False
    honest = fam.evaluate(ctx, replace(out, q=q, claimed=claimed))
    assert honest.solved is True and honest.meets_task is False
    assert math.isclose(honest.metrics["success_rate"], 0.95)
