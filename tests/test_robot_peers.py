"""The peers on every robot (issue 24 §4): TRAC-IK and Drake read the robot's own URDF with the
suite's base and tool links, checked against pinocchio's model of the whole file (an
independent reference: no chain extraction, no locking, no re-basing), on arms that exercise
each case — a prismatic torso (TIAGo), continuous joints (Kinova), a base that is not the
root's world (the catalog UR5), a gripper held still (Panda, z1), a transmission of a joint the
file lacks (talos_left_arm), a base below the root on a rotated mount (Baxter's left arm), the user's gravity (z1 on a wall);
the URDF written from a model reproduces it near gimbal lock (the
FK mismatch of TIAGo's written URDF); both peers run a robot given by its example-robot-data
name."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from bench.case import run_inline
from problems.robots import load_robot

#: Baxter's left arm from its rotated mount: a base below the root, gravity not along −z
BAXTER_LEFT = {
    "name": "baxter_left",
    "example_robot_data": "baxter",
    "base": "left_arm_mount",
    "tool": "left_hand_link",
}
#: z1 on a wall: the user's gravity, along the base's −y
Z1_WALL = {"name": "z1_wall", "example_robot_data": "z1", "gravity": [0.0, -9.81, 0.0]}
ROBOTS = ["tiago_no_hand", "kinova", "ur5", "panda", "z1", "talos_left_arm", BAXTER_LEFT, Z1_WALL]
IDS = [r if isinstance(r, str) else r["name"] for r in ROBOTS]


def _full_fk(r):
    """q ↦ pose of the tool link in the base link, from pinocchio's model of the whole URDF
    file (the joints off the chain at the positions the suite holds them)."""
    full = pin.buildModelFromUrdf(r.urdf.path)
    data = full.createData()
    base = full.getFrameId(r.urdf.base, pin.FrameType.BODY)
    tool = full.getFrameId(r.urdf.tool, pin.FrameType.BODY)
    held = dict(zip(r.urdf.locked, r.urdf.held))

    def q_full(q):
        angle = dict(zip(r.joint_names, q)) | held
        out = []
        for i in range(1, full.njoints):
            x = angle[full.names[i]]
            out += [math.cos(x), math.sin(x)] if full.joints[i].nq == 2 else [x]
        return np.array(out)

    def fk(q):
        pin.framesForwardKinematics(full, data, q_full(q))
        return (data.oMf[base].inverse() * data.oMf[tool]).homogeneous

    return fk


@pytest.mark.parametrize("name", ROBOTS, ids=IDS)
def test_tracik_reads_the_robots_own_urdf_with_the_suites_links(name):
    pytracik = pytest.importorskip("pytracik")
    from problems.ik.targets.tracik_peer import make_solver, tracik_chain

    r = load_robot(name)
    ch = tracik_chain(r)
    assert (ch.base, ch.tip) == (r.urdf.base, r.urdf.tool) and r.urdf.path in ch.origin
    s = make_solver(r, 0.005, 1e-6)
    ref = _full_fk(r)
    rng = np.random.default_rng(11)
    for _ in range(30):
        q = r.random_q(rng)
        assert np.abs(np.asarray(pytracik.fk(s, q)) - ref(q)).max() < 1e-9


@pytest.mark.parametrize("name", ROBOTS, ids=IDS)
def test_drake_reads_the_robots_own_urdf_with_the_suites_links(name):
    """Drake's plant of the file: the tool's pose in the base frame is pinocchio's of the whole
    file, Drake's world is the suite's base frame, its gravity torques are pinocchio's."""
    pytest.importorskip("pydrake")
    from problems.min_time.drake_method import drake_plant

    r = load_robot(name)
    dp = drake_plant(r)
    plant = dp.plant
    ctx = plant.CreateDefaultContext()
    base = plant.world_frame() if r.urdf.base == "world" else plant.GetFrameByName(r.urdf.base)
    tool = plant.GetFrameByName(r.urdf.tool)
    ref = _full_fk(r)
    rng = np.random.default_rng(12)
    for _ in range(20):
        q = r.random_q(rng)
        plant.SetPositions(ctx, dp.to_drake(q))
        T = ref(q)
        assert np.abs(plant.CalcRelativeTransform(ctx, base, tool).GetAsMatrix4() - T).max() < 1e-12
        X_wt = plant.CalcRelativeTransform(ctx, plant.world_frame(), tool).GetAsMatrix4()
        assert np.abs(X_wt - T).max() < 1e-12
        g = -plant.CalcGravityGeneralizedForces(ctx)[dp.perm]
        assert np.abs(g - r.gravity(q)).max() < 1e-9 * max(1.0, np.abs(g).max())
    assert dp.notes == []


def test_the_urdf_written_from_a_model_reproduces_it_at_gimbal_lock():
    """TIAGo's URDF writes arm joints 4 and 6 at pitch −1.57079632679 (cos p = 5e-12): the URDF
    written from its model (for peers that read only a URDF) reads back with the model's FK to
    1e-12, and TRAC-IK on it to 1e-9 (it missed by 1.88e-05)."""
    from problems.ik.targets.urdf_export import TIP, chain_urdf

    r = load_robot("tiago_no_hand")
    text = chain_urdf(r)
    m = pin.buildModelFromXML(text)
    d = m.createData()
    fid = m.getFrameId(TIP)
    rng = np.random.default_rng(3)
    qs = [r.random_q(rng) for _ in range(20)]
    for q in qs:
        pin.framesForwardKinematics(m, d, q)
        assert np.abs(d.oMf[fid].homogeneous - r.fk(q)).max() < 1e-12
    pytracik = pytest.importorskip("pytracik")
    s = pytracik.TRAC_IK("base_link", TIP, text, 0.005, 1e-6, pytracik.Speed)
    for q in qs:
        assert np.abs(np.asarray(pytracik.fk(s, q)) - r.fk(q)).max() < 1e-9


def test_rpy_of_rebuilds_the_rotation_near_gimbal_lock():
    from problems.robots.urdf import rpy_of

    rng = np.random.default_rng(5)
    for k in range(3000):
        rpy = rng.uniform(-math.pi, math.pi, 3)
        if k % 2:
            rpy[1] = math.copysign(math.pi / 2 - 10 ** rng.uniform(-16, -2), rng.normal())
        R = pin.rpy.rpyToMatrix(*rpy)
        assert np.abs(pin.rpy.rpyToMatrix(*rpy_of(R)) - R).max() < 5e-15


def test_both_peers_run_a_robot_given_by_its_example_robot_data_name():
    """TRAC-IK on TIAGo's arm and torso (prismatic), Drake's TOPP-RA on a UR10 path, each by
    ``robot = "NAME"``: they run, and agree with the suite (the targets it reaches are
    confirmed by the suite's FK; Drake's duration is toppra's on the same grid)."""
    pytest.importorskip("pytracik")
    pytest.importorskip("pydrake")
    # a budget no machine reaches (tests never depend on timings): TRAC-IK's Speed solve type
    # returns at its first solution, so 10 targets take milliseconds on a quiet machine
    tiago = {"robot": "tiago_no_hand", "targets": 10, "time_budget": 10.0}
    ik = run_inline("ik_targets", "x", "tracik", overrides=tiago).row
    assert ik["status"] == "ok" and ik["success_rate"] >= 0.9, ik["message"]
    path = {"robot": "ur10", "waypoints": [[0.0, -1.2, 1.5, -1.9, -1.57, 0.3],
                                           [0.6, -1.0, 1.2, -1.6, -1.3, 0.7]],
            "torque_scale": 0.5, "gridpoints": 200}  # fmt: skip
    t = run_inline("min_time", "x", "toppra", overrides=path).row
    d = run_inline("min_time", "x", "drake_toppra", overrides=path).row
    assert d["status"] == "ok", d["message"]
    assert d["duration_s"] == pytest.approx(t["duration_s"], rel=1e-3)
