"""The generator of held-out ``min_time`` instances (issue 24 §1): a joint-space path through
2–5 waypoints inside the joint limits, under every limit the robot has — its velocity limits,
its published acceleration limits, its torque limits where it has dynamics (scale 1, written
out) — and no jerk limit (no robot publishes one).

The first waypoint is uniform in the joint box shrunk by 15 % of each range at both ends; each
next one moves every joint by up to 30 % of its range (at most 1.2 rad or 0.3 range for a
prismatic joint), kept inside the same box. With a torque limit the path is kept only where
gravity alone needs at most 90 % of it on every joint along the whole path (else the end
points could not be held at rest, or the path could be infeasible at low speed): each
waypoint is drawn again until gravity needs at most that much there, and a path whose spline
does not keep to it is drawn again."""

from __future__ import annotations

import numpy as np

from problems.min_time.instance import PARAMS, robot_acceleration_limit
from problems.min_time.trajectory import NaturalSpline
from problems.robots import Robot, load_robot

MARGIN = 0.15  # share of each joint range kept clear of the limits at the waypoints
STEP = 0.3  # largest move of a joint between waypoints, as a share of its range
STEP_RAD = 1.2  # ... and at most this (rad) for a revolute joint
GRAVITY_SHARE = 0.9  # gravity may need at most this share of the torque limit on the path
DRAWS = 50


def _waypoints(r: Robot, rng: np.random.Generator, tau: bool) -> np.ndarray | None:
    """2–5 waypoints (module docstring); with a torque limit each one is drawn again (up to
    DRAWS times) until gravity needs at most GRAVITY_SHARE of the limit there; None when one
    never does."""
    span = r.q_max - r.q_min
    lo, hi = r.q_min + MARGIN * span, r.q_max - MARGIN * span
    step = STEP * span
    rev = np.array([t == "R" for t in r.joint_types])
    step[rev] = np.minimum(step[rev], STEP_RAD)
    count = int(rng.integers(2, 6))  # 2–5 waypoints
    W: list[np.ndarray] = []
    while len(W) < count:
        for _ in range(DRAWS):
            w = (
                rng.uniform(lo, hi)
                if not W
                else np.clip(W[-1] + rng.uniform(-1, 1, r.n) * step, lo, hi)
            )
            if not tau or _gravity_ok(r, w[None, :]):
                break
        else:
            return None
        W.append(w)
    return np.array(W)


def _gravity_ok(r: Robot, Q: np.ndarray) -> bool:
    """Gravity alone needs at most GRAVITY_SHARE of the torque limit at every q of Q."""
    return bool(all(np.all(np.abs(r.gravity(q)) <= GRAVITY_SHARE * r.tau_max) for q in Q))


def _path_ok(r: Robot, W: np.ndarray, tau: bool) -> bool:
    """Consecutive waypoints differ, and with a torque limit gravity stays within
    GRAVITY_SHARE of it along the spline through them."""
    if not np.all(np.linalg.norm(np.diff(W, axis=0), axis=1) > 0):
        return False
    return not tau or _gravity_ok(r, NaturalSpline.through(W)(np.linspace(0.0, 1.0, 101)))


def generate(rng: np.random.Generator, robot: str | dict) -> dict:
    """One multi-waypoint path on ``robot`` under its own limits (module docstring), every
    family parameter written out. ValueError when the robot has no velocity, acceleration or
    torque limit to apply."""
    r = load_robot(robot)
    vel = r.has_velocity_limits
    acc = robot_acceleration_limit(r) is not None
    tau = r.has_dynamics and r.has_torque_limits
    if not (vel or acc or tau):
        raise ValueError("no velocity, acceleration or torque limit on every joint to apply")
    for _ in range(DRAWS):
        W = _waypoints(r, rng, tau)
        if W is not None and _path_ok(r, W, tau):
            break
    else:
        raise ValueError(
            f"gravity needs more than {GRAVITY_SHARE:.0%} of the torque limit somewhere on "
            f"each of {DRAWS} paths drawn"
        )
    p = {prm.name: prm.default for prm in PARAMS}
    p.update(
        robot=robot,
        waypoints=[[float(x) for x in w] for w in W],
        velocity_scale=1.0 if vel else 0.0,
        acceleration_scale=1.0 if acc else 0.0,
        torque_scale=1.0 if tau else 0.0,
    )
    return p
