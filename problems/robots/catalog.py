"""The robot catalog: ``list_robots()`` names the built-in models, ``load_catalog_robot(name)``
returns a cached :class:`~problems.robots.robot.Robot` (``problems.robots.load_robot`` also
takes example-robot-data names and user definitions: :mod:`problems.robots.definitions`).

Every model is a pinocchio Model, built either from a standard-DH table
(:mod:`problems.robots.dh`, seed §2.2.1) or from a URDF shipped by ``example-robot-data``
(:mod:`problems.robots.urdf`; found on disk, nothing is downloaded).  The casadi functions
of :mod:`problems.robots.symbolic` are generated from the same Model, so one source of model
data feeds both engines.  Where each parameter and limit comes from is in the robot's
``source`` and ``limits_source`` (docs/references.md, "Robot parameters").
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from functools import cache

from problems.robots.dh import DHRow, DHTable, dh_to_model
from problems.robots.robot import Robot
from problems.robots.urdf import UrdfSource, erd_robots_dir, joint_types_of, urdf_model

__all__ = ["PANDA_QDD_MAX", "list_robots", "load_catalog_robot"]

DEG = math.pi / 180.0
INCH = 0.0254
#: Franka Emika's published joint acceleration limits of the Panda (rad/s², joints 1–7)
PANDA_QDD_MAX = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)


# ====================================================================== DH robots


#: where a catalog robot's q_nominal comes from (checked well-conditioned: tests/test_robots.py)
CATALOG_START = (
    "the catalog's documented start (problems/robots/catalog.py), well-conditioned: c̃ at least "
    "a quarter of the best the search of problems/robots/nominal.py finds"
)


def _dh_robot(name, table: DHTable, *, tool=None, **kw) -> Robot:
    model = dh_to_model(table, name, tool=tool)
    return Robot(
        name, model, joint_types=table.joint_types, dh=table, q_nominal_source=CATALOG_START, **kw
    )


def _rod_rows(n: int, a: float = 1.0, m: float = 1.0, radius: float = 0.02) -> tuple[DHRow, ...]:
    """Uniform rods: COM at the midpoint (−a/2 along x_i of DH frame i, at the distal end),
    I_zz = I_yy = m a²/12, I_xx = m r²/2 (thin cylinder, radius 2 cm) so I is physical."""
    I = (m * radius**2 / 2.0, m * a**2 / 12.0, m * a**2 / 12.0, 0.0, 0.0, 0.0)
    return tuple(DHRow(a=a, m=m, r=(-a / 2.0, 0.0, 0.0), I=I) for _ in range(n))


_PLANAR_LIMITS = (
    "chosen by the suite: q ∈ [−2.8, 2.8] rad (±160°, so the links never fold onto each "
    "other), |q̇| ≤ 2 rad/s; torques {tau} N·m, each ≥ 1.5× the largest static gravity "
    "torque of that joint (rods of 1 kg, g = 9.81 along −y)."
)


def _planar2r() -> Robot:
    table = DHTable(
        rows=_rod_rows(2),
        q_min=(-2.8,) * 2, q_max=(2.8,) * 2, qd_max=(2.0,) * 2, tau_max=(30.0, 30.0),
        gravity=(0.0, -9.81, 0.0),
    )  # fmt: skip
    return _dh_robot(
        "planar2r", table,
        q_nominal=(0.5, 1.2), has_dynamics=True, planar=True,
        source="seed §2.3.4 planar 2R (a = 1 m), uniform-rod dynamics (docs/references.md#robots)",
        limits_source=_PLANAR_LIMITS.format(tau="[30, 30]"),
        description="Planar 2R arm in the vertical x–y plane; gravity (0, −9.81, 0).",
    )  # fmt: skip


def _planar3r() -> Robot:
    table = DHTable(
        rows=_rod_rows(3),
        q_min=(-2.8,) * 3, q_max=(2.8,) * 3, qd_max=(2.0,) * 3, tau_max=(80.0, 40.0, 15.0),
        gravity=(0.0, -9.81, 0.0),
    )  # fmt: skip
    return _dh_robot(
        "planar3r", table,
        q_nominal=(0.3, 0.9, 0.9), has_dynamics=True, planar=True,
        source="seed §2.3.4 planar 3R (a = 1 m), uniform-rod dynamics (docs/references.md#robots)",
        limits_source=_PLANAR_LIMITS.format(tau="[80, 40, 15] (static max 44.1, 19.6, 4.9)"),
        description="Planar 3R arm in the vertical x–y plane; gravity (0, −9.81, 0).",
    )  # fmt: skip


def _planar3r_fold() -> Robot:
    """The planar 3R with joint ranges of ±2π: the seed's tracking example where the wrist
    passes over the shoulder (ik_tracking's ``shoulder`` path) folds joint 2 to π and takes
    joint 3 to −4.7 rad, outside planar3r's ±2.8 (chosen so its links never fold)."""
    two_pi = 2.0 * math.pi
    table = DHTable(
        rows=_rod_rows(3),
        q_min=(-two_pi,) * 3, q_max=(two_pi,) * 3, qd_max=(2.0,) * 3, tau_max=(80.0, 40.0, 15.0),
        gravity=(0.0, -9.81, 0.0),
    )  # fmt: skip
    return _dh_robot(
        "planar3r_fold", table,
        q_nominal=(0.3, 0.9, 0.9), has_dynamics=True, planar=True,
        source="seed §2.3.4 planar 3R (a = 1 m), uniform-rod dynamics (docs/references.md#robots)",
        limits_source=(
            "chosen by the suite: q ∈ [−2π, 2π] rad (one turn each way, so that the links may "
            "fold onto each other over the shoulder), |q̇| ≤ 2 rad/s; torques as planar3r's"
        ),
        description="planar3r with ±2π joint ranges (ik_tracking's shoulder path folds it).",
    )  # fmt: skip


def _puma560() -> Robot:
    """Puma 560, standard DH, kinematics + dynamics of Corke & Armstrong-Hélouvry (1994),
    exactly as roboticstoolbox-python 1.5.0 ``models.DH.Puma560`` (so it can be
    cross-checked): d1 = 26.45 in = 0.67183 m (the pedestal; rtb-python includes it, the
    MATLAB RTB uses d1 = 0 — it only shifts the pose by Tz(d1), J and τ are unchanged).
    Link 1 has m = 0 and I = (0, 0.35, 0) (Armstrong: only the inertia about the joint-1
    axis is identifiable); pinocchio accepts the zero mass.  Motor inertia (Jm G²),
    viscous and Coulomb friction are *not* in the rigid-body model."""
    pi = math.pi
    rows = (
        DHRow(d=26.45 * INCH, a=0.0, alpha=pi / 2, m=0.0, r=(0, 0, 0), I=(0, 0.35, 0, 0, 0, 0)),
        DHRow(d=0.0, a=0.4318, alpha=0.0, m=17.4, r=(-0.3638, 0.006, 0.2275),
              I=(0.13, 0.524, 0.539, 0, 0, 0)),
        DHRow(d=0.15005, a=0.0203, alpha=-pi / 2, m=4.8, r=(-0.0203, -0.0141, 0.070),
              I=(0.066, 0.086, 0.0125, 0, 0, 0)),
        DHRow(d=0.4318, a=0.0, alpha=pi / 2, m=0.82, r=(0, 0.019, 0),
              I=(1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0)),
        DHRow(d=0.0, a=0.0, alpha=-pi / 2, m=0.34, r=(0, 0, 0), I=(0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0)),
        DHRow(d=0.0, a=0.0, alpha=0.0, m=0.09, r=(0, 0, 0.032),
              I=(0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0)),
    )  # fmt: skip
    lim = ((-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266))
    table = DHTable(
        rows=rows,
        q_min=tuple(lo * DEG for lo, _ in lim),
        q_max=tuple(hi * DEG for _, hi in lim),
        qd_max=(2.0, 2.0, 2.0, 4.0, 4.0, 4.0),
        tau_max=(97.6, 186.4, 89.4, 24.2, 20.1, 21.3),
    )
    return _dh_robot(
        "puma560", table,
        q_nominal=(0.0, pi / 4, -pi, 0.0, pi / 4, 0.0), has_dynamics=True, planar=False,
        source="standard DH + dynamics: Corke & Armstrong-Hélouvry ICRA 1994, as in "
               "roboticstoolbox-python 1.5.0 models.DH.Puma560 (d1 = 0.6718 m pedestal)",
        limits_source=(
            "q: roboticstoolbox-python 1.5.0 qlim [−160,160], [−45,225], [−225,45], "
            "[−110,170], [−100,100], [−266,266] deg; τ: the often-quoted peak joint torques "
            "[97.6, 186.4, 89.4, 24.2, 20.1, 21.3] N·m (unconfirmed; they exceed the model's "
            "static gravity load); q̇: no published source found — suite assumption 2 rad/s "
            "(joints 1–3) and 4 rad/s (wrist 4–6) (docs/references.md#robots)."
        ),
        description="Unimation Puma 560, 6R with spherical wrist.",
    )  # fmt: skip


def _stanford() -> Robot:
    """Stanford arm (AIM-177), standard DH with prismatic joint 3; kinematics only
    (the Paul 1981 inertials have implausible COM values: docs/references.md#robots)."""
    pi = math.pi
    rows = (
        DHRow(d=0.412, alpha=-pi / 2),
        DHRow(d=0.154, alpha=pi / 2),
        DHRow(theta=-pi / 2, a=0.0203, alpha=0.0, joint="P"),
        DHRow(alpha=-pi / 2),
        DHRow(alpha=pi / 2),
        DHRow(alpha=0.0),
    )
    table = DHTable(
        rows=rows,
        q_min=(-170 * DEG, -170 * DEG, 12 * INCH, -170 * DEG, -90 * DEG, -170 * DEG),
        q_max=(170 * DEG, 170 * DEG, 50 * INCH, 170 * DEG, 90 * DEG, 170 * DEG),
        qd_max=(1.0, 1.0, 0.5, 2.0, 2.0, 2.0),
        tau_max=(math.inf,) * 6,
    )
    return _dh_robot(
        "stanford", table,
        q_nominal=(0.0, 0.8, 0.6, 0.0, 0.6, 0.0), has_dynamics=False, planar=False,
        source="standard DH, Stanford AIM-177 as in roboticstoolbox-python models.DH.Stanford "
               "(docs/references.md#robots); kinematics only",
        limits_source=(
            "q: roboticstoolbox-python DH.Stanford qlim (±170°, ±170°, 12–50 in, ±170°, ±90°, "
            "±170°); q̇: suite assumption 1, 1 rad/s, 0.5 m/s, 2, 2, 2 rad/s; τ: none (inf), "
            "kinematics-only model."
        ),
        description="Stanford arm, RRPRRR, spherical wrist.",
    )  # fmt: skip


def _iiwa14() -> Robot:
    """KUKA LBR iiwa 14 R820, standard DH (all a = 0; d = 0.36, 0.42, 0.40, 0.126),
    kinematics only.  The α signs are chosen so each DH axis equals the URDF axis
    (rtb-data ``lbr_iiwa_14_r820.urdf``: z, y, z, −y, z, y, z); at q = 0 the arm is straight
    up.  The URDF has ±0.436 mm x offsets at joints 2 and 4 that the DH table ignores."""
    pi = math.pi
    d = (0.36, 0.0, 0.42, 0.0, 0.40, 0.0, 0.126)
    alpha = (-pi / 2, pi / 2, pi / 2, -pi / 2, -pi / 2, pi / 2, 0.0)
    lim = (170, 120, 170, 120, 170, 120, 175)
    vel = (85, 85, 100, 75, 130, 135, 135)
    table = DHTable(
        rows=tuple(DHRow(d=di, alpha=ai) for di, ai in zip(d, alpha)),
        q_min=tuple(-v * DEG for v in lim),
        q_max=tuple(v * DEG for v in lim),
        qd_max=tuple(v * DEG for v in vel),
        tau_max=(320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0),
    )
    return _dh_robot(
        "iiwa14", table,
        q_nominal=(0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0), has_dynamics=False, planar=False,
        source="standard DH from the RTB kuka_lbr_iiwa xacro origins "
               "(docs/references.md#robots); kinematics only",
        limits_source=(
            "q: ±170, ±120, ±170, ±120, ±170, ±120, ±175 deg; q̇: 85, 85, 100, 75, 130, 135, "
            "135 deg/s (KUKA spec; same as the rtb-data URDF); τ: 320, 320, 176, 176, 110, "
            "40, 40 N·m (Drake README citing the KUKA brochure) (docs/references.md#robots)."
        ),
        description="KUKA LBR iiwa 14 R820, 7R redundant.",
    )  # fmt: skip


# ====================================================================== URDF robots


def _panda() -> Robot:
    path = os.path.join(erd_robots_dir(), "panda_description", "urdf", "panda.urdf")
    lock = ("panda_finger_joint1", "panda_finger_joint2")
    model = urdf_model(path, "panda", "panda_hand_tcp", lock)
    return Robot(
        "panda", model,
        joint_types=joint_types_of(model),
        q_nominal=(0.0, -0.3, 0.0, -2.2, 0.0, 2.0, math.pi / 4), has_dynamics=True, planar=False,
        source="example-robot-data 6.0.0 panda_description/urdf/panda.urdf (fingers locked "
               "at 0, hand+finger inertia merged into link 7); tool = panda_hand_tcp",
        limits_source=(
            "all from the URDF (docs/references.md#robots): q [−2.8973, 2.8973], "
            "[−1.7628, 1.7628], "
            "[−2.8973, 2.8973], [−3.0718, −0.0698], [−2.8973, 2.8973], [−0.0175, 3.7525], "
            "[−2.8973, 2.8973] rad; q̇ 2.175 (1–4), 2.61 (5–7) rad/s; τ 87 (1–4), 12 (5–7) N·m; "
            "q̈ 15, 7.5, 10, 12.5, 15, 20, 20 rad/s² (Franka's published joint acceleration "
            "limits, not in the URDF)."
        ),
        qdd_max=PANDA_QDD_MAX,
        q_nominal_source=CATALOG_START,
        urdf=UrdfSource(path, "panda_link0", "panda_hand_tcp", lock, (0.0, 0.0)),
        description="Franka Emika Panda, 7R redundant; flange = panda_link7 frame, tool = "
                    "hand TCP (Tz(0.107) Rz(−π/4) Tz(0.1034)).",
    )  # fmt: skip


def _ur5() -> Robot:
    path = os.path.join(erd_robots_dir(), "ur_description", "urdf", "ur5_robot.urdf")
    model = urdf_model(path, "ur5", "tool0")
    pi = math.pi
    return Robot(
        "ur5", model,
        joint_types=joint_types_of(model),
        q_nominal=(0.0, -pi / 2, pi / 2, -pi / 2, -pi / 2, 0.0), has_dynamics=True,
        planar=False,
        source="example-robot-data 6.0.0 ur_description/urdf/ur5_robot.urdf; base = base_link, "
               "tool = tool0",
        limits_source=(
            "all from the URDF (docs/references.md#robots): q ±2π (elbow ±π) rad; "
            "q̇ 3.15 (1–3), 3.2 (4–6) rad/s; τ 150 (1–3), 28 (4–6) N·m."
        ),
        q_nominal_source=CATALOG_START,
        urdf=UrdfSource(path, "base_link", "tool0"),  # world → base_link is the identity
        description="Universal Robots UR5, 6R; flange = wrist_3_link frame, tool = tool0.",
    )  # fmt: skip


_BUILDERS: dict[str, Callable[[], Robot]] = {
    "planar2r": _planar2r,
    "planar3r": _planar3r,
    "planar3r_fold": _planar3r_fold,
    "puma560": _puma560,
    "stanford": _stanford,
    "iiwa14": _iiwa14,
    "panda": _panda,
    "ur5": _ur5,
}


def _builders() -> dict[str, Callable[[], Robot]]:
    """The built-in robots, then those of installed plugins (``trajbench.robots``) that load
    and do not reuse a built-in name (problems/robots/plugins.py)."""
    from problems.robots.plugins import robot_builders

    extra = {n: p.obj for n, p in robot_builders().items() if p.available and n not in _BUILDERS}
    return {**_BUILDERS, **extra}


def list_robots() -> list[str]:
    """Names accepted by :func:`load_catalog_robot` (built-in, then plugin robots)."""
    return list(_builders())


@cache
def _load(name: str) -> Robot:
    return _builders()[name]()


def load_catalog_robot(name: str) -> Robot:
    """The cached built-in or plugin :class:`Robot` called ``name`` (one object per process)."""
    names = list_robots()
    if name not in names:
        raise ValueError(f"Unknown robot {name!r}; available: {', '.join(names)}.")
    return _load(name)
