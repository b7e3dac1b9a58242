"""Instances of the ``min_time`` family: the joint-space path q(s), s ∈ [0, 1] (the seed's natural
cubic spline through waypoints, seed §5.5, or through the CLIK samples of a Cartesian path), the
limits that apply, the references (a closed-form optimum where one exists, a high-resolution
toppra solve) and the maximum-velocity curve; the output every method returns; built-in
instances.

Limits (issue 19 §2, "honest defaults"): an instance applies every limit its robot has —
velocity (``velocity_scale`` × qd_max, or ``velocity_limit``), acceleration where the robot
publishes one (``acceleration_scale`` × the robot's qdd_max, or ``acceleration_limit``), torque
where it has dynamics (``torque_scale`` × tau_max) — unless a parameter turns it off (a scale of
0). The built-in instances state every limit explicitly, so they keep their results whatever
the catalog adds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from bench.backends import toppra_backend
from bench.registry import IntRange, Param
from problems.min_time.cartesian import CARTESIAN_ONLY, joint_waypoints
from problems.min_time.checks import check_trajectory
from problems.min_time.path_data import (
    path_coefficients,
    rnea_coefficients,
    second_order_rows,
    time_scale,
)
from problems.min_time.reference import known_optimum
from problems.min_time.trajectory import NaturalSpline, joint_motion
from problems.robots import Robot, load_robot


@dataclass
class MinTimeInstance:
    """The path, its grid, the limits in force (None: no limit) and the references."""

    robot: Robot
    path: NaturalSpline
    grid: np.ndarray  # (DEFAULT_GRIDPOINTS,) the default path parameter grid
    qd_max: np.ndarray | None
    qdd_max: np.ndarray | None
    tau_max: np.ndarray | None
    straight: bool  # the path is a straight joint-space line
    ref_duration: float  # high-resolution toppra duration (nan if it failed or not run)
    ref_gridpoints: int
    mvc: np.ndarray  # (K, 2) maximum-velocity curve (s, ṡ_max)
    rest_infeasible: str  # "" or why the end points cannot be held at rest
    dense_s: np.ndarray = field(repr=False, default=None)
    dense_q: np.ndarray = field(repr=False, default=None)
    qddd_max: np.ndarray | None = None  # jerk limit (rad/s³)
    known_optimum: float = math.nan  # closed-form optimum (problems/min_time/reference.py)
    known_source: str = ""
    ref_verified: bool = False  # the toppra reference passes the suite's checks
    duration_tolerance: float = 1.0  # meets_task: largest gap to the best verified (%)
    waypoints: np.ndarray | None = field(repr=False, default=None)

    @property
    def n(self) -> int:
        return self.robot.n

    def inv_dyn(self, q, qd, qdd) -> np.ndarray:
        return pin.rnea(self.robot.model, self.robot.data, q, qd, qdd)

    def path_dynamics(self, s: np.ndarray):
        """m(s) = M q', c(s) = M q'' + C(q, q') q', g(s) = G(q) on ``s`` (each (len(s), n))."""
        return rnea_coefficients(self.robot, self.path(s), self.path(s, 1), self.path(s, 2))

    @property
    def reference(self) -> float:
        """The continuous optimum as far as known: the closed form where one exists, else the
        high-resolution toppra duration (nan for a jerk-limited instance without a closed
        form: toppra ignores jerk, its duration is only a lower bound there)."""
        if math.isfinite(self.known_optimum):
            return self.known_optimum
        return math.nan if self.qddd_max is not None else self.ref_duration


#: the path-domain methods' default grid (toppra, convex, drake_toppra: every limit imposed at
#: N uniform points of s ∈ [0, 1]) — a method parameter (``gridpoints``), not the instance's
DEFAULT_GRIDPOINTS = 1000
#: the high-resolution toppra reference's grid (best_verified)
REFERENCE_GRIDPOINTS = 4000


def grid_param(default: int, what: str) -> Param:
    """A method's ``gridpoints`` parameter (its discretisation of the path, or of time)."""
    return Param(
        "gridpoints", "int", default, what, min=3, max=100000, space=IntRange(100, 4000, log=True)
    )


def method_grid(inst: MinTimeInstance, n: int) -> np.ndarray:
    """The uniform grid of ``n`` points on s ∈ [0, 1] (the instance's own array when it has
    that size, so grid-keyed caches are shared)."""
    return inst.grid if n == len(inst.grid) else np.linspace(0.0, 1.0, n)


PARAMS = (
    Param("robot", "robot", "planar2r", "robot: a name or a [[robot]] table (problems/robots/)"),
    Param(
        "waypoints",
        "list[list[float]]",
        None,
        "joint-space waypoints (rad), ≥ 2 rows of n values; natural cubic spline (seed §5.5) "
        "with chord-length knots (give either this or 'cartesian')",
    ),
    Param(
        "cartesian",
        "str",
        "",
        "Cartesian path instead of waypoints: '' (use waypoints), "
        "'line' or 'circle', at the start's fixed tool orientation, mapped to joint space by "
        "damped least-squares CLIK (seed §5.6.1)",
        choices=("", "line", "circle"),
    ),
    Param(
        "start_q",
        "list[float]",
        None,
        "start configuration and IK seed of a Cartesian path (rad; default the robot's q_nominal)",
    ),
    Param(
        "displacement",
        "list[float]",
        None,
        "line: end position = fk(start_q) position + this (m, 3 values)",
    ),
    Param(
        "radius",
        "float",
        None,
        "circle: radius (m); the circle passes through the start point, one full turn",
        min=0.0,
    ),
    Param("normal", "list[float]", None, "circle: normal of its plane (3 values)"),
    Param(
        "ik_points",
        "int",
        60,
        "Cartesian path: number of IK samples (the spline's waypoints)",
        min=3,
        max=10000,
    ),
    Param(
        "velocity_scale",
        "float",
        1.0,
        "joint velocity limit as a multiple of the robot's qd_max (0 = no velocity limit)",
        min=0.0,
    ),
    Param(
        "acceleration_limit",
        "float|list[float]",
        None,
        "absolute joint acceleration limit (rad/s²), a scalar or one per joint; replaces "
        "acceleration_scale × the robot's own limit",
        min=0.0,
    ),
    Param(
        "torque_scale",
        "float",
        None,
        "joint torque limit as a multiple of the robot's tau_max (0 = no torque limit; unset: "
        "1 when the robot has dynamics and a torque limit on every joint, else none)",
        min=0.0,
    ),
    Param(
        "velocity_limit",
        "float|list[float]",
        None,
        "absolute joint velocity limit (rad/s), a scalar or one per joint; replaces "
        "velocity_scale × qd_max (leave velocity_scale at 1)",
        min=0.0,
    ),
    Param(
        "acceleration_scale",
        "float",
        None,
        "joint acceleration limit as a multiple of the robot's published qdd_max (0 = none; "
        "unset: 1 when the robot publishes acceleration limits, else none)",
        min=0.0,
    ),
    Param(
        "jerk_limit",
        "float|list[float]",
        None,
        "absolute joint jerk limit (rad/s³), a scalar or one per joint (none if unset); "
        "methods that cannot honour it are skipped",
        min=0.0,
    ),
    Param(
        "scale",
        "float",
        1.0,
        "the path's displacement from its first waypoint and every kinematic limit (velocity, "
        "acceleration, jerk) multiplied by this factor: the same time-optimal problem at "
        "another scale (not with a torque limit, which does not scale with the path)",
        min=0.0,
    ),
    Param(
        "duration_tolerance",
        "float",
        1.0,
        "meets_task: the largest duration gap (%) to the best verified duration (the known "
        "optimum where one exists) that still meets the task",
        min=0.0,
    ),
    Param(
        "limit_tolerance",
        "float",
        1e-3,
        "meets_task: the largest relative excess of a velocity, acceleration, jerk or torque "
        "limit in the suite's re-sampled checks that still meets the task, whatever the "
        "solver preset (solved judges the preset's own tolerance)",
        min=0.0,
    ),
)


def robot_acceleration_limit(robot: Robot) -> np.ndarray | None:
    """The robot's published joint acceleration limits (rad/s²), or None when the catalog
    carries none (read defensively: an attribute ``qdd_max`` of positive finite values)."""
    a = getattr(robot, "qdd_max", None)
    if a is None:
        return None
    a = np.asarray(a, float).ravel()
    if a.shape != (robot.n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        return None
    return a


def _per_joint(p: dict, key: str, n: int) -> np.ndarray | None:
    """A scalar-or-per-joint limit parameter as an (n,) array (None if unset), times the
    instance's ``scale``."""
    a = p.get(key)
    if a is None:
        return None
    a = np.full(n, float(a)) if not isinstance(a, list) else np.asarray(a, float)
    return a * float(p.get("scale") or 1.0)


def _velocity(p: dict, robot: Robot) -> np.ndarray | None:
    """``velocity_limit`` if given, else velocity_scale × qd_max (both times ``scale``)."""
    if p.get("velocity_limit") is not None:
        return _per_joint(p, "velocity_limit", robot.n)
    if p["velocity_scale"] <= 0:
        return None
    return p["velocity_scale"] * robot.qd_max * float(p.get("scale") or 1.0)


def _acceleration(p: dict, robot: Robot) -> np.ndarray | None:
    """``acceleration_limit`` if given, else acceleration_scale × the robot's published
    limit (unset scale: 1 when it publishes one), times ``scale``."""
    if p.get("acceleration_limit") is not None:
        return _per_joint(p, "acceleration_limit", robot.n)
    own = robot_acceleration_limit(robot)
    k = p.get("acceleration_scale")
    k = (1.0 if own is not None else 0.0) if k is None else float(k)
    if k <= 0 or own is None:
        return None
    return k * own * float(p.get("scale") or 1.0)


def _torque(p: dict, robot: Robot) -> np.ndarray | None:
    """torque_scale × tau_max (unset: 1 when the robot has dynamics and a torque limit on
    every joint, else none)."""
    has = robot.has_dynamics and robot.has_torque_limits
    k = p.get("torque_scale")
    k = (1.0 if has else 0.0) if k is None else float(k)
    return k * robot.tau_max if k > 0 and has else None


def scaled_waypoints(W: np.ndarray, scale: float) -> np.ndarray:
    """W_0 + scale (W − W_0): the same path shape, its displacement times ``scale``."""
    W = np.asarray(W, float)
    return W if scale == 1.0 else W[0] + scale * (W - W[0])


def validate(p: dict) -> None:
    """Raise ValueError for a path or limits that cannot make an instance (checked up front,
    Cartesian paths included)."""
    robot = load_robot(p["robot"])
    n = robot.n
    wp = p.get("waypoints")
    cart = p.get("cartesian") or ""
    if wp is not None and cart:
        raise ValueError("give the path either as 'waypoints' or as 'cartesian', not both")
    if wp is None and not cart:
        raise ValueError(
            "parameter 'waypoints' is required (a list of at least two joint "
            f"vectors of length {n}), unless the path is 'cartesian' "
            "('line' or 'circle')"
        )
    if cart:
        W = joint_waypoints(p, robot)
    else:
        extra = [k for k in CARTESIAN_ONLY if p.get(k) is not None]
        if extra:
            raise ValueError(
                f"parameter '{extra[0]}' only applies to a 'cartesian' path, not to 'waypoints'"
            )
        W = np.asarray(wp, float)
    if W.ndim != 2 or W.shape[0] < 2 or W.shape[1] != n:
        raise ValueError(
            f"'waypoints' must be at least two rows of {n} joint values for "
            f"robot {robot.name}, got shape {W.shape}"
        )
    if not p["scale"] > 0:
        raise ValueError("'scale' must be positive")
    W = scaled_waypoints(W, p["scale"])
    if np.any(np.linalg.norm(np.diff(W, axis=0), axis=1) <= 0.0):
        raise ValueError("consecutive 'waypoints' must differ")
    for i, w in enumerate(W):
        if not robot.within_limits(w):
            raise ValueError(f"waypoint {i}: {robot.limit_violation(w)} (robot {robot.name})")
    for key in ("acceleration_limit", "velocity_limit", "jerk_limit"):
        a = p.get(key)
        if isinstance(a, list) and len(a) != n:
            raise ValueError(f"'{key}' must be a scalar or {n} values, got {len(a)}")
        v = _per_joint(p, key, n)
        if v is not None and np.any(v <= 0):
            raise ValueError(f"'{key}' must be positive (omit it for no limit)")
    if p.get("velocity_limit") is not None and p["velocity_scale"] != 1.0:
        raise ValueError(
            "give either 'velocity_limit' (absolute, rad/s) or 'velocity_scale' "
            "(a multiple of the robot's qd_max), not both"
        )
    if p.get("acceleration_limit") is not None and p.get("acceleration_scale") is not None:
        raise ValueError(
            "give either 'acceleration_limit' (absolute, rad/s²) or 'acceleration_scale' "
            "(a multiple of the robot's published limit), not both"
        )
    if (p.get("acceleration_scale") or 0.0) > 0 and robot_acceleration_limit(robot) is None:
        raise ValueError(
            f"robot {robot.name} publishes no acceleration limits, so 'acceleration_scale' "
            "cannot apply; give 'acceleration_limit' (rad/s²) instead"
        )
    if (p.get("torque_scale") or 0.0) > 0 and not (robot.has_dynamics and robot.has_torque_limits):
        lacks = "no dynamics" if not robot.has_dynamics else "no torque limit on every joint"
        raise ValueError(f"robot {robot.name} has {lacks}, so 'torque_scale' must be 0")
    if (
        p.get("velocity_limit") is None
        and p["velocity_scale"] > 0
        and not robot.has_velocity_limits
    ):
        raise ValueError(
            f"robot {robot.name} has no velocity limit on every joint (give qd_max in its "
            "[[robot]] table, or velocity_limit), so 'velocity_scale' must be 0"
        )
    if _torque(p, robot) is not None and p["scale"] != 1.0:
        raise ValueError(
            "'scale' applies to kinematic limits only: a torque limit does not scale with "
            f"the path (robot {robot.name}'s torque limit applies unless torque_scale = 0; "
            "set torque_scale = 0 or scale = 1)"
        )
    if all(
        x is None
        for x in (
            _velocity(p, robot),
            _acceleration(p, robot),
            _torque(p, robot),
            p.get("jerk_limit"),
        )
    ):
        raise ValueError(
            "no limit set: give velocity_scale > 0, velocity_limit, acceleration_limit, "
            "jerk_limit or torque_scale > 0"
        )


def _fmt(a: np.ndarray | None, unit: str) -> str:
    if a is None:
        return "none"
    a = np.asarray(a, float)
    if np.all(a == a[0]):
        return f"{a[0]:.4g} {unit}"
    return "[" + ", ".join(f"{x:.4g}" for x in a) + f"] {unit}"


def limits_summary(p: dict) -> str:
    """The limits a resolved instance applies, in one line (``trajbench list instances``)."""
    robot = load_robot(p["robot"])
    parts = [
        f"velocity {_fmt(_velocity(p, robot), 'rad/s')}",
        f"acceleration {_fmt(_acceleration(p, robot), 'rad/s²')}",
        f"jerk {_fmt(_per_joint(p, 'jerk_limit', robot.n), 'rad/s³')}",
        f"torque {_fmt(_torque(p, robot), 'N·m')}",
    ]
    return "limits: " + "; ".join(parts)


def _rest_check(inst: MinTimeInstance) -> str:
    """Can the end points be held at rest? At s = 0 (ṡ = 0) some s̈ ≥ 0, at s = 1 some s̈ ≤ 0,
    must satisfy |m u + g| ≤ τmax and |q' u| ≤ q̈max (an interval intersection)."""
    msgs = []
    for s0, sign in ((0.0, 1.0), (1.0, -1.0)):
        lo, hi = (0.0, math.inf) if sign > 0 else (-math.inf, 0.0)
        rows = []
        qs = inst.path(np.array([s0]), 1)[0]
        if inst.tau_max is not None:
            m, _, g = inst.path_dynamics(np.array([s0]))
            rows += [
                (m[0][j], -inst.tau_max[j] - g[0][j], inst.tau_max[j] - g[0][j], j, g[0][j])
                for j in range(inst.n)
            ]
        if inst.qdd_max is not None:
            rows += [(qs[j], -inst.qdd_max[j], inst.qdd_max[j], j, None) for j in range(inst.n)]
        why = ""
        for coef, rlo, rhi, j, gj in rows:
            if abs(coef) < 1e-12:
                if rlo > 0 or rhi < 0:
                    why = (
                        f"joint {j + 1}: gravity load {abs(gj):.3g} N·m exceeds the torque "
                        f"limit {inst.tau_max[j]:.3g} N·m"
                    )
                    lo, hi = 1.0, 0.0
                continue
            a, b = sorted((rlo / coef, rhi / coef))
            lo, hi = max(lo, a), min(hi, b)
            if lo > hi and not why:
                why = (
                    f"joint {j + 1}: gravity load {abs(gj):.3g} N·m exceeds the torque "
                    f"limit {inst.tau_max[j]:.3g} N·m"
                    if gj is not None
                    else f"joint {j + 1}: acceleration limit"
                )
        if lo > hi + 1e-12:
            msgs.append(f"cannot be held at rest at s = {s0:g} ({why or 'limits conflict'})")
    return "; ".join(msgs)


def build(p: dict) -> MinTimeInstance:
    robot = load_robot(p["robot"])
    W = scaled_waypoints(joint_waypoints(p, robot), p["scale"])
    path = NaturalSpline.through(W)
    n = robot.n
    qd, qdd, tau = _velocity(p, robot), _acceleration(p, robot), _torque(p, robot)
    # a straight joint-space line (collinear via points could backtrack; treated as curved)
    straight = len(W) == 2 and not p.get("cartesian")
    inst = MinTimeInstance(
        robot,
        path,
        np.linspace(0.0, 1.0, DEFAULT_GRIDPOINTS),
        qd,
        qdd,
        tau,
        straight,
        math.nan,
        0,
        np.zeros((0, 2)),
        "",
    )
    inst.qddd_max = _per_joint(p, "jerk_limit", n)
    inst.duration_tolerance = float(p["duration_tolerance"])
    inst.waypoints = W
    inst.dense_s = np.linspace(0.0, 1.0, 4001)
    inst.dense_q = path(inst.dense_s)
    inst.rest_infeasible = _rest_check(inst)
    if tau is None:
        inst.known_optimum, inst.known_source = known_optimum(W, qd, qdd, inst.qddd_max)
    if qd is None and qdd is None and tau is None:  # jerk only: no second-order problem
        return inst
    # the reference: a high-resolution toppra solve (normalised), checked by the suite's own
    # re-sampled checks, and the maximum-velocity curve
    nref = REFERENCE_GRIDPOINTS
    prob = toppra_problem(inst, np.linspace(0.0, 1.0, nref), "toppra:seidel")
    res = prob.solve()
    inst.ref_gridpoints = nref
    if res.ok:
        inst.ref_duration = res.duration
        inst.ref_verified = not check_trajectory(inst, res.duration, res.sample).fails
    X = prob.feasible_sets()
    keep = np.unique(np.linspace(0, nref - 1, min(nref, 1000)).astype(int))
    ub = X[keep, 1]
    # toppra marks "no bound" by a huge number in its own (normalised) units
    ub = np.where(np.isfinite(ub) & (ub * prob.time_unit**2 < 1e8), ub, np.nan)
    inst.mvc = np.column_stack([prob.gridpoints[keep], np.sqrt(np.maximum(ub, 0.0))])
    return inst


def toppra_problem(
    inst: MinTimeInstance,
    grid,
    backend: str,
    normalise: bool = True,
    discretisation: str = "interpolation",
) -> toppra_backend.ToppraProblem:
    """The instance's path and limits as a toppra problem on ``grid`` (constraints built here).

    With ``normalise`` toppra sees the problem in O(1) units: time in units of T0 = 1/√B (B
    from the shared rows, problems/min_time/path_data.py) and, without a torque limit, each
    joint's displacement from its start divided by its own extent; the result is scaled back
    and parametrised on the real path."""
    if not normalise:
        return toppra_backend.ToppraProblem(
            inst.path,
            inst.n,
            inst.path.waypoints,
            grid,
            qd_max=inst.qd_max,
            qdd_max=inst.qdd_max,
            tau_max=inst.tau_max,
            inv_dyn=inst.inv_dyn,
            backend=backend,
            discretisation=discretisation,
        )
    grid = np.asarray(grid, float)
    T0 = 1.0 / math.sqrt(time_scale(second_order_rows(inst, path_coefficients(inst, grid))))
    q0 = inst.path.waypoints[0]
    if inst.tau_max is None:
        D = np.max(np.abs(inst.dense_q - q0), axis=0)
        D = np.where(D > 0, D, 1.0)
    else:
        D, q0 = np.ones(inst.n), np.zeros(inst.n)
    path = inst.path

    def f(s, order=0):
        return (path(s, order) - (q0 if order == 0 else 0.0)) / D

    def inv_dyn(q, v, a):  # τ of the real motion (time unit T0; joints unscaled here)
        return inst.inv_dyn(q, v / T0, a / T0**2)

    def sc(lim, k):
        return None if lim is None else lim * T0**k / D

    return toppra_backend.ToppraProblem(
        f,
        inst.n,
        (inst.path.waypoints - q0) / D,
        grid,
        qd_max=sc(inst.qd_max, 1),
        qdd_max=sc(inst.qdd_max, 2),
        tau_max=inst.tau_max,
        inv_dyn=inv_dyn if inst.tau_max is not None else None,
        backend=backend,
        output_path=path,
        output_waypoints=path.waypoints,
        time_unit=T0,
        discretisation=discretisation,
    )


@dataclass
class MinTimeOutput:
    """What every method's ``solve`` returns: a rest-to-rest motion on the path, or why none."""

    status: str  # ok | infeasible | failed | skipped
    solver_status: str = ""
    message: str = ""
    duration: float = math.nan
    sample: Callable[[np.ndarray], tuple] | None = None  # t -> (q, q̇, q̈)
    phase: np.ndarray | None = None  # (K, 2) (s, ṡ) of the solution's own grid
    iterations: float | None = None
    objective: float | None = None
    solver_time: float = math.nan  # the solver's own reported time (s), nan if it reports none
    timings: dict | None = None  # where the solver's time went (collocation: Ipopt's stats)


def on_path(inst: MinTimeInstance, law) -> Callable:
    """``t -> (q, q̇, q̈)`` of the motion along the instance's path under time law ``law``."""
    return lambda t: joint_motion(inst.path, law, t)


#: methods that honour a jerk limit (the others are skipped on jerk-limited instances)
JERK_METHODS = ("collocation", "poly345", "cycloidal", "ruckig")


def cannot_honour(inst: MinTimeInstance, method: str) -> Callable[[], MinTimeOutput] | None:
    """A solve that returns status 'skipped' when ``method`` cannot honour the instance's
    limits (a jerk limit for the second-order methods), else None."""
    if inst.qddd_max is not None and method not in JERK_METHODS:
        msg = (
            f"{method} cannot honour a jerk limit (a second-order method: piecewise-"
            "constant path acceleration); not run on a jerk-limited instance"
        )
        return lambda: MinTimeOutput("skipped", "", msg)
    return None


def _panda_path():
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, math.pi / 4])
    return [
        q0.tolist(),
        (q0 + [0.8, 0.4, -0.5, 0.5, 0.6, -0.5, 0.8]).tolist(),
        (q0 + [1.6, 0.2, -0.2, 0.8, 0.0, -0.8, 1.5]).tolist(),
    ]


PLANAR_PATH = [[-0.5, 0.4], [0.4, 1.2], [1.2, 0.3], [1.6, -0.6]]
PUMA_PATH = [
    [0.0, 0.785, -3.14, 0.0, 0.785, 0.0],
    [0.8, 0.3, -2.6, 0.5, 0.3, 0.6],
    [1.5, 0.6, -2.2, 1.0, -0.2, 1.2],
]
UR5_PATH = [
    [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0],
    [0.9, -1.1, 1.0, -1.2, -1.2, 0.5],
    [1.8, -0.9, 0.4, -0.8, -1.0, 1.2],
]
PANDA_ACC = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]  # Franka's published q̈ limits (rad/s²)

INSTANCES: dict[str, dict] = {
    # only joint 1 moves, d = 2.5 rad, v = 0.75·2 = 1.5 rad/s, a = 2 rad/s²: T = d/v + v/a
    "single_joint_trapezoid": dict(
        robot="planar2r",
        waypoints=[[-1.0, 0.5], [1.5, 0.5]],
        velocity_scale=0.75,
        acceleration_limit=2.0,
    ),
    "planar2r_spline": dict(robot="planar2r", waypoints=PLANAR_PATH, torque_scale=0.8),
    "planar2r_accel": dict(
        robot="planar2r", waypoints=PLANAR_PATH, torque_scale=0.8, acceleration_limit=[6.0, 8.0]
    ),
    # arm held horizontal at the start (gravity loads ≈ 19.6 / 4.9 N·m) with 3 N·m limits
    "planar2r_infeasible": dict(
        robot="planar2r", waypoints=[[0.0, 0.0], [0.6, -0.3]], torque_scale=0.1
    ),
    # acceleration limits only, straight joint-space line (3-4-5 is +20.1 %, seed 5.4)
    "panda_line_accel": dict(
        robot="panda",
        velocity_scale=0.0,
        acceleration_limit=PANDA_ACC,
        waypoints=[_panda_path()[0], _panda_path()[2]],
    ),
    "panda_spline": dict(robot="panda", waypoints=_panda_path(), torque_scale=0.4),
    "panda_accel": dict(
        robot="panda", waypoints=_panda_path(), torque_scale=0.6, acceleration_limit=PANDA_ACC
    ),
    # a 0.3 m Cartesian line from q_nominal at fixed orientation, mapped to joint space by IK
    "panda_cartesian_line": dict(
        robot="panda",
        cartesian="line",
        displacement=[0.0, 0.24, -0.18],
        ik_points=60,
        torque_scale=0.4,
    ),
    "puma560_spline": dict(robot="puma560", waypoints=PUMA_PATH, torque_scale=0.5),
    "ur5_accel": dict(robot="ur5", waypoints=UR5_PATH, torque_scale=0.3, acceleration_limit=10.0),
}
#: the grid sizes of the nightly's grid study (every grid method on panda_spline)
GRID_SWEEP = (50, 100, 200, 500, 1000, 2000)

# a UR5 straight joint path with the URDF's velocity and torque limits (issue 15's target;
# Drake's Toppra and toppra reach 0.43725 s on it)
UR5_LINE = [[0.3, -1.6, 1.2, -0.5, 0.8, 0.2], [1.5, -0.7, 0.4, 0.6, -0.4, 1.1]]
INSTANCES["ur5_line"] = dict(robot="ur5", waypoints=UR5_LINE, torque_scale=1.0)

# jerk-limited instances (straight lines: the 1-D s-curve is the exact optimum; a curve)
PANDA_JERK = [375.0, 187.5, 250.0, 312.5, 375.0, 500.0, 500.0]  # Franka's published ÷ 20
JERK_INSTANCES = {
    "panda_line_jerk": dict(
        robot="panda",
        waypoints=[_panda_path()[0], _panda_path()[2]],
        acceleration_limit=PANDA_ACC,
        jerk_limit=PANDA_JERK,
    ),
    "ur5_line_jerk": dict(
        robot="ur5", waypoints=UR5_LINE, acceleration_limit=10.0, jerk_limit=60.0
    ),
    "panda_spline_jerk": dict(
        robot="panda",
        waypoints=_panda_path(),
        acceleration_limit=PANDA_ACC,
        jerk_limit=PANDA_JERK,
    ),
}
INSTANCES.update(JERK_INSTANCES)

# toppra's robustness problems (its tests/tests/retime/robustness/problem_suite_1.yaml):
# joint paths under absolute velocity and acceleration limits, on planar3r (3 joints, no
# torque limit). toppra builds them as clamped splines on uniform knots, this suite as its
# natural spline on chord-length knots: the same geometric path (a line, traversed once or
# out and back), so the same time-optimal duration (known_optimum gives it in closed form;
# the file states 0.2 s for two_points_1 and 0.002 s for two_points_2). The file's
# desired-duration variants (TOPPRAsd) are not time-optimal problems and are left out.
_SJ1 = [
    -0.00038593,
    0.00013093,
    0.00064752,
    0.00116383,
    0.00167987,
    0.00219563,
    0.00271112,
    0.00322633,
    0.00374127,
    0.00425594,
]
_I26 = [
    -3.85929168e-04,
    -2.13610365e-04,
    -4.13223272e-05,
    1.30934967e-04,
    3.03161539e-04,
    4.75357412e-04,
    6.47522605e-04,
    8.19657141e-04,
    9.91761041e-04,
    1.16383433e-03,
]
ROBUSTNESS_INSTANCES = {
    "toppra_small_joint_1": dict(
        waypoints=[[x] * 3 for x in _SJ1], velocity_limit=100.0, acceleration_limit=100.0
    ),
    "toppra_small_joint_2": dict(
        waypoints=[[0, 0, 0], [0, 1e-5, 0], [0, 0, 0]],
        velocity_limit=[100, 10000, 100],
        acceleration_limit=[100, 10000, 100],
    ),
    "toppra_small_joint_3": dict(
        waypoints=[[0, 0, 0], [0, 1e-7, 0], [0, 0, 0]],
        velocity_limit=[100, 1000, 100],
        acceleration_limit=[100, 1000, 100],
    ),
    "toppra_issue26": dict(
        waypoints=[[x] * 3 for x in _I26],
        velocity_limit=1000.0,
        acceleration_limit=[1000, 2000, 10000],
    ),
    "toppra_two_points_1": dict(
        waypoints=[[0, 0, 0], [0, 1, 0]], velocity_limit=100.0, acceleration_limit=100.0
    ),
    "toppra_two_points_2": dict(
        waypoints=[[0, 0, 0], [0, 1e-4, 0]], velocity_limit=100.0, acceleration_limit=100.0
    ),
}
for _v in ROBUSTNESS_INSTANCES.values():
    _v.update(robot="planar3r")
INSTANCES.update(ROBUSTNESS_INSTANCES)

# Every built-in instance states every limit it applies (issue 19 §2): what it does not
# name is off, so the catalog's defaults (a robot's own acceleration or torque limits) never
# change a built-in result.
for _v in INSTANCES.values():
    _v.setdefault("torque_scale", 0.0)
    if "acceleration_limit" not in _v:
        _v.setdefault("acceleration_scale", 0.0)
