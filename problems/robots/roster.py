"""The robots a generated set runs on (issue 24 §1): the catalog and every serial-chain arm
example-robot-data ships that the suite loads (arms with prismatic joints included), each by
the name ``robot = "NAME"`` takes, with its default chain (problems/robots/definitions.py).

Every other example-robot-data file is left out with its reason (:data:`LEFT_OUT`): a leg or
a humanoid's whole body on a floating base, a hand or a finger, a flying base, a file that
repeats a roster arm's chain, a pendulum without limits, or a file the suite cannot load as is
(the loader's own message). :func:`left_out` covers every file the installed package ships,
so a new file is listed as not yet reviewed, never silently dropped.

Which families a robot runs is for each family to say (its generator raises ValueError with
the reason; bench/generate.py); the roster only says which robots are asked.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from problems.robots.catalog import list_robots

#: example-robot-data arms on a fixed or wheeled base: the URDF's default chain, by the name
#: ``robot = "NAME"`` accepts (tiago_no_hand, tiago_pro and pr2 have a prismatic torso lift)
ERD_ARMS = (
    "ur3_robot",
    "ur10_robot",
    "kinova",
    "xarm7",
    "z1",
    "so100",
    "so101",
    "talos_left_arm",
    "tiago_no_hand",
    "tiago_pro",
    "pr2",
    "baxter",
    "TwoDofs",
)

_LEG = "a leg of a legged robot (base → foot): a floating base's limb, not an arm"
_HUMANOID = (
    "a humanoid's whole-body chain (pelvis or torso → hand) on a floating base; the arm alone "
    "is in the roster where example-robot-data ships it (talos_left_arm)"
)
_HAND = "a hand: its default chain is one finger"
_FLYING = "a flying base (a rotor, or an arm on a multicopter): the chain's base floats"

#: why each example-robot-data file not in :data:`ERD_ARMS` is left out (files the suite
#: cannot load are listed by :func:`left_out` with the loader's message)
LEFT_OUT: dict[str, str] = {
    **dict.fromkeys(
        (
            "a1",
            "anymal_b_simple/anymal",
            "anymal_c_simple/anymal",
            "b1",
            "bolt",
            "go1",
            "go2",
            "hyq_no_sensors",
            "laikago",
            "solo",
            "solo12",
            "quadruped",
            "alexander_v1.lowerBodyOnly",
        ),
        _LEG,
    ),
    **dict.fromkeys(
        (
            "alex_nub_hands",
            "alex_psyonic_hands",
            "alex_sake_hands",
            "g1_29dof_rev_1_0",
            "g1_29dof_with_hand_rev_1_0",
            "human",
            "icub",
            "icub_reduced",
            "romeo",
            "romeo_laas_small",
            "romeo_small",
            "simple_humanoid",
            "simple_humanoid_classical",
            "talos_full_v2",
            "talos_full_v2_box",
            "talos_reduced",
            "talos_reduced_box",
            "talos_reduced_corrected",
            "centauro",
        ),
        _HUMANOID,
    ),
    **dict.fromkeys(("allegro_left_hand", "allegro_right_hand"), _HAND),
    "finger_edu": "one finger of a three-finger platform, with placeholder limits in its URDF "
    "(1000 rad/s, 1000 N·m on every joint)",
    **dict.fromkeys(
        ("borinot_flying_arm_2", "hextilt_flying_arm_5", "iris", "iris_simple", "quadrotor_base"),
        _FLYING,
    ),
    "panda": 'the catalog\'s panda is built from this file (robot = "panda")',
    "panda_collision": "panda's chain with collision meshes only",
    "ur5_robot": 'the catalog\'s ur5 is built from this file (robot = "ur5")',
    "ur3": "ur3_robot's arm",
    "ur3_gripper": "ur3_robot's chain (world → wrist_3_link) with a gripper mounted",
    "ur5_gripper": "ur5's chain (world → wrist_3_link) with a gripper mounted",
    "ur3_joint_limited_robot": "ur3_robot's chain with narrower joint ranges",
    "ur5_joint_limited_robot": "ur5's chain with narrower joint ranges",
    "ur10_joint_limited_robot": "ur10_robot's chain with narrower joint ranges",
    "tiago": "tiago_no_hand's chain (base_footprint → torso → arm) with a hand mounted",
    "tiago_dual": "tiago_no_hand's chain (base_footprint → torso → right arm) with a second "
    "arm and hands mounted",
    "anymal-kinova": "kinova's arm on a quadruped (a floating base)",
    "b1-z1": "z1's arm on a quadruped (a floating base)",
    "double_pendulum": "a double pendulum (a control benchmark, not an arm)",
    "double_pendulum_simple": "a double pendulum (a control benchmark, not an arm)",
    "double_pendulum_continuous": "a double pendulum (a control benchmark, not an arm) without "
    "velocity or torque limits",
}


@dataclass(frozen=True)
class RosterRobot:
    """One robot of the roster: its name, where it comes from, its joints (R revolute,
    P prismatic, base to tool) and whether it has dynamics."""

    name: str
    source: str  # "catalog" | "example-robot-data"
    joints: str
    dynamics: bool

    @property
    def n(self) -> int:
        return len(self.joints)


#: catalog robots that are variants of a roster robot for one built-in instance, not arms of
#: their own (the generated suite would run every family on the same arm twice)
VARIANTS = {"planar3r_fold": "planar3r with ±2π ranges, for ik_tracking's shoulder path"}


def roster_names() -> tuple[str, ...]:
    """The roster's names, the catalog first (no robot is loaded); :data:`VARIANTS` left out."""
    catalog = [n for n in list_robots() if n not in VARIANTS]
    return tuple(catalog) + tuple(n for n in ERD_ARMS if n not in list_robots())


@cache
def roster() -> tuple[RosterRobot, ...]:
    """Every roster robot with its joints (each robot loaded once; an example-robot-data arm
    the installed package lacks or the suite cannot load is left out, :func:`left_out` says
    why)."""
    from problems.robots import load_robot
    from problems.robots.erd import erd_urdfs

    erd = erd_urdfs()
    out = []
    for name in roster_names():
        catalog = name in list_robots()
        if not catalog and name not in erd:
            continue
        r, _ = _try_load(load_robot, name)
        if r is not None:
            src = "catalog" if catalog else "example-robot-data"
            out.append(RosterRobot(name, src, "".join(r.joint_types), r.has_dynamics))
    return tuple(out)


def _try_load(load, name: str):
    """(the robot, "") or (None, the loader's message in one line); pinocchio's warnings on
    stderr are silenced while it loads."""
    import os
    import sys

    sys.stderr.flush()
    keep = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            return load(name), ""
    except ValueError as e:
        from problems.robots.urdf import erd_robots_dir

        return None, " ".join(str(e).replace(erd_robots_dir() + os.sep, "").split())
    finally:
        os.dup2(keep, 2)
        os.close(keep)


def left_out() -> dict[str, str]:
    """Every example-robot-data file the installed package ships that is not in the roster,
    with the reason: :data:`LEFT_OUT`'s, and the loader's message where the suite cannot load
    it; a file neither lists is "not yet reviewed"."""
    from problems.robots.definitions import erd_robot
    from problems.robots.erd import erd_urdfs

    out: dict[str, str] = {}
    for name in sorted({e.name for e in erd_urdfs().values()}, key=str.lower):
        _, err = _try_load(erd_robot, name)
        if name in ERD_ARMS:
            if err:
                out[name] = f"an arm the suite cannot load as is: {err}"
            continue
        why = LEFT_OUT.get(name, "not yet reviewed (a file this roster does not know)")
        out[name] = f"{why}; the suite cannot load it as is: {err}" if err else why
    return out
