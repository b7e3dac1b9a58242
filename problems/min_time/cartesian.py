"""Cartesian paths of the ``min_time`` family: a line or circle at the start's fixed tool
orientation, mapped to joint-space waypoints by damped least-squares CLIK (seed §5.6.1) from
``start_q``, each sample converged to IK_TOL; the natural spline then goes through them."""

from __future__ import annotations

import numpy as np

from problems.kinematics import clik_path, task_rows
from problems.paths import circle, in_plane_axis, line
from problems.robots import Robot, load_robot

IK_TOL = 1e-10  # position (m) and orientation (rad) residual of every IK sample
IK_DAMPING = 1e-4  # λ of the damped least-squares step
IK_ITERS = 50  # Newton/DLS iterations per sample at most
CARTESIAN_ONLY = ("start_q", "displacement", "radius", "normal")


def _ik_rows(robot: Robot) -> tuple[int, ...]:
    """The task rows of a path at fixed orientation: x, y (and φ) for planar arms, the pose."""
    if robot.planar:
        return task_rows("planar_position" if robot.n < 3 else "planar_pose", True)
    if robot.n < 6:
        raise ValueError(
            f"robot {robot.name} has {robot.n} joints, too few for a Cartesian "
            "path at fixed orientation"
        )
    return task_rows("pose", False)


def cartesian_poses(robot: Robot, p: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q_start, positions (K, 3), R0) of the Cartesian path of instance parameters ``p``."""
    q0 = robot.q_nominal.copy() if p.get("start_q") is None else np.asarray(p["start_q"], float)
    if q0.shape != (robot.n,):
        raise ValueError(
            f"'start_q' must be {robot.n} joint values for robot {robot.name}, got {len(q0)}"
        )
    if not robot.within_limits(q0):
        raise ValueError(f"'start_q' is outside robot {robot.name}'s joint limits")
    T0 = robot.fk(q0)
    p0, R0 = T0[:3, 3].copy(), T0[:3, :3].copy()
    K = int(p.get("ik_points") or 60)
    dt = 1.0 / (K - 1)
    if p["cartesian"] == "line":
        if p.get("radius") is not None or p.get("normal") is not None:
            raise ValueError("'radius' and 'normal' are for cartesian = 'circle', not 'line'")
        d = p.get("displacement")
        if d is None or len(d) != 3 or np.linalg.norm(d) <= 1e-9:
            raise ValueError("cartesian = 'line' needs 'displacement', 3 values (m) not all zero")
        P = line(p0, p0 + np.asarray(d, float), 1.0, dt, R0).p
    else:
        if p.get("displacement") is not None:
            raise ValueError("'displacement' is for cartesian = 'line', not 'circle'")
        r, nrm = p.get("radius"), p.get("normal")
        if r is None or r <= 0 or nrm is None or len(nrm) != 3 or np.linalg.norm(nrm) <= 1e-9:
            raise ValueError(
                "cartesian = 'circle' needs 'radius' > 0 (m) and 'normal', 3 values not all zero"
            )
        nv = np.asarray(nrm, float) / np.linalg.norm(nrm)
        u = in_plane_axis(nv)
        P = circle(p0 - r * u, r, nv, 1.0, dt, 0.0, 1.0, R0).p  # starts (and ends) at p0
    return q0, P, R0


def clik_waypoints(robot: Robot, q0: np.ndarray, P: np.ndarray, R0: np.ndarray) -> np.ndarray:
    """Joint samples (K, n) whose tool poses are (P_k, R0): the kernel's damped least-squares
    CLIK (:func:`problems.kinematics.clik_path`, seed §5.6.1) from q0, each sample converged to
    IK_TOL within IK_ITERS checks; ValueError if a sample does not converge or leaves the joint
    limits (whichever comes first along the path)."""
    R = np.repeat(np.asarray(R0, float)[None, :, :], len(P), axis=0)
    path = clik_path(robot.model, _ik_rows(robot), P, R, q0, IK_TOL, IK_ITERS - 1, IK_DAMPING)
    reached = len(P) if path.failed_at is None else path.failed_at
    for k in range(reached):
        if not robot.within_limits(path.q[k]):
            raise ValueError(
                f"IK of the Cartesian path leaves robot {robot.name}'s joint "
                f"limits at sample {k} of {len(P)}"
            )
    if path.failed_at is not None:
        raise ValueError(
            f"IK of the Cartesian path failed at sample {reached} of {len(P)} "
            f"(residual {path.residual[reached]:.2g} after {IK_ITERS} iterations; "
            "the path leaves the workspace or crosses a singularity)"
        )
    return path.q


def joint_waypoints(p: dict, robot: Robot | None = None) -> np.ndarray:
    """The spline's joint-space waypoints: ``waypoints`` as given, or the CLIK samples of the
    Cartesian path."""
    robot = robot or load_robot(p["robot"])
    if not p.get("cartesian"):
        return np.asarray(p["waypoints"], float)
    return clik_waypoints(robot, *cartesian_poses(robot, p))
