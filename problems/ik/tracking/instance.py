"""Instances of the ``ik_tracking`` family: parameters, the three path geometries, the built
instance and the trajectory every method returns, and the built-in instances.

Paths (parameter ``path``):

* ``shoulder`` (planar 3R, task (x, y, φ)): the wrist point (joint-3 axis) moves on the straight
  line y = ε, x ∈ [−L/2, L/2] at fixed φ, so it passes at distance ε from the base axis, where
  the folded arm (q₂ = π) is singular; the tool point moves on the parallel line.  With
  unit links, v = 0.25 m/s, Δt = 1 ms, G = 20 s⁻¹ this reproduces the published reference
  table (docs/references.md, "Damped least squares near a singularity"): J⁻¹ peak
  max|q̇ᵢ| ≈ v/ε, DLS λ = 0.05 bounded.
* ``wrist`` (Puma 560, 6-D pose): a line at fixed orientation through the pose of a
  configuration with q₅ = 0, horizontal and tangential to the base (so q₁ sweeps the forearm
  across the approach axis), offset ε vertically (ε = 0: through the singularity).
* ``boundary`` (UR5, 6-D pose): a line at fixed orientation ending at the pose of a stretched
  configuration (q₃ = 0), along the linear part of J's singular direction, extended ε past it.
* ``line`` (any robot with a full task: planar x, y, φ with n ≥ 3, else a 6-D pose with
  n ≥ 6): a line at fixed orientation from the tool pose at ``start_q`` (default the robot's
  q_nominal) along ``direction``, speed × duration long; it passes a singularity only if the
  user puts one on it (ε is not used).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bench.registry import Param
from problems.ik.common import lm_damping
from problems.kinematics import PLANAR_POSE, dls_step, fk_jacobian_function, pose_error
from problems.robots import Robot, load_robot

PATHS = {"shoulder": "planar3r_fold", "wrist": "puma560", "boundary": "ur5", "line": ""}

PARAMS = (
    Param("robot", "robot", "planar3r_fold", "robot: a name or a [[robot]] table (line path: any)"),
    Param(
        "path",
        "str",
        "shoulder",
        "path geometry: shoulder | wrist | boundary (for planar3r_fold, puma560, ur5) | line (any)",
        choices=tuple(PATHS),
    ),
    Param(
        "eps",
        "float",
        0.01,
        "distance from the singularity (m): wrist point to the base "
        "axis (shoulder), vertical offset (wrist), overshoot past the boundary (boundary)",
    ),
    Param("speed", "float", 0.25, "tool speed along the line (m/s)", min=1e-6),
    Param("dt", "float", 1e-3, "Euler time step (s)", min=1e-6, max=1.0),
    Param("duration", "float", 4.0, "duration (s); the line length is speed × duration", min=1e-6),
    Param("tol_pos", "float", 0.01, "success: max position error (m)", min=0.0),
    Param("tol_rot", "float", 0.01, "success: max orientation error (rad)", min=0.0),
    Param(
        "tol_limit",
        "float",
        1e-6,
        "success: the largest excess over a joint's position limit (rad, m) or speed limit "
        "(rad/s, m/s) that still meets the task, whatever the solver preset",
        min=0.0,
    ),
    Param("start_q", "list[float]", None, "line: start configuration (default the q_nominal)"),
    Param("direction", "list[float]", [1.0, 0.0, 0.0], "line: direction in the base frame"),
)


def validate(p: dict) -> None:
    """Each path is defined for one robot; the duration must hold at least one step."""
    if p["path"] not in PATHS:
        raise ValueError(f"unknown path '{p['path']}'; accepted: " + ", ".join(PATHS))
    r = load_robot(p["robot"])
    if p["path"] == "line":
        _check_line(p, r)
    elif r.name != PATHS[p["path"]] or isinstance(p["robot"], dict):
        raise ValueError(
            f"path '{p['path']}' is defined for robot {PATHS[p['path']]}, not {r.name} "
            "(path 'line' takes any robot)."
        )
    if p["duration"] < p["dt"]:
        raise ValueError("duration must be at least one time step dt.")


def _check_line(p: dict, r: Robot) -> None:
    need = 3 if r.planar else 6
    if r.n < need:
        raise ValueError(
            f"robot {r.name} has {r.n} joints; path 'line' tracks "
            f"{'x, y, φ' if r.planar else 'a 6-D pose'} and needs at least {need}"
        )
    d = p["direction"]
    if len(d) != 3 or np.linalg.norm(d) == 0.0 or (r.planar and abs(d[2]) > 0.0):
        raise ValueError(
            "direction must be 3 values, non-zero" + (", with z = 0 (planar)" if r.planar else "")
        )
    q = p["start_q"]
    if q is not None and len(q) != r.n:
        raise ValueError(f"start_q must have {r.n} values for robot {r.name}, got {len(q)}")
    if q is not None and not r.within_limits(q):
        raise ValueError(f"start_q: {r.limit_violation(q)} (robot {r.name})")


@dataclass
class IkTrackingInstance:
    """The sampled path (constant speed, fixed orientation), its start and the loop's gains."""

    robot: Robot
    rows: list[int]
    t: np.ndarray  # (T,)
    p: np.ndarray  # (T, 3) desired tool positions
    v: np.ndarray  # (T, 3)
    R: np.ndarray  # (3, 3) fixed desired orientation
    q0: np.ndarray
    dt: float
    tol_pos: float
    tol_rot: float

    @property
    def speed(self) -> float:
        """The tool's speed along the path (m/s)."""
        return float(np.linalg.norm(self.v[0]))

    @property
    def length_unit(self) -> float:
        """ℓ = 100 × tol_pos (m; 1 m at the built-in instances' 1 cm): the length the methods'
        damping parameters are given in (problems/ik/tracking/inverses.py)."""
        return 100.0 * self.tol_pos


@dataclass
class IkTrackingOutput:
    """What every method's ``solve`` returns: q and the applied q̇ at every sample."""

    q: np.ndarray  # (T, n) configuration at each sample
    qd: np.ndarray  # (T, n) joint velocity applied from each sample
    step_ns: np.ndarray  # (T,)
    finite: bool
    qp_solver_time_s: float = math.nan
    qp_call_time_s: float = math.nan
    qp_failures: int = 0


def _local_ik(robot: Robot, Td: np.ndarray, q: np.ndarray, rows) -> np.ndarray:
    """Build-time helper: LM (Chan, k = 0.1) from q to pose Td on the given rows."""
    fkj = fk_jacobian_function(robot.model)
    pd, Rd = Td[:3, 3], Td[:3, :3]
    for _ in range(200):
        T, J = fkj(q)
        e = pose_error(T, pd, Rd)[rows]
        if np.linalg.norm(e) < 1e-13:
            break
        q = q + dls_step(J[rows], e, lm_damping("chan", 0.1, 0.5 * e @ e))
    return q


def build(p: dict) -> IkTrackingInstance:
    """The path of ``p["path"]`` at constant speed and its start configuration (closed-form
    for the planar arm, a local LM solve for the spatial ones)."""
    r = load_robot(p["robot"])
    eps, v, dur, dt = p["eps"], p["speed"], p["duration"], p["dt"]
    L = v * dur
    t = np.arange(round(dur / dt) + 1) * dt
    s = v * t  # arc length, constant speed
    if p["path"] == "shoulder":
        phi = 0.0
        rows = list(PLANAR_POSE)
        w0 = np.array([-L / 2, eps, 0.0])
        d = np.array([1.0, 0.0, 0.0])
        off = np.array([math.cos(phi), math.sin(phi), 0.0])
        P = w0 + off + s[:, None] * d
        Rd = np.array(
            [
                [math.cos(phi), -math.sin(phi), 0],
                [math.sin(phi), math.cos(phi), 0],
                [0, 0, 1.0],
            ]
        )
        rw = math.hypot(w0[0], w0[1])  # closed-form 2R IK of the wrist point, elbow q2 > 0
        q2 = math.acos(max(-1.0, min(1.0, (rw * rw - 2.0) / 2.0)))
        q1 = math.atan2(w0[1], w0[0]) - math.atan2(math.sin(q2), 1.0 + math.cos(q2))
        q0 = np.array([q1, q2, phi - q1 - q2])
    elif p["path"] == "line":
        rows = list(PLANAR_POSE) if r.planar else list(range(6))
        q0 = r.q_nominal.copy() if p["start_q"] is None else np.asarray(p["start_q"], float)
        Ts = r.fk(q0)
        d = np.asarray(p["direction"], float) / np.linalg.norm(p["direction"])
        P = Ts[:3, 3] + s[:, None] * d
        Rd = Ts[:3, :3].copy()
    else:
        rows = list(range(6))
        fkj = fk_jacobian_function(r.model)
        if p["path"] == "wrist":
            qs = np.array([0.2, 0.6, -2.4, 0.5, 0.0, 0.3])
            Ts, _ = fkj(qs)
            ps = Ts[:3, 3].copy()
            d = np.cross([0.0, 0.0, 1.0], ps)
            d /= np.linalg.norm(d)
            P = ps + np.array([0, 0, eps]) + (s - L / 2)[:, None] * d
            seed = qs + np.array([0, 0, 0, 0, 0.3, 0])
        else:  # boundary
            qb = np.array([0.3, -1.0, 0.0, -1.2, 1.3, 0.4])
            Ts, J = fkj(qb)
            ps = Ts[:3, 3].copy()
            U = np.linalg.svd(J)[0]
            d = U[:3, -1] / np.linalg.norm(U[:3, -1])
            pin.forwardKinematics(r.model, r.data, qb)
            shoulder = r.data.oMi[2].translation
            if d @ (ps - shoulder) < 0:
                d = -d
            P = ps + (s - L + eps)[:, None] * d
            seed = qb + np.array([0, 0.3, -0.8, 0.5, 0, 0])
        Rd = Ts[:3, :3].copy()
        T0 = np.eye(4)
        T0[:3, :3], T0[:3, 3] = Rd, P[0]
        q0 = _local_ik(r, T0, seed, rows)
    V = np.broadcast_to(v * d, P.shape).copy()
    return IkTrackingInstance(r, rows, t, P, V, Rd, q0, dt, p["tol_pos"], p["tol_rot"])


INSTANCES = {
    "planar3r_shoulder_e0.1": {"eps": 0.1},
    "planar3r_shoulder_e0.01": {"eps": 0.01},
    "planar3r_shoulder_e0.001": {"eps": 0.001},
    "puma560_wrist": {"robot": "puma560", "path": "wrist", "eps": 0.0, "duration": 2.0},
    "ur5_boundary": {"robot": "ur5", "path": "boundary", "eps": 0.0, "duration": 1.6},
    # the same paths at a 5 ms step: the nightly's every-QP-backend sweep (slow backends take
    # tens of seconds on the 1 ms paths)
    "planar3r_shoulder_e0.01_dt5ms": {"eps": 0.01, "dt": 0.005},
    "puma560_wrist_dt5ms": {
        "robot": "puma560",
        "path": "wrist",
        "eps": 0.0,
        "duration": 2.0,
        "dt": 0.005,
    },
}
