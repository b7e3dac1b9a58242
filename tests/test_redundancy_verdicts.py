"""The redundancy family's two verdicts (issue 18), the re-entrant solve (k back-to-back calls do
the same work), the up-front reachability check (issue 19 §8) and the report's best-of
selection. The verdicts are re-measured by the suite: each test checks that the record a
verdict is computed from is the problem the method actually solved (rebuilt independently:
pinocchio kernel, pink's own build_ik, a different QP solver) and that a verdict fails when
its evidence is broken."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bench.backends import make_qp
from bench.case import get_instance, run_inline
from bench.registry import Ctx, InputError, get_family, resolve_method
from problems.redundancy.evaluate import (
    W_GAIN_TOL_PCT,
    evaluate,
    qp_residuals,
    verdict_solved,
)
from problems.redundancy.instance import tube_bounds
from problems.redundancy.steps import run_steps
from problems.redundancy.tube_kernel import PyKernel
from tests.helpers import bench_run

FAM = "redundancy"


def _ctx(name: str, spec: str, backend: str, settings: str = "default", **over) -> Ctx:
    fam = get_family(FAM)
    p = fam.resolve_params({**fam.instances[name], **over}, name)
    inst = get_instance(fam, name, p)
    method, mp, _ = resolve_method(fam, spec)
    return Ctx(fam, name, inst, p, method, mp, backend, settings)


def _run(name, spec, backend, settings="default", **over):
    ctx = _ctx(name, spec, backend, settings, **over)
    solve = ctx.method.prepare(ctx)
    return ctx, solve, solve()


# ----------------------------------------------------------------- solved: per-step QPs


def test_qp_tube_records_the_qp_it_solved():
    """The recorded QP of a step is the documented QP rebuilt at that step's q_k and q̇_{k−1}
    (taken from the returned trajectory) with the pinocchio kernel, and quadprog's answer to
    it is the recorded x."""
    ctx, _, out = _run("panda_limits", "qp_tube(k_w=1e4,tube=0.9)", "direct:daqp")
    assert out.slack_steps == 0
    inst, mp = ctx.instance, ctx.method_params
    ref = PyKernel(inst, tube_bounds(inst, 0.9), 1e4, mp["beta"], True, mp["horizon"])
    quadprog = make_qp("direct:quadprog", "high_accuracy")
    Q, dt, n = out.q, inst.dt, inst.robot.n
    for k in (0, 1, 577, len(out.step_qps) - 1):
        b = ref.buf
        b.Q[k] = Q[k]
        b.qdp[:] = 0.0 if k == 0 else (Q[k] - Q[k - 1]) / dt
        ref.build(k)
        sq = out.step_qps[k]
        np.testing.assert_allclose(sq.qp.P, b.Hq, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(sq.qp.q, b.f, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(sq.qp.G[: len(inst.rows)], b.A, atol=1e-12)
        np.testing.assert_allclose(sq.qp.lb, b.bl[:n], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sq.qp.h[: len(inst.rows)], b.bu[n:], rtol=1e-9, atol=1e-6)
        res = quadprog.solve(sq.qp)
        assert res.found
        np.testing.assert_allclose(sq.x, res.x, atol=1e-7 * max(1.0, np.abs(res.x).max()))


def test_pink_records_its_own_problem_of_every_step():
    """The Problem kept for step k is the one pink's build_ik makes at q_k (rebuilt here from
    the trajectory), and its Solution's Δq is the step taken."""
    pink = pytest.importorskip("pink")
    import pinocchio as pin

    ctx, _, out = _run("panda_line", "pink", "qpsolvers:daqp", duration=0.1)
    inst = ctx.instance
    assert len(out.step_qps) == len(out.q) - 1
    model = pin.Model(inst.robot.model)
    model.lowerPositionLimit, model.upperPositionLimit = inst.q_min.copy(), inst.q_max.copy()
    model.velocityLimit = inst.qd_max.copy()
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask, ManipulabilityTask

    mp = ctx.method_params
    frame = FrameTask("tool", position_cost=np.ones(3), orientation_cost=np.zeros(3))
    manip = ManipulabilityTask(
        "tool", model, cost=mp["cost"], manipulability_rate=mp["rate"], mask="position"
    )
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    for k in (0, 7, len(out.step_qps) - 1):
        conf = pink.Configuration(model, model.createData(), out.q[k].copy())
        frame.set_target(pin.SE3(inst.path.R[k + 1], inst.path.p[k + 1]))
        pr = pink.build_ik(conf, [frame, manip], inst.dt, 1e-12, limits)
        sq = out.step_qps[k]
        np.testing.assert_allclose(sq.qp.P, pr.P, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(sq.qp.q, pr.q, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(sq.qp.h, pr.h, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(sq.x, out.q[k + 1] - out.q[k], atol=1e-15)


@pytest.mark.parametrize(
    "name,spec,backend",
    [
        ("panda_line_coarse", "qp_tube", "direct:daqp"),
        ("panda_line_coarse", "qp_tube(tube=0)", "qpsolvers:quadprog"),
        ("planar3r_line", "qp", "direct:daqp"),
        ("planar3r_line", "pink", "qpsolvers:daqp"),
    ],
)
def test_solved_fails_when_one_steps_answer_is_broken(name, spec, backend):
    """solved holds on the real run and fails, naming the step, once one step's recorded answer
    is moved off the optimum (the residual check can fail)."""
    if spec == "pink":
        pytest.importorskip("pink")
    ctx, _, out = _run(name, spec, backend, duration=0.5)
    ok, worst, why = verdict_solved(ctx, out, {}, 1e-6)
    assert ok and worst <= 1e-6, why
    k = len(out.step_qps) // 2
    out.step_qps[k].x[0] += 1e-3  # the record's own array (a view, or the solver's result)
    worst2, at = qp_residuals(out)
    assert at == k and worst2 > 1e-4
    ok, _, why = verdict_solved(ctx, out, {}, 1e-6)
    assert not ok and f"step {k}" in why


def test_a_loose_solver_is_not_solved_at_the_default_tolerance():
    """osqp at eps 1e-6 stops with residuals above 1e-6 on these QPs: tracking still meets the
    task, but the suite's residuals say the subproblems were not solved to the preset."""
    row = run_inline(FAM, "planar3r_line", "qp", backend="direct:osqp").row
    assert row["meets_task"] and not row["solved"] and not row["success"]
    assert row["residual_max"] > 1e-6 and "not solved: step" in row["message"]


# ----------------------------------------------------------------- solved: closed forms, NLP


def test_closed_form_residual_is_tiny_and_catches_a_perturbed_step():
    for spec in ("pinv", "gradient_projection"):
        ctx, _, out = _run("panda_line", spec, "numpy", duration=0.5)
        o = evaluate(ctx, out)
        assert o.solved and o.metrics["residual_max"] < 1e-11
        out.q[40:] += 1e-5  # a jump of 1e-5 rad between steps 39 and 40
        o = evaluate(ctx, out)
        assert not o.solved and "step 39: law residual" in o.message


def test_nlp_path_solved_re_measures_its_constraints():
    ctx, _, out = _run("planar3r_line", "nlp_path(knots=30)", "casadi:ipopt")
    o = evaluate(ctx, out)
    assert o.solved and o.success and o.metrics["residual_max"] <= 1e-6
    j = int(out.nlp.knots[10])
    out.q[j] += 0.01  # one knot off the path
    o = evaluate(ctx, out)
    assert not o.solved and "NLP constraint violated" in o.message


# ----------------------------------------------------------------- meets_task


def test_meets_task_requires_w_no_worse_than_pinv():
    """A law that lowers w (gradient projection with a negative gain, run directly) solves its
    own equations but does not meet the task."""
    ctx = _ctx("panda_line", "gradient_projection(k_w=1)", "numpy", duration=1.0)
    out = run_steps(ctx.instance, "gradient_projection", k_w=-1.0)
    ctx.method_params = {**ctx.method_params, "k_w": -1.0}
    o = evaluate(ctx, out)
    assert o.metrics["w_gain_vs_pinv_pct"] < -W_GAIN_TOL_PCT
    assert o.solved and not o.meets_task and not o.success and "below pinv's" in o.message
    ctx.method_params = {**ctx.method_params, "k_w": 1.0}
    assert not evaluate(ctx, run_steps(ctx.instance, "pinv")).solved  # not the k_w=1 law


def test_meets_task_on_the_control_grid_and_the_limits():
    """The equality NLP at 60 knots tracks exactly at its knots but leaves the path between
    them; gradient projection passes a joint limit on panda_limits: neither meets the task."""
    row = run_inline(FAM, "panda_line_coarse", "nlp_path(knots=60,tube=0,checks=0)",
                     backend="casadi:ipopt").row  # fmt: skip
    assert row["solved"] and not row["meets_task"] and row["track_err_max"] > 1e-3
    row = run_inline(FAM, "panda_limits", "gradient_projection").row
    assert row["solved"] and not row["meets_task"] and row["pos_limit_violation"] > 1e-3


# ----------------------------------------------------------------- re-entrant solve


@pytest.mark.parametrize(
    "name,spec,backend",
    [
        ("panda_limits", "qp_tube", "direct:daqp"),
        ("panda_limits", "qp_tube(kernel=pinocchio)", "direct:daqp"),
        ("panda_line_coarse", "qp_tube(tube=0.9,horizon=0)", "qpsolvers:daqp"),
        ("panda_line_coarse", "qp", "direct:daqp"),
        ("panda_line_coarse", "pink", "qpsolvers:daqp"),
        ("planar3r_line", "nlp_path(knots=30)", "casadi:ipopt"),
    ],
)
def test_solve_called_again_does_the_same_work(name, spec, backend):
    """The harness may call solve() k times and keep the last output: every call starts from
    the same state (no warm start, solver model or record carried over)."""
    if spec.startswith("pink"):
        pytest.importorskip("pink")
    over = {"duration": 0.6} if name != "planar3r_line" else {}
    ctx, solve, a = _run(name, spec, backend, **over)
    b = solve()
    np.testing.assert_array_equal(a.q, b.q)
    assert a.iterations == b.iterations and a.slack_steps == b.slack_steps
    if a.step_qps is not None:
        assert len(a.step_qps) == len(b.step_qps)
        for k in (0, len(a.step_qps) // 2, len(a.step_qps) - 1):
            np.testing.assert_array_equal(a.step_qps[k].x, b.step_qps[k].x)
            np.testing.assert_array_equal(a.step_qps[k].qp.q, b.step_qps[k].qp.q)
        # the earlier output keeps its own records
        assert a.step_qps[1].x is not b.step_qps[1].x
    oa, ob = evaluate(ctx, a), evaluate(ctx, b)
    assert oa.solved == ob.solved and oa.metrics["w_mean"] == ob.metrics["w_mean"]


# ----------------------------------------------------------------- bad input up front


def test_an_unreachable_path_is_bad_input_before_anything_runs(tmp_path):
    fam = get_family(FAM)
    with pytest.raises(InputError, match="out of reach of robot panda"):
        fam.resolve_params({**fam.instances["panda_line"], "displacement": [1.5, 0, 0]}, "x")
    suite = tmp_path / "suite.toml"
    suite.write_text(
        '[[instance]]\nfamily = "redundancy"\nname = "far"\nrobot = "panda"\n'
        "displacement = [1.5, 0.0, 0.0]\n"
        '[[case]]\nfamily = "redundancy"\ninstances = ["far"]\nmethods = ["pinv"]\n'
    )
    p = bench_run("run", "--suite", str(suite), "--out", str(tmp_path / "out"))
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert "out of reach" in lines[0] and "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


# ----------------------------------------------------------------- the report's best-of


def test_best_admissible_per_method_ignores_inadmissible_points():
    from problems.redundancy.report import _best

    rows = [  # instance, method, backend, gain, step, success share
        ("a", "qp_tube(k_w=10)", "direct:daqp", 50.0, 5e-6, 1.0),
        ("a", "qp_tube(k_w=100)", "direct:daqp", 60.0, 6e-6, 0.0),  # higher, inadmissible
        ("a", "qp_tube(k_w=1000)", "direct:daqp", 50.0, 4e-6, 1.0),  # tie: the faster wins
        ("a", "qp_tube(k_w=10)", "qpsolvers:daqp", 50.0, 4e-5, 1.0),  # kept apart
        ("a", "pink", "qpsolvers:daqp", 49.0, 3e-4, 1.0),
        ("a", "pink(cost=1)", "qpsolvers:daqp", 55.0, 3e-4, 2 / 3),  # one repeat failed
        ("b", "pink", "qpsolvers:daqp", 10.0, 3e-4, 0.0),  # nothing admissible on b
    ]
    c = pd.DataFrame(rows, columns=["instance", "method", "backend", "g", "s", "_success"]).assign(
        settings="default"
    )
    c["_name"] = c["method"].str.split("(").str[0]
    c["_qpsolvers"] = c["backend"].str.startswith("qpsolvers:")
    c["_admissible"] = c["_success"] >= 1.0
    best = _best(c, "g", "s")
    got = {
        (r["instance"], r["method"], r["backend"]): (r["g"], r["_points"])
        for _, r in best.iterrows()
    }
    assert got == {
        ("a", "qp_tube(k_w=1000)", "direct:daqp"): (50.0, "2 of 3 cases"),
        ("a", "qp_tube(k_w=10)", "qpsolvers:daqp"): (50.0, "1 of 1 case"),
        ("a", "pink", "qpsolvers:daqp"): (49.0, "1 of 2 cases"),
    }
    assert not math.isnan(best["s"].iloc[0])


# ----------------------------------------------------------------- like for like in the suites


@pytest.mark.parametrize("suite", ["quick", "nightly"])
def test_suites_hold_our_qp_methods_beside_pink_on_its_interface_and_solver(suite):
    """Issue 13 §4: wherever pink runs on qpsolvers:daqp, `qp` and `qp_tube` run on that same
    interface and solver on the same instance (the like-for-like rows), beside direct:daqp."""
    from bench.suites import Filters, expand, load_suite

    flt = Filters(family=[FAM])
    jobs = expand(load_suite(suite, flt), flt)
    rows = {(j.instance, j.method.split("(")[0], j.backend) for j in jobs}
    pink = {i for i, m, b in rows if m == "pink" and b == "qpsolvers:daqp"}
    assert pink
    for inst in pink:
        for name in ("qp", "qp_tube"):
            assert (inst, name, "qpsolvers:daqp") in rows, (inst, name)
            assert (inst, name, "direct:daqp") in rows, (inst, name)
