"""Tests of ``qp_tube`` (issue 14), its compiled kernel, nlp_path on the control grid and pink's
warm start: every check against an independent reference (pinocchio, finite differences, a
different QP solver, the suite's re-measurement and our own FK from the returned q)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from bench.case import get_instance, run_inline
from bench.registry import Ctx, get_family
from problems import codegen as ccode
from problems.kinematics import manipulability, orientation_error
from problems.redundancy.instance import tube_bounds
from problems.redundancy.nlp import interpolate
from problems.redundancy.qp_tube import TubeRun
from problems.redundancy.tube_kernel import CKernel, PyKernel
from problems.robots import load_robot

FAM = "redundancy"
needs_cc = pytest.mark.skipif(not ccode.probe()[0], reason="no working C compiler")


def _inst(name: str, **over):
    fam = get_family(FAM)
    p = fam.resolve_params({**fam.instances[name], **over}, name)
    return get_instance(fam, name, p)


# ----------------------------------------------------------------- the kernel


def _fd_manipulability(r, q, rows, h=1e-6):
    def w(x):
        return manipulability(r.jacobian(x), rows)

    return np.array([(w(q + h * e) - w(q - h * e)) / (2 * h) for e in np.eye(r.n)])


KERNEL_CASES = [
    ("panda_line", "panda"),
    ("panda_pose_line", "panda"),
    ("iiwa14_pose_line", "iiwa14"),
    ("planar3r_line", "planar3r"),
]


@needs_cc
@pytest.mark.parametrize("name,robot", KERNEL_CASES)
def test_compiled_kernel_matches_pinocchio_and_finite_differences(name, robot):
    inst = _inst(name, duration=0.2)
    r = load_robot(robot)
    rows = list(inst.rows)
    eps = tube_bounds(inst, 0.5)
    ck = CKernel(inst, eps, 1.0, 0.5, True)
    pk = PyKernel(inst, eps, 1.0, 0.5, True)
    model = r.model
    data = model.createData()
    fid = model.getFrameId("tool")
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = r.random_q(rng, 0.1)
        qd = rng.uniform(-1.0, 1.0, r.n)
        Rd = pin.exp3(rng.normal(size=3) * 0.3) @ r.fk(q)[:3, :3]
        pd = r.fk(q)[:3, 3] + rng.normal(size=3) * 0.01
        P = np.r_[pd, Rd.ravel()]
        ck.bind()
        ck.kernel(q, qd, P)
        c = ck.buf
        # Jacobian and error against pinocchio's FK
        T, J = r.fk_jacobian(q)
        np.testing.assert_allclose(c.A, J[rows], atol=1e-12)
        e6 = np.r_[pd - T[:3, 3], orientation_error(Rd, T[:3, :3])]
        np.testing.assert_allclose(c.e, e6[rows], atol=1e-12)
        # w, and ∇w against central differences of pinocchio's Jacobian
        assert c.w[0] == pytest.approx(r.manipulability(q, rows), rel=1e-12)
        fd = _fd_manipulability(r, q, rows)
        np.testing.assert_allclose(c.g, fd, atol=1e-7 * max(1.0, np.abs(fd).max()))
        # drift: pinocchio's classical acceleration at q̈ = 0 ...
        pin.forwardKinematics(model, data, q, qd, np.zeros(r.n))
        pin.updateFramePlacements(model, data)
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        a6 = np.r_[acc.linear, acc.angular]
        np.testing.assert_allclose(c.a, a6[rows], atol=1e-10)
        # ... which is the second difference of the position along q̇ (position rows)
        h = 1e-4
        p2 = (r.fk(q + h * qd)[:3, 3] - 2 * T[:3, 3] + r.fk(q - h * qd)[:3, 3]) / h**2
        pos = [i for i in rows if i < 3]
        np.testing.assert_allclose(c.a[: len(pos)], p2[pos], atol=1e-5)
        # the pinocchio kernel gives the same numbers
        pk.kernel(q, qd, P)
        for a, b in ((c.e, pk.buf.e), (c.A, pk.buf.A), (c.g, pk.buf.g), (c.a, pk.buf.a)):
            np.testing.assert_allclose(a, b, atol=1e-10)


@needs_cc
def test_compiled_step_data_is_the_documented_qp():
    """build(k) fills f, A, bu, bl as the module doc says (checked from pinocchio numbers)."""
    inst = _inst("panda_limits", duration=0.2)
    kw, beta, tube = 7.0, 0.4, 0.5
    eps = tube_bounds(inst, tube)
    ck = CKernel(inst, eps, kw, beta, True)
    b = ck.buf
    b.reset(inst.q0)
    ck.bind()
    b.qdp[:] = np.linspace(-1, 1, 7)
    qdp = b.qdp.copy()
    ck.build(0)
    r, rows, dt, n = inst.robot, list(inst.rows), inst.dt, inst.robot.n
    q = inst.q0
    T, J = r.fk_jacobian(q)
    np.testing.assert_allclose(b.f, -kw * _fd_manipulability(r, q, rows), atol=1e-6)
    np.testing.assert_allclose(b.A, J[rows], atol=1e-12)
    ub = np.minimum(inst.qd_max, beta * (inst.q_max - q) / dt)
    lb = np.maximum(-inst.qd_max, beta * (inst.q_min - q) / dt)
    np.testing.assert_allclose(b.bu[:n], ub, rtol=1e-14)
    np.testing.assert_allclose(b.bl[:n], lb, rtol=1e-14)
    model, data = r.model, r.model.createData()
    pin.forwardKinematics(model, data, q, qdp, np.zeros(n))
    pin.updateFramePlacements(model, data)
    acc = pin.getFrameClassicalAcceleration(
        model, data, model.getFrameId("tool"), pin.LOCAL_WORLD_ALIGNED
    ).linear
    v = (inst.path.p[1] - T[:3, 3]) / dt - 0.5 * dt * acc
    np.testing.assert_allclose(b.bu[n:], v + eps / dt, atol=1e-9)
    np.testing.assert_allclose(b.bl[n:], v - eps / dt, atol=1e-9)
    # advance clips into the box and integrates
    x = np.full(n, 100.0)
    ck.advance(0, x)
    np.testing.assert_allclose(b.Q[1], q + dt * ub, rtol=1e-14)


# ----------------------------------------------------------------- the method


def _fk_errors(inst, Q):
    """Tracking errors, position and speed overshoot from the returned q with the robot's own
    FK (independent of the family's evaluate)."""
    r = inst.robot
    pos = [i for i in inst.rows if i < 3]
    ep, er = [], []
    for k, q in enumerate(Q):
        T = r.fk(q)
        ep.append(np.linalg.norm((inst.path.p[k] - T[:3, 3])[pos]))
        if inst.orient:
            er.append(np.linalg.norm(orientation_error(inst.path.R[k], T[:3, :3])))
    qd = np.diff(Q, axis=0) / inst.dt
    over_q = max(float((Q - inst.q_max).max()), float((inst.q_min - Q).max()))
    over_qd = float((np.abs(qd) - inst.qd_max).max())
    return max(ep), max(er, default=0.0), over_q, over_qd


@pytest.mark.parametrize(
    "name,tube", [("panda_line", 0.9), ("panda_pose_line", 0.5), ("planar3r_circle", 0.9)]
)
def test_qp_tube_is_admissible_remeasured_from_q_and_uses_its_tube(name, tube):
    over = {"duration": 1.5} if name != "planar3r_circle" else {}
    res = run_inline(FAM, name, f"qp_tube(k_w=1e4,tube={tube})", overrides=over)
    row = res.row
    assert row["status"] == "ok" and row["success"], row["message"]
    inst = _inst(name, **over)
    # the same run, trajectory in hand: our own FK from q
    fam = get_family(FAM)
    m = fam.methods["qp_tube"]
    mp = {p.name: p.default for p in m.params} | {"k_w": 1e4, "tube": tube}
    out = TubeRun(Ctx(fam, name, inst, inst.params, m, mp, "direct:daqp", "default"))()
    ep, er, over_q, over_qd = _fk_errors(inst, out.q)
    tol = inst.params["tol_pos"]
    assert ep <= tol and er <= inst.params["tol_rot"]
    assert over_q <= 0.0 and over_qd <= 1e-9  # clipped into the box: no limit is passed
    assert ep > 0.5 * tube * tol  # the tube is used, not just allowed
    assert row["track_err_max"] == pytest.approx(ep, rel=1e-9)
    assert np.isfinite(row["step_kin_median_s"]) and np.isfinite(row["step_qp_median_s"])


def test_qp_tube_beats_qp_and_drift_feedforward_reduces_the_error():
    over = {"duration": 2.0}
    qp = run_inline(FAM, "panda_line", "qp(k_w=100)", overrides=over).row
    tube = run_inline(FAM, "panda_line", "qp_tube(tube=0.9)", overrides=over).row
    assert tube["success"] and qp["success"]
    assert tube["w_gain_vs_pinv_pct"] > qp["w_gain_vs_pinv_pct"] + 3.0
    exact = run_inline(FAM, "panda_line", "qp_tube(tube=0,k_w=1e4)", overrides=over).row
    nodrift = run_inline(FAM, "panda_line", "qp_tube(tube=0,k_w=1e4,drift=false)", overrides=over)
    # (the largest error is the first step's, where no previous velocity exists: use the rms)
    assert exact["track_err_rms"] < 0.5 * nodrift.row["track_err_rms"]


@needs_cc
def test_qp_tube_same_trajectory_on_another_solver_and_kernel():
    """The per-step QP answered by daqp.Model (warm, persistent) and by quadprog through the
    suite's QP interface, with compiled and with pinocchio kinematics: same trajectory."""
    over = {"duration": 0.4, "qd_scale": 0.8}
    ref = run_inline(FAM, "panda_limits", "qp_tube(kernel=codegen)", backend="direct:daqp",
                     settings="high_accuracy", overrides=over)  # fmt: skip
    for spec, backend in (
        ("qp_tube(kernel=codegen)", "direct:quadprog"),
        ("qp_tube(kernel=pinocchio)", "direct:daqp"),
        ("qp_tube(kernel=codegen,tube=0)", "qpsolvers:quadprog"),
    ):
        res = run_inline(FAM, "panda_limits", spec, backend=backend, settings="high_accuracy",
                         overrides=over)  # fmt: skip
        assert res.row["status"] == "ok", res.row["message"]
        if "tube=0" in spec:  # the equality variant against daqp's equality rows
            eq = run_inline(FAM, "panda_limits", spec, backend="direct:daqp",
                            settings="high_accuracy", overrides=over)  # fmt: skip
            np.testing.assert_allclose(res.series["ts/q"], eq.series["ts/q"], atol=1e-6)
        else:
            np.testing.assert_allclose(res.series["ts/q"], ref.series["ts/q"], atol=1e-6)


def test_qp_tube_never_passes_a_limit_even_at_huge_gain():
    row = run_inline(FAM, "panda_limits", "qp_tube(k_w=1e6,tube=0.9)", overrides={"duration": 2.0})
    assert row.row["pos_limit_violation"] == 0.0 and row.row["vel_limit_violation"] <= 1e-12


def test_qp_tube_slack_variant_when_the_tube_cannot_be_kept():
    over = {"duration": 0.5, "dt": 0.005, "qd_scale": 0.3}  # the path needs more speed
    row = run_inline(FAM, "panda_limits", "qp_tube", overrides=over).row
    assert row["status"] == "ok" and "slack steps" in row["message"]
    assert row["vel_limit_violation"] <= 1e-12 and row["pos_limit_violation"] == 0.0
    assert not row["success"] and row["track_err_max"] > 1e-3


# ----------------------------------------------------------------- nlp_path, pink


def test_interpolation_matches_numpy_per_joint():
    rng = np.random.default_rng(2)
    tk = np.sort(np.r_[0.0, rng.uniform(0, 1, 8), 1.0])
    Qk = rng.normal(size=(len(tk), 3))
    t = np.linspace(0, 1, 57)
    ref = np.column_stack([np.interp(t, tk, Qk[:, j]) for j in range(3)])
    np.testing.assert_allclose(interpolate(tk, Qk, t), ref, atol=1e-14)


def test_nlp_path_is_judged_on_the_control_grid():
    """Equality at the knots only looks perfect at the knots, but its interpolated chords
    leave the path between them: judged on every control sample it is not admissible; the
    default (tube and interior points) is, and beats the per-step methods."""
    coarse = run_inline(FAM, "panda_line_coarse", "nlp_path(knots=60,tube=0,checks=0)",
                        backend="casadi:ipopt")  # fmt: skip
    assert coarse.row["steps"] == 500 and not coarse.row["success"]
    assert coarse.row["track_err_max"] > 1e-3
    full = run_inline(FAM, "panda_line_coarse", "nlp_path", backend="casadi:ipopt").row
    assert full["success"], full["message"]
    assert "warm start: the qp_tube run (in setup_time_s)" in full["message"]
    tube = run_inline(FAM, "panda_line_coarse", "qp_tube(tube=0.5)").row
    assert full["w_gain_vs_pinv_pct"] > tube["w_gain_vs_pinv_pct"]


def test_pink_is_warm_started_with_its_previous_solution(monkeypatch):
    pytest.importorskip("pink")
    import qpsolvers

    seen = []
    real = qpsolvers.solve_problem

    def spy(problem, solver, initvals=None, **kw):
        seen.append(None if initvals is None else np.array(initvals))
        sol = real(problem, solver, initvals=initvals, **kw)
        seen.append(np.array(sol.x))
        return sol

    monkeypatch.setattr(qpsolvers, "solve_problem", spy)  # pink calls qpsolvers.solve_problem
    run_inline(FAM, "panda_line", "pink", backend="qpsolvers:daqp", overrides={"duration": 0.05})
    # the harness may call solve() k times back to back (short solves are timed in batches):
    # every call starts cold at its first step and warm at every later one
    starts = [k for k in range(0, len(seen), 2) if seen[k] is None]
    steps = len(seen) // 2
    assert starts and starts[0] == 0 and steps % len(starts) == 0
    per_call = steps // len(starts)
    assert per_call > 1 and starts == list(range(0, len(seen), 2 * per_call))
    for k in range(2, len(seen), 2):
        if k not in starts:  # every later step starts at the previous answer
            np.testing.assert_allclose(seen[k], seen[k - 1], rtol=1e-12, atol=1e-15)
    seen.clear()
    run_inline(FAM, "panda_line", "pink(warm_start=false)", backend="qpsolvers:daqp",
               overrides={"duration": 0.05})  # fmt: skip
    assert all(x is None for x in seen[0::2])


def test_pink_gain_enters_only_as_gain_times_rate():
    pytest.importorskip("pink")
    over = {"duration": 0.5}
    a = run_inline(FAM, "panda_line", "pink(rate=0.05)", backend="qpsolvers:daqp", overrides=over)
    b = run_inline(FAM, "panda_line", "pink(rate=0.1,gain=0.5)", backend="qpsolvers:daqp",
                   overrides=over)  # fmt: skip
    np.testing.assert_allclose(a.series["ts/q"], b.series["ts/q"], atol=1e-12)
