"""The seeded generator of ``redundancy`` instances (issue 24): held-out tasks on any robot
that can run the family, drawn from a numpy Generator, every parameter explicit.

One draw (:func:`generate`):

* the task: position, or pose where the robot keeps redundancy for it (n > 6; a planar arm:
  position only when n = 3);
* the start q₀: the robot's own default start (``q_nominal``) with probability
  P_NOMINAL when it is inside the limits and well conditioned — a symmetric default start
  is where a greedy method is trapped (issue 24) — else a well-conditioned random
  configuration: START_CANDIDATES uniform draws inside the limits, each range shrunk by
  START_MARGIN at both ends (and to ±π about its middle for a joint that turns further),
  one of the better-conditioned half picked at random (inverse condition number of the task
  Jacobian, the orientation rows scaled by the robot's reach so that m and rad compare);
* the path: a line of random direction (the x–y plane on a planar arm) and length, or a
  circle of random plane and radius (both a share of the reach), from fk(q₀); on a pose
  task a line also turns the tool by a random rotation (``rotation``);
* the timing: a 3-4-5 or constant-speed law, a duration and a control period;
* the tolerances and limits: the family's defaults.

A draw is kept only when a limit-aware closed-loop IK follows the path from q₀ inside the
joint limits with joint speeds inside SPEED_SHARE of the limits (:func:`path_ik`: a path the
arm cannot follow inside its limits, or fast enough, measures nothing) and the family's own
``validate`` accepts it (its reachability test included); otherwise the draw is repeated, up
to ATTEMPTS times. ValueError when the robot cannot run the family.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from problems.kinematics import fk_jacobian_function, pose_error, task_rows
from problems.redundancy.instance import PARAMS, sample_path, validate
from problems.redundancy.laws import gradient_projection_velocity
from problems.robots import Robot, load_robot

#: probability of the robot's own default start (when it is admissible)
P_NOMINAL = 0.25
START_CANDIDATES = 64
START_MARGIN = 0.1
#: a start is well conditioned when its inverse condition number is ≥ this
MIN_INV_COND = 0.05
#: line length and circle radius as shares of the robot's reach
LINE_LENGTH = (0.1, 0.4)
CIRCLE_RADIUS = (0.05, 0.15)
#: pose lines: the tool's rotation over the path (rad)
ROTATION = (0.0, 0.6)
DURATION = (3.0, 6.0)
DT = (0.002, 0.005, 0.01)
#: the IK of the path (REACH_SAMPLES samples) must stay within this share of q̇max
SPEED_SHARE = 0.7
REACH_SAMPLES = 200
#: path_ik's null-space pull towards the middle of the ranges, per sample
PULL = 0.05
ATTEMPTS = 50

_DEFAULTS = {p.name: p.default for p in PARAMS}


def _unit(rng: np.random.Generator, planar: bool) -> np.ndarray:
    v = rng.normal(size=3)
    if planar:
        v[2] = 0.0
    return v / np.linalg.norm(v)


def _box(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Where starts are drawn: each joint range shrunk by START_MARGIN at both ends, a
    revolute range wider than 2π first narrowed to ±π about its middle."""
    lo, hi = robot.q_min.astype(float).copy(), robot.q_max.astype(float).copy()
    for i, t in enumerate(robot.joint_types):
        if t == "R" and hi[i] - lo[i] > 2 * math.pi:
            mid = 0.5 * (lo[i] + hi[i])
            lo[i], hi[i] = mid - math.pi, mid + math.pi
    span = hi - lo
    return lo + START_MARGIN * span, hi - START_MARGIN * span


def conditioning(robot: Robot, q: np.ndarray, rows: tuple[int, ...]) -> float:
    """Inverse condition number σ_min/σ_max of the task Jacobian at q, its orientation rows
    scaled by the reach (so that a metre and a radian of the tool weigh alike)."""
    J = robot.fk_jacobian(q)[1]
    scale = np.array([1.0, 1.0, 1.0, robot.reach, robot.reach, robot.reach])
    Jr = (J * scale[:, None])[list(rows)]
    s = np.linalg.svd(Jr, compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0.0 else 0.0


def draw_start(rng: np.random.Generator, robot: Robot, rows: tuple[int, ...]) -> np.ndarray:
    """A well-conditioned start (module doc): the default start with probability P_NOMINAL
    when admissible, else one of the better-conditioned half of START_CANDIDATES draws."""
    nominal = robot.q_nominal
    if (
        rng.random() < P_NOMINAL
        and robot.within_limits(nominal)
        and conditioning(robot, nominal, rows) >= MIN_INV_COND
    ):
        return nominal.copy()
    lo, hi = _box(robot)
    cands = rng.uniform(lo, hi, size=(START_CANDIDATES, robot.n))
    c = np.array([conditioning(robot, q, rows) for q in cands])
    good = np.flatnonzero(c >= max(np.median(c), MIN_INV_COND))
    if not len(good):
        good = np.array([int(np.argmax(c))])
    return cands[int(rng.choice(good))]


def path_ik(p: dict, robot: Robot, rows: tuple[int, ...]) -> np.ndarray | None:
    """Joint samples (REACH_SAMPLES) of a limit-aware closed-loop IK of the path from q₀, or
    None where it loses the path: each sample converged by Newton steps on the task rows
    (seed §5.6.1) with a null-space pull towards the middle of the joint ranges (2.75 with
    the criterion ½Σ((q − q_mid)/range)²), so that a path a redundant arm can follow inside
    its limits is found even where the minimum-norm IK leaves them."""
    q = np.asarray(p["q0"], float).copy()
    sp = sample_path(p, robot, q, p["duration"] / (REACH_SAMPLES - 1))
    fkj = fk_jacobian_function(robot.model)
    mid = 0.5 * (robot.q_min + robot.q_max)
    span = np.minimum(robot.q_max - robot.q_min, 4 * math.pi)
    rl = list(rows)
    tol = 1e-4 * min(p["tol_pos"], p["tol_rot"])
    Q = np.empty((REACH_SAMPLES, robot.n))
    for k in range(REACH_SAMPLES):
        for it in range(60):
            T, J = fkj(q)
            e = pose_error(T, sp.p[k], sp.R[k])[rl]
            Jr = J[rl]
            # the pull once per sample: at most PULL × the smallest range, towards the middle
            pull = -PULL * (q - mid) / span**2 * span.min() if it == 0 else np.zeros(robot.n)
            step = gradient_projection_velocity(Jr, e, pull)
            if not np.all(np.isfinite(step)):
                return None
            q = q + step
            if np.max(np.abs(e)) <= tol and it > 0:
                break
        else:
            return None
        Q[k] = q
    return Q


def _followable(p: dict, robot: Robot, rows: tuple[int, ...]) -> bool:
    """The path can be followed from q₀ inside the joint limits, with every joint's
    finite-difference speed within SPEED_SHARE × its limit (× qd_scale): a path the arm
    cannot follow inside its limits, or fast enough, measures nothing."""
    Q = path_ik(p, robot, rows)
    if Q is None or not all(robot.within_limits(q) for q in Q):
        return False
    dt = p["duration"] / (REACH_SAMPLES - 1)
    qd = np.abs(np.diff(Q, axis=0)) / dt
    return bool(np.all(qd <= SPEED_SHARE * robot.qd_max * p["qd_scale"]))


def draw(rng: np.random.Generator, robot_value: Any, robot: Robot) -> dict:
    """One candidate instance (not yet checked for reach)."""
    tasks = [t for t in ("position", "pose") if len(task_rows(t, robot.planar)) < robot.n]
    task = str(rng.choice(tasks))
    rows = task_rows(task, robot.planar)
    shape = "line" if rng.random() < 0.6 else "circle"
    reach = robot.reach
    p = dict(_DEFAULTS)
    p.update(
        robot=robot_value,
        task=task,
        path=shape,
        law="345" if rng.random() < 0.75 else "constant",
        duration=round(float(rng.uniform(*DURATION)), 3),
        dt=float(rng.choice(DT)),
        q0=[round(float(x), 4) for x in draw_start(rng, robot, rows)],
        displacement=[0.0, 0.0, 0.0],
        rotation=[0.0, 0.0, 0.0],
        normal=[0.0, 0.0, 1.0],
    )
    if shape == "line":
        length = rng.uniform(*LINE_LENGTH) * reach
        p["displacement"] = [round(float(x), 4) for x in length * _unit(rng, robot.planar)]
        if task == "pose" and not robot.planar:
            angle = rng.uniform(*ROTATION)
            p["rotation"] = [round(float(x), 4) for x in angle * _unit(rng, False)]
        elif task == "pose":
            p["rotation"] = [0.0, 0.0, round(float(rng.uniform(-1, 1) * ROTATION[1]), 4)]
    else:
        p["radius"] = round(float(rng.uniform(*CIRCLE_RADIUS) * reach), 4)
        p["normal"] = (
            [0.0, 0.0, 1.0] if robot.planar else [round(float(x), 4) for x in _unit(rng, False)]
        )
        p["turns"] = 1.0
    return p


def generate(rng: np.random.Generator, robot: str | dict) -> dict:
    """One ``redundancy`` instance's parameters for ``robot`` (module doc), every family
    parameter explicit; ValueError when the robot cannot run the family, or when no draw in
    ATTEMPTS is reachable at its speed limits."""
    r = load_robot(robot)
    if len(task_rows("position", r.planar)) >= r.n:
        raise ValueError(
            f"robot {r.name} (n = {r.n}) has no redundancy for a position task; "
            "the redundancy family needs more joints than task rows"
        )
    probe = dict(_DEFAULTS, robot=robot, q0=None, path="line", displacement=[0.0, 0.0, 0.0])
    try:
        validate(probe)  # what the family refuses of the robot itself (limits, joint types)
    except ValueError as exc:
        if "out of reach" not in str(exc):
            raise
    return _first_kept(
        lambda: draw(rng, robot, r), r, ATTEMPTS, "reachable redundancy instance",
        "the path needs joint speeds beyond the limits or leaves the workspace",
    )  # fmt: skip


def _first_kept(draw_one, r, attempts: int, what: str, unfollowable: str) -> dict:
    """The first of ``attempts`` draws that a limit-aware IK follows inside the limits
    (:func:`_followable`) and the family's ``validate`` accepts; ValueError with the last
    reason when none is."""
    last = ""
    for _ in range(attempts):
        p = draw_one()
        if not _followable(p, r, task_rows(p["task"], r.planar)):
            last = unfollowable
            continue
        try:
            validate(p)
        except ValueError as exc:
            last = str(exc)
            continue
        return p
    raise ValueError(f"no {what} for robot {r.name} in {attempts} draws: {last}")


#: the goal-reaching set after Haviland & Corke 2020 (docs/references.md): the tool's peak
#: speed and turn rate along the line under the 3-4-5 law (m/s, rad/s), the control period
GOAL_SPEED = 0.25
GOAL_TURN = 0.5
GOAL_DT = 0.01
#: random goal lines are seldom followable inside the limits: draws per kept instance, at most
GOAL_ATTEMPTS = 2000


def generate_goal_line(rng: np.random.Generator, robot: str | dict = "panda") -> dict:
    """One instance of the goal-reaching experiment of Haviland & Corke 2020 as the family
    allows it: a random start inside the limits (uniform), a random reachable goal pose —
    fk of another uniform configuration — reached along a straight line with the tool turning
    from its start orientation to the goal's (``rotation`` = log(R_goal R₀ᵀ)), pose task,
    3-4-5 timing with the duration that keeps the tool's peak speed and turn rate at
    GOAL_SPEED and GOAL_TURN. Kept when the goal is reachable along the line: a limit-aware
    IK follows it inside the joint limits and speeds (:func:`_followable`) and the family's
    own ``validate`` accepts it; a method that runs into a limit on the way fails, as the
    published controllers did."""
    import pinocchio as pin

    r = load_robot(robot)
    if len(task_rows("pose", r.planar)) >= r.n:
        raise ValueError(f"robot {r.name} (n = {r.n}) has no redundancy for a pose task")

    def draw_goal() -> dict:
        q0 = rng.uniform(r.q_min, r.q_max)
        qg = rng.uniform(r.q_min, r.q_max)
        T0, Tg = r.fk(q0), r.fk(qg)
        d = Tg[:3, 3] - T0[:3, 3]
        rot = pin.log3(Tg[:3, :3] @ T0[:3, :3].T)
        peak = 1.875  # the 3-4-5 law's peak rate over the mean rate
        duration = max(
            1.0,
            peak * float(np.linalg.norm(d)) / GOAL_SPEED,
            peak * float(np.linalg.norm(rot)) / GOAL_TURN,
        )
        p = dict(_DEFAULTS)
        p.update(
            robot=robot,
            task="pose",
            path="line",
            law="345",
            duration=round(duration, 3),
            dt=GOAL_DT,
            q0=[round(float(x), 4) for x in q0],
            displacement=[round(float(x), 4) for x in d],
            rotation=[round(float(x), 4) for x in rot],
        )
        return p

    return _first_kept(
        draw_goal, r, GOAL_ATTEMPTS, "reachable goal line",
        "the line leaves the joint limits or needs joint speeds beyond them",
    )  # fmt: skip
