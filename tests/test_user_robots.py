"""Robots defined by the user (issue 19 §1): a URDF file, a URDF example-robot-data ships, a
standard or modified DH table — checked against independent references (the full pinocchio
model of the same URDF, the catalog robot of the same table, the published Panda table against
the Panda URDF, toppra called directly on the URDF's own limits), and run from a TOML suite
alone in every family they have the data for."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from bench.registry import InputError, get_family
from bench.suites import parse_toml_suite
from problems.robots import erd_robots_dir, load_robot, robot_definition
from problems.robots.erd import erd_urdfs
from tests.helpers import bench_run
from tests.test_robots import _c_scaled

ERD = Path(erd_robots_dir())
UR10 = ERD / "ur_description" / "urdf" / "ur10_robot.urdf"
UR10_JOINTS = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]
UR10_Q0 = [0.0, -1.2, 1.5, -1.9, -1.57, 0.3]
UR10_PATH = [UR10_Q0, [0.6, -1.0, 1.2, -1.6, -1.3, 0.7], [1.2, -0.8, 0.8, -1.2, -1.0, 1.2]]
XARM_Q0 = [0.0, 0.3, 0.0, 1.2, 0.0, 0.9, 0.0]


def _xml_limits(urdf: Path) -> dict:
    """Each joint's ``<limit>`` element, read from the file with ElementTree (not pinocchio)."""
    joints = ET.parse(urdf).getroot().findall("joint")
    return {j.get("name"): j.find("limit") for j in joints if j.find("limit") is not None}


def _states(r, n: int = 20, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield r.random_q(rng), rng.uniform(-1, 1, r.n), rng.uniform(-3, 3, r.n)


# ---------------------------------------------------------------- URDF chains


def test_example_robot_data_names_come_from_the_installed_files():
    names = erd_urdfs()
    assert names["ur10"].name == "ur10_robot" and Path(names["ur10"].path) == UR10
    assert {"xarm7", "z1", "kinova", "so100", "talos_left_arm"} <= set(names)
    for e in names.values():
        assert Path(e.path).is_file() and e.path.startswith(str(ERD))


def test_urdf_chain_from_a_rotated_mount_equals_the_full_model():
    """Baxter's left arm from its (rotated) arm mount: every other joint locked at 0, the
    chain's FK, Jacobian and gravity torques equal the full URDF model's, re-expressed in
    the mount frame."""
    r = load_robot(
        {
            "name": "baxter_left",
            "example_robot_data": "baxter",
            "base": "left_arm_mount",
            "tool": "left_hand_link",
        }
    )
    assert r.n == 7 and r.has_dynamics
    full = pin.buildModelFromUrdf(str(ERD / "baxter_description" / "urdf" / "baxter.urdf"))
    data = full.createData()
    mount, hand = full.getFrameId("left_arm_mount"), full.getFrameId("left_hand_link")
    cols = [full.joints[full.getJointId(j)].idx_v for j in r.joint_names]
    for q, _, _ in _states(r):
        qf = pin.neutral(full)
        qf[cols] = q
        pin.computeJointJacobians(full, data, qf)
        pin.updateFramePlacements(full, data)
        oMb = data.oMf[mount]
        T = (oMb.inverse() * data.oMf[hand]).homogeneous
        assert np.abs(r.fk(q) - T).max() < 1e-12
        J = pin.getFrameJacobian(full, data, hand, pin.LOCAL_WORLD_ALIGNED)[:, cols]
        R = oMb.rotation.T
        J_base = np.vstack([R @ J[:3], R @ J[3:]])
        assert np.abs(r.jacobian(q) - J_base).max() < 1e-12
        g_full = pin.computeGeneralizedGravity(full, data, qf)[cols]
        assert np.abs(r.gravity(q) - g_full).max() < 1e-9


def test_continuous_joints_become_revolute_joints_with_two_turns():
    """Kinova's continuous joints (cos/sin in pinocchio) become revolute joints on ±2π; FK
    equals the full model's at the same angles."""
    r = load_robot("kinova")
    full = pin.buildModelFromUrdf(str(ERD / "kinova_description" / "robots" / "kinova.urdf"))
    data = full.createData()
    assert r.n == 6 and "continuous" in r.limits_source
    assert r.q_min[0] == pytest.approx(-2 * math.pi) and r.q_max[0] == pytest.approx(2 * math.pi)
    assert r.urdf.tool == "j2s6s200_end_effector"  # fixed to link 6: the default chain's end
    tool = full.getFrameId("j2s6s200_end_effector")
    for q, _, _ in _states(r, 10):
        qf = np.concatenate(
            [
                [math.cos(a), math.sin(a)] if full.joints[i + 1].nq == 2 else [a]
                for i, a in enumerate(q)
            ]
        )
        pin.framesForwardKinematics(full, data, qf)
        assert np.abs(r.fk(q) - data.oMf[tool].homogeneous).max() < 1e-12


def test_urdf_limits_are_read_and_overridable(tmp_path):
    lim = _xml_limits(UR10)
    r = load_robot("ur10")
    for k, nm in enumerate(UR10_JOINTS):
        assert r.qd_max[k] == float(lim[nm].get("velocity"))
        assert r.tau_max[k] == float(lim[nm].get("effort"))
        assert r.q_min[k] == pytest.approx(float(lim[nm].get("lower")), abs=1e-12)
    assert not r.has_acceleration_limits
    over = load_robot(
        {
            "name": "slow_ur10",
            "example_robot_data": "ur10",
            "qd_max": 1.0,
            "qdd_max": [5.0] * 6,
            "q_limits": [[-3.0, 3.0]] * 6,
        }
    )
    assert np.all(over.qd_max == 1.0) and np.all(over.qdd_max == 5.0)
    assert np.all(over.q_max == 3.0) and np.all(over.tau_max == r.tau_max)
    assert "qd_max" in over.limits_source


def test_a_definition_is_canonical_idempotent_and_pins_its_file(tmp_path):
    shutil.copy(UR10, tmp_path / "arm.urdf")
    d = robot_definition({"name": "arm", "urdf": "arm.urdf"}, tmp_path)
    assert d["urdf"] == str(tmp_path / "arm.urdf")
    assert d["sha256"] == hashlib.sha256(UR10.read_bytes()).hexdigest()
    assert (d["base"], d["tool"]) == ("world", "tool0")  # root, the tool link of the flange
    assert robot_definition(d) == d
    (tmp_path / "arm.urdf").write_text(UR10.read_text().replace('velocity="2.16"', 'velocity="2"'))
    with pytest.raises(ValueError, match="has changed"):
        robot_definition(d)


# ---------------------------------------------------------------- DH tables

PUMA_TOML = """
[[robot]]
name = "my_puma"
dh = [[0.0, 1.5707963267948966, 0.67183, 0.0],
      [0.4318, 0.0, 0.0, 0.0],
      [0.0203, -1.5707963267948966, 0.15005, 0.0],
      [0.0, 1.5707963267948966, 0.4318, 0.0],
      [0.0, -1.5707963267948966, 0.0, 0.0],
      [0.0, 0.0, 0.0, 0.0]]
q_limits = [[-2.792526803190927, 2.792526803190927], [-0.7853981633974483, 3.9269908169872414],
            [-3.9269908169872414, 0.7853981633974483], [-1.9198621771937625, 2.9670597283903604],
            [-1.7453292519943295, 1.7453292519943295], [-4.642575810304916, 4.642575810304916]]
qd_max = [2.0, 2.0, 2.0, 4.0, 4.0, 4.0]
tau_max = [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]
mass = [0.0, 17.4, 4.8, 0.82, 0.34, 0.09]
com = [[0, 0, 0], [-0.3638, 0.006, 0.2275], [-0.0203, -0.0141, 0.070], [0, 0.019, 0], [0, 0, 0],
       [0, 0, 0.032]]
inertia = [[0, 0.35, 0, 0, 0, 0], [0.13, 0.524, 0.539, 0, 0, 0], [0.066, 0.086, 0.0125, 0, 0, 0],
           [1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0], [0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0],
           [0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0]]
q_nominal = [0.0, 0.7853981633974483, -3.141592653589793, 0.0, 0.7853981633974483, 0.0]

[[instance]]
family = "min_time"
name = "mine"
robot = "my_puma"
waypoints = [[0.0, 0.785, -3.14, 0.0, 0.785, 0.0], [0.8, 0.3, -2.6, 0.5, 0.3, 0.6]]
torque_scale = 0.5

[[case]]
family = "min_time"
instances = ["mine"]
methods = ["toppra"]
"""


def test_dh_robot_from_toml_equals_the_catalog_puma560(tmp_path):
    """The Puma 560's table typed into a TOML suite (the published values, docs/references.md)
    gives the catalog puma560: FK, Jacobian, RNEA and the mass matrix agree."""
    import tomllib

    suite = parse_toml_suite(tomllib.loads(PUMA_TOML), str(tmp_path / "s.toml"))
    params = suite.user_instances[("min_time", "mine")]
    mine, ref = load_robot(params["robot"]), load_robot("puma560")
    assert mine.n == 6 and mine.has_dynamics and mine.dh.convention == "standard"
    for q, qd, qdd in _states(ref):
        assert np.abs(mine.fk(q) - ref.fk(q)).max() < 1e-12
        assert np.abs(mine.jacobian(q) - ref.jacobian(q)).max() < 1e-12
        assert np.abs(mine.rnea(q, qd, qdd) - ref.rnea(q, qd, qdd)).max() < 1e-9
        assert np.abs(mine.mass_matrix(q) - ref.mass_matrix(q)).max() < 1e-12
    assert np.allclose(mine.q_min, ref.q_min) and np.allclose(mine.tau_max, ref.tau_max)


def test_modified_dh_panda_equals_the_panda_urdf():
    """Franka's published modified-DH table (Craig) with the hand TCP as the tool reproduces
    the example-robot-data URDF of the catalog panda."""
    pi = math.pi
    mine = load_robot(
        {
            "name": "panda_mdh",
            "dh_convention": "modified",
            "dh": [
                [0, 0, 0.333, 0],
                [0, -pi / 2, 0, 0],
                [0, pi / 2, 0.316, 0],
                [0.0825, pi / 2, 0, 0],
                [-0.0825, -pi / 2, 0.384, 0],
                [0, pi / 2, 0, 0],
                [0.088, pi / 2, 0, 0],
            ],
            "q_limits": [
                [-2.8973, 2.8973],
                [-1.7628, 1.7628],
                [-2.8973, 2.8973],
                [-3.0718, -0.0698],
                [-2.8973, 2.8973],
                [-0.0175, 3.7525],
                [-2.8973, 2.8973],
            ],
            "tool_xyz": [0.0, 0.0, 0.107 + 0.1034],  # flange d = 0.107, then the hand TCP
            "tool_rpy": [0.0, 0.0, -pi / 4],
        }
    )
    ref = load_robot("panda")
    assert not mine.has_dynamics and not mine.has_velocity_limits
    for q, _, _ in _states(ref, 50):
        assert np.abs(mine.fk(q) - ref.fk(q)).max() < 1e-12
        assert np.abs(mine.jacobian(q) - ref.jacobian(q)).max() < 1e-12


def test_panda_carries_franka_acceleration_limits():
    r = load_robot("panda")
    assert r.has_acceleration_limits
    assert r.qdd_max.tolist() == [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
    assert not load_robot("ur5").has_acceleration_limits


# ---------------------------------------------------------------- families say what is missing


@pytest.mark.parametrize(
    ("family", "params", "words"),
    [
        ("redundancy", {"robot": "ur10", "task": "pose"}, ["no redundancy", "n = 6"]),
        (
            "min_time",
            {
                "robot": {
                    "name": "k",
                    "dh": [[1, 0, 0, 0]] * 6,
                    "q_limits": [[-1, 1]] * 6,
                    "qd_max": 1.0,
                },
                "waypoints": [[0.0] * 6, [0.5] * 6],
                "torque_scale": 1.0,
            },
            ["has no dynamics", "torque_scale"],
        ),
        (
            "min_time",
            {
                "robot": {"name": "k", "dh": [[1, 0, 0, 0]] * 6, "q_limits": [[-1, 1]] * 6},
                "waypoints": [[0.0] * 6, [0.5] * 6],
            },
            ["no velocity limit", "qd_max"],
        ),
        ("ik_tracking", {"robot": "ur10"}, ["path 'line' takes any robot"]),
        (
            "min_time",
            {"robot": "ur5", "waypoints": [[0.0] * 6, [0.0, 0.0, 4.0, 0.0, 0.0, 0.0]]},
            ["joint 3 (elbow_joint) = 4", "outside [-3.14159, 3.14159]"],
        ),
    ],
)
def test_a_family_says_what_the_robot_lacks(family, params, words):
    with pytest.raises(InputError) as e:
        get_family(family).resolve_params(params, "x")
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)


# ---------------------------------------------------------------- a TOML suite alone


SUITE = f"""
name = "my-robots"

[[robot]]
name = "my_ur10"
urdf = "arm.urdf"
base = "base_link"
tool = "tool0"
q_nominal = {UR10_Q0}

[[robot]]
name = "xarm"
example_robot_data = "xarm7"
q_nominal = {XARM_Q0}

[[instance]]
family = "min_time"
name = "ur10_move"
robot = "my_ur10"
waypoints = {UR10_PATH}
velocity_scale = 1.0
torque_scale = 1.0
gridpoints = 1000

[[instance]]
family = "ik_targets"
name = "ur10_targets"
robot = "my_ur10"
targets = 20
restarts = 10
time_budget = 60.0

[[instance]]
family = "ik_tracking"
name = "ur10_line"
robot = "my_ur10"
path = "line"
direction = [0.0, 1.0, 0.0]
duration = 1.0

[[instance]]
family = "redundancy"
name = "ur10_line"
robot = "my_ur10"
duration = 1.0

[[instance]]
family = "redundancy"
name = "xarm_pose"
robot = "xarm"
task = "pose"
duration = 1.0
displacement = [0.0, 0.15, 0.0]

[[instance]]
family = "ik_targets"
name = "xarm_targets"
robot = "xarm"
targets = 20
restarts = 10
time_budget = 60.0

[[case]]
family = "min_time"
instances = ["ur10_move"]
methods = ["toppra"]

[[case]]
family = "ik_targets"
instances = ["ur10_targets", "xarm_targets"]
methods = ["lm"]
backends = ["numpy"]

[[case]]
family = "ik_tracking"
instances = ["ur10_line"]
methods = ["dls"]

[[case]]
family = "redundancy"
instances = ["ur10_line", "xarm_pose"]
methods = ["gradient_projection"]
"""


@pytest.fixture(scope="module")
def suite_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("robots")
    shutil.copy(UR10, d / "arm.urdf")  # "one's own URDF": a file beside the suite
    (d / "suite.toml").write_text(SUITE)
    p = bench_run(
        "run", "--suite", "suite.toml", "--out", "out", "--run-id", "r", "--workers", "2",
        "--no-rerun", cwd=d, timeout=600,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    return d, d / "out" / "r"


def _rows(run: Path, family: str) -> list[dict]:
    with open(run / f"{family}.csv") as f:
        return list(csv.DictReader(f))


def test_user_robots_run_in_every_family_from_a_toml_suite(suite_run):
    _, run = suite_run
    got = {}
    for fam in ("min_time", "ik_targets", "ik_tracking", "redundancy"):
        for r in _rows(run, fam):
            got[(fam, r["instance"])] = r
            assert r["status"] == "ok", (fam, r["instance"], r["message"])
            assert r["success"] == "True", (fam, r["instance"], r["message"])
    assert set(got) == {
        ("min_time", "ur10_move"),
        ("ik_targets", "ur10_targets"),
        ("ik_targets", "xarm_targets"),
        ("ik_tracking", "ur10_line"),
        ("redundancy", "ur10_line"),
        ("redundancy", "xarm_pose"),
    }
    assert float(got[("ik_targets", "ur10_targets")]["success_rate"]) == 1.0


def test_the_run_folder_records_the_robot_definition(suite_run):
    d, run = suite_run
    fams = json.loads((run / "run.json").read_text())["families"]
    rb = fams["min_time"]["instances"]["ur10_move"]["robot"]
    assert rb["urdf"] == str((d / "arm.urdf").resolve())
    assert rb["sha256"] == hashlib.sha256(UR10.read_bytes()).hexdigest()
    assert (rb["base"], rb["tool"]) == ("base_link", "tool0") and rb["q_nominal"] == UR10_Q0
    assert fams["redundancy"]["instances"]["xarm_pose"]["robot"]["example_robot_data"] == "xarm7"


def _direct_toppra(urdf: Path, waypoints, gridpoints: int) -> float:
    """toppra's own API on the URDF's own limits (velocity and effort read from the XML,
    dynamics from pinocchio's parse of the whole file), the natural cubic spline through the
    waypoints on chord-length knots (scipy's, through toppra.SplineInterpolator)."""
    import toppra as ta
    import toppra.algorithm as algo
    from toppra import constraint

    lim = _xml_limits(urdf)
    v = np.array([float(lim[n].get("velocity")) for n in UR10_JOINTS])
    e = np.array([float(lim[n].get("effort")) for n in UR10_JOINTS])
    W = np.asarray(waypoints, float)
    seg = np.linalg.norm(np.diff(W, axis=0), axis=1)
    path = ta.SplineInterpolator(np.r_[0, np.cumsum(seg)] / seg.sum(), W, bc_type="natural")
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    assert list(model.names[1:]) == UR10_JOINTS

    def inv_dyn(q, qd, qdd):
        return pin.rnea(model, data, q, qd, qdd)

    cons = [
        constraint.JointVelocityConstraint(np.vstack([-v, v]).T),
        constraint.JointTorqueConstraint(
            inv_dyn, np.vstack([-e, e]).T, np.zeros(6), constraint.DiscretizationType.Interpolation
        ),
    ]
    alg = algo.TOPPRA(
        cons, path, gridpoints=np.linspace(0, 1, gridpoints), parametrizer="ParametrizeConstAccel"
    )
    return float(alg.compute_trajectory(0, 0).duration)


def test_min_time_on_a_urdf_robot_equals_toppra_called_directly(suite_run):
    """The suite's min_time toppra result on the user's URDF equals an independent TOPP-RA run
    on the same URDF limits within 0.1 % (the same grid; a 4000-point grid within 0.1 % too)."""
    d, run = suite_run
    (row,) = _rows(run, "min_time")
    ours = float(row["duration_s"])
    for n in (1000, 4000):
        ref = _direct_toppra(d / "arm.urdf", UR10_PATH, n)
        assert abs(ours - ref) <= 1e-3 * ref, (n, ours, ref)


# ---------------------------------------------------------------- issue 24 §2: default chain, start


def _movable_in_file(path: str) -> list[str]:
    """The movable joints of a URDF file, read with ElementTree."""
    return [
        j.get("name") for j in ET.parse(path).getroot().findall("joint") if j.get("type") != "fixed"
    ]


#: published arm joint counts (datasheets; TIAGo and PR2: the torso lift + 7; Baxter: 7 per
#: arm; SO-100/101: 5 + a gripper) and the link each default chain ends at
ARMS = [
    ("panda", 7, "panda_hand_tcp", "panda_finger_joint1"),
    ("z1", 6, "gripperStator", "jointGripper"),
    ("xarm7", 7, "link_eef", ""),
    ("kinova", 6, "j2s6s200_end_effector", ""),
    ("ur10", 6, "tool0", ""),
    ("ur3_robot", 6, "tool0", ""),
    ("so100", 5, "gripper", "gripper"),
    ("so101", 5, "gripper_frame_link", "gripper"),
    ("tiago_no_hand", 8, "wrist_ft_tool_link", ""),
    ("tiago", 8, "hand_tool_link", "hand_index_abd_joint"),
    ("pr2", 8, "l_gripper_tool_frame", "l_gripper_l_finger_joint"),
    ("baxter", 7, "right_gripper", "r_gripper_l_finger_joint"),
]


@pytest.mark.parametrize("name,n,tool,gripper", ARMS)
def test_the_default_chain_ends_at_the_arms_flange_or_tool(name, n, tool, gripper):
    """``robot = "NAME"`` is the arm up to its tool link, its gripper's joints held still, with
    the published number of joints (revolute, and TIAGo's / PR2's prismatic torso first)."""
    r = load_robot(name)
    assert (r.n, r.urdf.tool) == (n, tool), r.source
    assert r.joint_types[0] == ("P" if name in ("tiago_no_hand", "tiago", "pr2") else "R")
    if gripper:
        assert gripper in r.urdf.locked and gripper not in r.joint_names
    assert set(r.joint_names) | set(r.urdf.locked) == set(_movable_in_file(r.urdf.path))


def test_talos_left_arm_is_the_six_joints_its_file_has():
    """talos_left_arm.urdf starts at arm_left_1_link (the published 7-joint arm's joint 1 is not
    in the file): its chain is arm_left_2..7, the gripper held."""
    r = load_robot("talos_left_arm")
    arm = [j for j in _movable_in_file(r.urdf.path) if j.startswith("arm_left_")]
    assert list(r.joint_names) == arm == [f"arm_left_{i}_joint" for i in range(2, 8)]
    assert r.urdf.locked == ("gripper_left_joint",)


def test_the_example_robot_data_panda_is_the_catalog_panda():
    """The ERD panda's default chain (urdf_chain: fingers held, tool found by its name) has the
    catalog Panda's kinematics and dynamics (built by another path: urdf_model)."""
    from problems.robots.definitions import erd_robot

    mine, cat = erd_robot("panda"), load_robot("panda")
    assert mine is not cat and mine.joint_names == cat.joint_names
    for q, v, a in _states(cat, 10):
        assert np.abs(mine.fk(q) - cat.fk(q)).max() < 1e-12
        assert np.abs(mine.rnea(q, v, a) - cat.rnea(q, v, a)).max() < 1e-9


def test_name_words_split_names_as_written():
    from problems.robots.urdf import name_words

    assert name_words("jointGripper") == {"joint", "gripper"}
    assert name_words("wrist_3_link-tool0_fixed_joint") == {
        "wrist",
        "link",
        "tool",
        "fixed",
        "joint",
    }
    assert name_words("RightGripperYaw") == {"right", "gripper", "yaw"}
    assert "tcp" in name_words("TCP_frame") and "ee" not in name_words("knee_joint")


@pytest.mark.parametrize("name", ["ur10", "xarm7", "tiago_no_hand"])
def test_a_urdf_robots_start_is_well_conditioned_away_from_its_limits(name):
    """The searched start: at least 10 % of every range from the limits, better conditioned
    than 95 % of 200 fresh random configurations in that box (another seed than the search's),
    never the stretched-out middle of UR10's ranges (all zeros: c̃ = 0), the same every time."""
    from problems.robots.nominal import search_nominal

    r = load_robot(name)
    q = r.q_nominal
    span = r.q_max - r.q_min
    assert np.all(q >= r.q_min + 0.1 * span - 1e-12) and np.all(q <= r.q_max - 0.1 * span + 1e-12)
    rng = np.random.default_rng(2024)
    others = [_c_scaled(r, r.random_q(rng, 0.1)) for _ in range(200)]
    assert _c_scaled(r, q) >= np.quantile(others, 0.95), (
        _c_scaled(r, q),
        np.quantile(others, 0.95),
    )
    assert "seeded search" in r.q_nominal_source
    again = search_nominal(r.model, r.joint_types, r.planar)
    assert np.array_equal(again.q, q)
    if name == "ur10":
        mid = 0.5 * (r.q_min + r.q_max)
        assert _c_scaled(r, mid) < 1e-6 and _c_scaled(r, q) > 0.05


def test_a_q_nominal_in_the_robot_table_wins():
    r = load_robot({"name": "xarm_mine", "example_robot_data": "xarm7", "q_nominal": XARM_Q0})
    assert r.q_nominal.tolist() == XARM_Q0 and "table" in r.q_nominal_source


# ---------------------------------------------------------------- issue 28 §6: provenance


def test_a_robot_by_example_robot_data_name_is_recorded_with_its_file():
    """``robot = "xarm7"`` is recorded as its canonical definition: the file as installed
    (absolute), the package's version, the file's SHA-256, the chain's links."""
    from importlib.metadata import version

    p = get_family("ik_targets").resolve_params({"robot": "xarm7"}, "x")
    rb = p["robot"]
    path = ERD / "xarm_description" / "urdf" / "xarm7.urdf"
    assert rb["name"] == rb["example_robot_data"] == "xarm7"
    assert rb["file"] == str(path) and Path(rb["file"]).is_absolute()
    assert rb["version"] == version("example-robot-data")
    assert rb["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert (rb["base"], rb["tool"]) == ("world", "link_eef")
    assert get_family("ik_targets").resolve_params(p, "x") == p  # canonical: unchanged
    assert load_robot(rb) is load_robot("xarm7")
    assert get_family("ik_targets").resolve_params({"robot": "panda"}, "x")["robot"] == "panda"
    with pytest.raises(ValueError, match="has changed since this definition recorded it"):
        robot_definition({**rb, "sha256": "0" * 64})


def test_compare_matches_two_runs_of_the_same_example_robot_data_robot():
    """Two runs of ``robot = "xarm7"`` from two installs (other absolute paths) have the same
    definition; another file content (hash) is a changed definition."""
    from types import SimpleNamespace

    from bench.gate.compare import definition_changes

    rb = erd_definition_of("xarm7")
    elsewhere = {**rb, "file": "/elsewhere/xarm7.urdf"}
    run = lambda r: SimpleNamespace(instances={"ik_targets": {"x": {"robot": r, "targets": 5}}})
    assert definition_changes(run(rb), run(elsewhere)) == {}
    changed = definition_changes(run(rb), run({**rb, "sha256": "0" * 64}))
    assert list(changed) == [("ik_targets", "x")] and "robot" in changed[("ik_targets", "x")]


def erd_definition_of(name: str) -> dict:
    from problems.robots.definitions import erd_definition

    return erd_definition(name)


def test_list_robots_available_names_the_files_and_says_why_one_cannot_load(capsys):
    from bench.cli import _list_robots

    _list_robots(True)
    out = capsys.readouterr().out
    assert f"under {ERD}{os.sep}" in out
    rows = {ln.split()[0]: ln for ln in out.splitlines() if ln and not ln.startswith("#")}
    assert rows["xarm7"].rstrip().endswith(str(ERD / "xarm_description" / "urdf" / "xarm7.urdf"))
    assert " 7  world → link_eef " in rows["xarm7"]
    # ur3.urdf is an empty <robot> (xacro output without the macro's call): said, and where the UR3 is
    assert "defines no link" in rows["ur3"] and "'ur3_robot'" in rows["ur3"]
    assert "root link, found" not in out
    with pytest.raises(ValueError, match="defines no link.*'ur3_robot'"):
        load_robot("ur3")


@pytest.mark.parametrize("name", ["anymal_c_simple/anymal", "b1-z1"])
def test_a_urdf_whose_joint_and_link_share_a_name_loads(name):
    """pinocchio 4.1 cannot reduce such a model; the chain is still the file's: FK equals the
    full model's at the same joint angles, joint names are the file's, casadi builds it."""
    r = load_robot(name)
    full = pin.buildModelFromUrdf(erd_urdfs()[name].path)
    data = full.createData()
    assert set(r.joint_names) <= set(full.names)
    cols = [full.joints[full.getJointId(j)].idx_q for j in r.joint_names]
    tool = full.getFrameId(r.urdf.tool, pin.FrameType.BODY)
    fk = r.casadi_fk()
    for q, _, _ in _states(r, 10):
        qf = pin.neutral(full)
        qf[cols] = q
        pin.framesForwardKinematics(full, data, qf)
        base = data.oMf[full.getFrameId(r.urdf.base, pin.FrameType.BODY)]
        T = (base.inverse() * data.oMf[tool]).homogeneous
        assert np.abs(r.fk(q) - T).max() < 1e-12
        assert np.abs(np.array(fk(q)) - T).max() < 1e-12
