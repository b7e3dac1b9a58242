"""Tests of issue 24 in the redundancy family: the seeded generator, scale-free defaults,
prismatic joints, the turning pose line, and the self-motion explorer of qp_tube — each
against an independent reference (pinocchio's Jacobian and finite differences, scipy's
rotations, a robot and task scaled by hand, the self-motion traced here with numpy)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bench.case import get_instance, run_inline
from bench.registry import get_family
from problems import codegen as ccode
from problems.kinematics import ManipulabilityGradient, manipulability, pose_error
from problems.redundancy.generate import (
    MIN_INV_COND,
    generate,
    generate_goal_line,
    sample_path,
)
from problems.robots import load_robot

FAM = "redundancy"
needs_cc = pytest.mark.skipif(not ccode.probe()[0], reason="no working C compiler")


def _build(p: dict):
    fam = get_family(FAM)
    params = fam.resolve_params(dict(p), "gen")
    return get_instance(fam, "gen", params)


# ----------------------------------------------------------------- the generator


@pytest.mark.parametrize("robot", ["planar3r", "panda", "kinova"])
def test_generated_instances_are_explicit_valid_and_reproducible(robot):
    a = generate(np.random.default_rng([7, 1]), robot)
    b = generate(np.random.default_rng([7, 1]), robot)
    assert a == b  # the same seed draws the same instance
    assert generate(np.random.default_rng([8, 1]), robot) != a
    fam = get_family(FAM)
    assert set(a) == {p.name for p in fam.params}  # every family parameter, explicit
    assert None not in a.values() and json.loads(json.dumps(a)) == a  # plain data
    fam.resolve_params(dict(a), "gen")  # the family's own validate, reachability included
    r = load_robot(robot)
    q0 = np.asarray(a["q0"])
    assert np.all(q0 >= r.q_min) and np.all(q0 <= r.q_max)
    # well conditioned: σ_min/σ_max of pinocchio's task Jacobian (orientation rows × reach)
    rows = [0, 1] if r.planar else [0, 1, 2, 3, 4, 5][: 6 if a["task"] == "pose" else 3]
    if r.planar and a["task"] == "pose":
        rows = [0, 1, 5]
    J = r.jacobian(q0) * np.array([1, 1, 1, r.reach, r.reach, r.reach])[:, None]
    s = np.linalg.svd(J[rows], compute_uv=False)
    assert s[-1] / s[0] >= MIN_INV_COND


TALOS = {
    "name": "talos_arm",
    "example_robot_data": "talos_left_arm",
    "tool": "wrist_left_ft_tool_link",
}
#: a circle in the workspace of the arm that its joint 1 cannot follow inside its range
#: (arm_left_2 ≥ 0): the family's reachability test (limits not imposed) accepts it
BLOCKED = {
    "robot": TALOS,
    "task": "position",
    "path": "circle",
    "radius": 0.08,
    "normal": [-0.8578, -0.4174, 0.2999],
    "duration": 4.105,
    "dt": 0.002,
    "q0": [0.421, -1.582, -1.7425, -1.1741, -0.3805, -0.3383],
}


def test_generator_keeps_only_paths_followed_inside_the_limits():
    """The family's validate accepts the blocked circle; qp_tube (which never passes a
    limit) cannot track it; the generator's check refuses it, and keeps what qp_tube, judged
    by the suite, tracks on the arm's generated instances."""
    from problems.redundancy.generate import _followable

    fam = get_family(FAM)
    p = fam.resolve_params(dict(BLOCKED), "blocked")  # no ValueError: in the workspace
    row = run_inline(FAM, "blocked", "qp_tube", overrides=BLOCKED).row
    assert not row["success"] and row["track_err_max"] > 1e-3
    assert not _followable(p, load_robot(TALOS), (0, 1, 2))
    rng = np.random.default_rng(11)
    for _ in range(2):
        g = generate(rng, TALOS)
        row = run_inline(FAM, "gen", "qp_tube", overrides=g).row
        assert row["success"], (g, row["message"])


def test_generator_refuses_a_robot_without_redundancy():
    with pytest.raises(ValueError, match="no redundancy"):
        generate(np.random.default_rng(0), "planar2r")


def test_generated_sets_draw_both_tasks_both_shapes_and_the_default_start():
    rng = np.random.default_rng(3)
    draws = [generate(rng, "iiwa14") for _ in range(12)]
    assert {d["task"] for d in draws} == {"position", "pose"}
    assert {d["path"] for d in draws} == {"line", "circle"}
    nominal = list(load_robot("iiwa14").q_nominal)
    assert any(np.allclose(d["q0"], nominal) for d in draws)  # the symmetric default start


def test_turning_line_follows_the_rotation_vector():
    """A pose line turns the tool from R₀ to exp(r) R₀ (scipy's rotation vector), along the
    timing law, with the angular velocity that the finite differences of R give."""
    from scipy.spatial.transform import Rotation

    p = generate_goal_line(np.random.default_rng(4), "panda")
    r = load_robot("panda")
    sp = sample_path(p, r, np.asarray(p["q0"]), 0.001)
    R0 = r.fk(np.asarray(p["q0"]))[:3, :3]
    end = Rotation.from_rotvec(p["rotation"]).as_matrix() @ R0
    np.testing.assert_allclose(sp.R[-1], end, atol=1e-12)
    np.testing.assert_allclose(sp.p[-1] - sp.p[0], p["displacement"], atol=1e-12)
    k = len(sp.t) // 3
    dR = Rotation.from_matrix(sp.R[k + 1] @ sp.R[k - 1].T).as_rotvec() / (2 * 0.001)
    np.testing.assert_allclose(dR, sp.w[k], rtol=1e-5, atol=1e-9)


# ----------------------------------------------------------------- scale-free defaults


def _iiwa_scaled(s: float) -> dict:
    """The catalog iiwa14's standard DH table with every length × s."""
    alpha = (-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, 0)
    d = (0.36, 0.0, 0.42, 0.0, 0.40, 0.0, 0.126)
    r = load_robot("iiwa14")
    return {
        "name": f"iiwa_x{s:g}",
        "dh": [[0.0, a, s * di, 0.0] for a, di in zip(alpha, d)],
        "q_limits": [[lo, hi] for lo, hi in zip(r.q_min, r.q_max)],
        "qd_max": list(r.qd_max),
    }


@needs_cc
@pytest.mark.parametrize("method", ["qp_tube", "gradient_projection", "qp"])
def test_defaults_are_scale_free(method):
    """The same arm and task at twice the size (every length, the path and the position
    tolerance × 2; w and ∇w then × 8 on the position rows): every default gain normalised
    by the instance's own scales gives the same joint trajectory and the same w gain."""
    q0 = [0.3, 0.6, -0.4, -1.3, 0.5, 0.9, 0.2]
    rows = {}
    for s in (1.0, 2.0):
        over = {
            "robot": _iiwa_scaled(s),
            "task": "position",
            "path": "line",
            "q0": q0,
            "displacement": [0.1 * s, -0.05 * s, 0.08 * s],
            "duration": 1.0,
            "dt": 0.01,
            "tol_pos": 1e-3 * s,
        }
        rows[s] = run_inline(FAM, f"x{s:g}", method, overrides=over)
    a, b = rows[1.0], rows[2.0]
    assert a.row["success"] and b.row["success"], (a.row["message"], b.row["message"])
    assert a.row["w_gain_vs_pinv_pct"] > 1.0
    np.testing.assert_allclose(a.series["ts/q"], b.series["ts/q"], atol=1e-7)
    assert b.row["w_gain_vs_pinv_pct"] == pytest.approx(a.row["w_gain_vs_pinv_pct"], rel=1e-6)


# ----------------------------------------------------------------- prismatic joints


def _fd(r, q, rows, h=1e-6):
    return np.array(
        [
            (
                manipulability(r.jacobian(q + h * e), rows)
                - manipulability(r.jacobian(q - h * e), rows)
            )
            / (2 * h)
            for e in np.eye(r.n)
        ]
    )


@pytest.mark.parametrize("robot", ["tiago_no_hand", "stanford"])
def test_analytic_gradient_with_prismatic_joints_matches_finite_differences(robot):
    r = load_robot(robot)
    assert "P" in r.joint_types
    rng = np.random.default_rng(2)
    for rows in [(0, 1, 2), (0, 1, 2, 3, 4, 5)][: 2 if r.n > 6 else 1]:
        mg = ManipulabilityGradient(r.n, rows)
        for _ in range(3):
            q = r.random_q(rng, 0.1)
            w, g = mg(r.jacobian(q))
            fd = _fd(r, q, rows)
            assert w == pytest.approx(manipulability(r.jacobian(q), rows), rel=1e-12)
            np.testing.assert_allclose(g, fd, atol=1e-7 * np.abs(fd).max())


@needs_cc
def test_compiled_kernel_with_a_prismatic_joint_matches_pinocchio():
    """tiago's prismatic torso: the compiled step kernel's J_r, e, w, ∇w and ∇²w against
    pinocchio's Jacobian, pose error and finite differences of w."""
    from problems.redundancy.instance import tube_bounds
    from problems.redundancy.tube_kernel import CKernel

    p = generate(np.random.default_rng(5), "tiago_no_hand") | {"duration": 0.2}
    inst = _build(p)
    r, rows = inst.robot, list(inst.rows)
    ck = CKernel(inst, tube_bounds(inst, 0.5), 1.0, 0.5, True, horizon=0.1)
    rng = np.random.default_rng(6)
    for _ in range(3):
        q = r.random_q(rng, 0.1)
        T = r.fk(q)
        P = np.r_[T[:3, 3] + 0.01, T[:3, :3].ravel()]
        ck.bind()
        ck.kernel(q, np.zeros(r.n), P)
        b = ck.buf
        np.testing.assert_allclose(b.A, r.jacobian(q)[rows], atol=1e-12)
        np.testing.assert_allclose(b.e, pose_error(T, P[:3], T[:3, :3])[rows], atol=1e-12)
        assert b.w[0] == pytest.approx(manipulability(r.jacobian(q), rows), rel=1e-12)
        fd = _fd(r, q, rows)
        np.testing.assert_allclose(b.g, fd, atol=1e-7 * np.abs(fd).max())
        h = 1e-5
        H = np.array(
            [(_fd(r, q + h * e, rows) - _fd(r, q - h * e, rows)) / (2 * h) for e in np.eye(r.n)]
        )
        np.testing.assert_allclose(b.Hw, H, atol=2e-4 * np.abs(H).max())


def test_redundancy_runs_a_prismatic_arm():
    p = generate(np.random.default_rng(9), "tiago_no_hand") | {"duration": 1.0}
    row = run_inline(FAM, "tiago", "qp_tube", overrides=p).row
    assert row["success"], row["message"]


# ----------------------------------------------------------------- the explorer


TRAP = {  # iiwa14 pose line from its symmetric default start (issue 24)
    "robot": "iiwa14",
    "task": "pose",
    "path": "line",
    "q0": [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0],
    "displacement": [-0.03, -0.277, -0.108],
    "duration": 2.0,
    "dt": 0.005,
}


def _self_motion_w(r, q0, rows, s_max, ds=0.02):
    """w along the self-motion through q0 (both directions, arc steps ds, each corrected
    back onto the task pose by Newton steps): an independent trace in numpy."""
    T0 = r.fk(q0)
    out = {}
    for sign in (1.0, -1.0):
        q, z_prev = np.array(q0, float), None
        for i in range(int(s_max / ds) + 1):
            J = r.jacobian(q)[rows]
            out[round(sign * i * ds, 6)] = manipulability(r.jacobian(q), tuple(rows))
            z = np.linalg.svd(J)[2][-1]
            z = sign * z if z_prev is None else (z if z @ z_prev >= 0 else -z)
            z_prev = z
            q = q + ds * z
            for _ in range(4):
                e = pose_error(r.fk(q), T0[:3, 3], T0[:3, :3])[rows]
                q = q + np.linalg.pinv(r.jacobian(q)[rows]) @ e
    return out


def test_the_symmetric_start_is_a_local_maximum_along_the_self_motion():
    """The trap exists independently of any method: w is locally highest at the start along
    the self-motion, and much higher further along it."""
    r = load_robot("iiwa14")
    w = _self_motion_w(r, np.array(TRAP["q0"]), [0, 1, 2, 3, 4, 5], 2.0)
    w0 = w[0.0]
    assert w[0.1] < w0 and w[-0.1] < w0  # a local maximum
    assert max(w.values()) > 1.03 * w0  # a better ridge further along


@needs_cc
def test_explorer_escapes_the_trap_the_greedy_climb_cannot():
    greedy = run_inline(FAM, "trap", "qp_tube(explore=0)", overrides=TRAP).row
    explorer = run_inline(FAM, "trap", "qp_tube", overrides=TRAP).row
    assert greedy["success"] and explorer["success"], explorer["message"]
    assert greedy["w_gain_vs_pinv_pct"] < 3.0  # the tube's slack only: no gain escapes
    assert explorer["w_gain_vs_pinv_pct"] > 20.0 and "1 transits" in explorer["message"]


@needs_cc
def test_compiled_explorer_and_its_numpy_reference_take_the_same_path():
    c = run_inline(FAM, "trap", "qp_tube(kernel=codegen)", overrides=TRAP)
    p = run_inline(FAM, "trap", "qp_tube(kernel=pinocchio)", overrides=TRAP)
    assert "1 transits" in c.row["message"]
    np.testing.assert_allclose(p.series["ts/q"], c.series["ts/q"], atol=1e-9)
    stats = [m.split("explorer: ")[1] for m in (c.row["message"], p.row["message"])]
    assert stats[0] == stats[1]


# ----------------------------------------------------------------- fair fronts


def test_nightly_gives_every_front_method_the_same_points_per_instance():
    """Issue 24 §5: in the nightly, every method with a front (peers included) runs the same
    number of parameter points per instance on its front backend at the default preset, so
    that the report's best point per method is chosen with equal chance everywhere."""
    from bench.registry import get_family
    from bench.suites import Filters, expand, load_suite

    flt = Filters(family=[FAM])
    jobs = expand(load_suite("nightly", flt), flt)
    points: dict = {}
    for j in jobs:
        if j.settings != "default":
            continue
        points.setdefault((j.instance, j.method.split("(")[0], j.backend), set()).add(j.method)
    per: dict = {}
    for (inst, name, _backend), specs in points.items():
        per.setdefault(inst, {})
        per[inst][name] = max(per[inst].get(name, 0), len(specs))
    fronts = {"gradient_projection", "qp", "qp_tube", "pink"}
    builtin = set(get_family(FAM).instances)
    assert builtin & set(per)
    for inst, sizes in per.items():
        got = {sizes[m] for m in fronts}
        # the built-in instances have fronts; the nightly's generated share runs every method
        # at its defaults only (one point each: the same chance too)
        assert len(got) == 1 and (got.pop() > 1) == (inst in builtin), (inst, sizes)
