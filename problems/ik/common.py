"""Shared pieces of the IK families (ik_tracking, ik_targets): damping schedules, joint-limit
wrapping and the roboticstoolbox ETS of a model. The pose error, the fast FK + Jacobian path
and the damped-least-squares step are the kinematics kernel's (problems/kinematics.py).

Damping schedules:

* Wampler: constant λ (seed eq. 5.17 with k² = λ);
* Chan & Lawrence: λ = k·E with E = ½ eᵀe;
* Sugihara (2011): λ = E + k (k ≈ 0.001 l², l a typical link length);
* Chiaverini (1997): λ² = (1 − (σ_min/σ₀)²) λ²_max when σ_min < σ₀, else 0;
* Nakamura & Hanafusa (1986): λ = λ₀ (1 − w/w₀)² when w < w₀, else 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

LM_SCHEDULES = ("wampler", "chan", "sugihara")


def lm_schedule(schedule: str, k: float) -> Callable[[float], float]:
    """``E -> λ``: the damping of the LM step ``(JᵀJ + λ 1)⁻¹ Jᵀ e`` under one schedule, with
    E = ½ eᵀe (chosen once, so that the iteration pays no string comparison)."""
    if schedule == "wampler":
        return lambda E: k
    if schedule == "chan":
        return lambda E: k * E
    if schedule == "sugihara":
        return lambda E: E + k
    raise ValueError(f"unknown LM schedule '{schedule}'; accepted: {', '.join(LM_SCHEDULES)}")


def lm_damping(schedule: str, k: float, E: float) -> float:
    """Scalar damping λ of the LM step for one schedule (see :func:`lm_schedule`)."""
    return lm_schedule(schedule, k)(E)


def lm_coefficients(schedule: str, k: float) -> tuple[float, float]:
    """(a, b) with λ = a·E + b, the same schedules as :func:`lm_damping` (the compiled path's
    form: problems/ik/codegen.py)."""
    if schedule == "chan":
        return k, 0.0
    if schedule == "wampler":
        return 0.0, k
    if schedule == "sugihara":
        return 1.0, k
    raise ValueError(f"unknown LM schedule '{schedule}'; accepted: {', '.join(LM_SCHEDULES)}")


def chiaverini_damping(sigma_min: float, sigma0: float, lam_max: float) -> float:
    """Damping factor k (as in eq. 5.17, k² added to JᵀJ) from σ_min (Chiaverini 1997)."""
    if sigma_min >= sigma0:
        return 0.0
    return lam_max * math.sqrt(max(0.0, 1.0 - (sigma_min / sigma0) ** 2))


def nakamura_damping(w: float, w0: float, lam0: float) -> float:
    """Damping factor k from the manipulability w (Nakamura & Hanafusa 1986)."""
    if w >= w0:
        return 0.0
    return lam0 * (1.0 - w / w0) ** 2


def wrap_into_limits(
    q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, revolute: np.ndarray
) -> np.ndarray:
    """Shift each revolute joint by a multiple of 2π into [q_min, q_max] where one exists
    (the pose is unchanged); other joints are left as they are."""
    q = np.array(q, dtype=float)
    two_pi = 2.0 * math.pi
    for i in np.flatnonzero(revolute):
        if q[i] < q_min[i] or q[i] > q_max[i]:
            k = math.ceil((q_min[i] - q[i]) / two_pi)
            c = q[i] + k * two_pi
            if c <= q_max[i]:
                q[i] = c
    return q


def within(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.all(q >= q_min - tol) and np.all(q <= q_max + tol))


# --------------------------------------------------------------------- roboticstoolbox model


def rtb_ets(robot):
    """A roboticstoolbox ``ETS`` with exactly the kinematics of ``robot``'s pinocchio model:
    for each joint its fixed placement (``ET.SE3``) then the joint motion (``ET.Rx/Ry/Rz`` or
    ``ET.tx/ty/tz``, with the model's limits), then the tool frame's placement.  Works for DH
    and URDF models alike (the tests check ``fkine == fk`` to 1e-9)."""
    from roboticstoolbox import ET, ETS

    m = robot.model
    ets = []
    for i in range(1, m.njoints):
        j = m.joints[i]
        ql = [float(robot.q_min[i - 1]), float(robot.q_max[i - 1])]
        M = m.jointPlacements[i].homogeneous
        kind = j.shortname()
        axis_et = {
            "JointModelRX": ET.Rx,
            "JointModelRY": ET.Ry,
            "JointModelRZ": ET.Rz,
            "JointModelPX": ET.tx,
            "JointModelPY": ET.ty,
            "JointModelPZ": ET.tz,
        }.get(kind)
        if axis_et is not None:
            if not np.allclose(M, np.eye(4), atol=0.0):
                ets.append(ET.SE3(M))
            ets.append(axis_et(qlim=ql))
            continue
        if kind in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
            # the generic JointModel hides its axis: the concrete model has it
            a = np.asarray(j.extract().axis, float)  # rotate z onto the axis, move about z, back
            G = np.eye(4)
            G[:3, :3] = _rotation_z_to(a)
            ets.append(ET.SE3(M @ G))
            ets.append((ET.Rz if kind.startswith("JointModelRevolute") else ET.tz)(qlim=ql))
            ets.append(ET.SE3(np.linalg.inv(G)))
            continue
        raise ValueError(f"rtb_ets: joint type {kind} of robot {robot.name} is not supported.")
    fid = m.getFrameId("tool")
    ets.append(ET.SE3(m.frames[fid].placement.homogeneous))
    return ETS(ets)


def _rotation_z_to(a: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, a)
    s, c = np.linalg.norm(v), float(z @ a)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return pin.exp3(v / s * math.atan2(s, c))
