"""Instances of the ``min_time`` family: the joint-space path q(s), s ∈ [0, 1] (the seed's natural
cubic spline through waypoints, seed §5.5, or through the CLIK samples of a Cartesian path), the
limits that apply, the reference duration (a high-resolution toppra solve of the same
instance) and the maximum-velocity curve; the output every method returns; built-in instances.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from bench.backends import toppra_backend
from bench.registry import Param
from problems.min_time.cartesian import CARTESIAN_ONLY, joint_waypoints
from problems.min_time.trajectory import NaturalSpline, joint_motion
from problems.robots import Robot, load_robot


@dataclass
class MinTimeInstance:
    """The path, its grid, the limits in force (None: no limit) and the reference."""

    robot: Robot
    path: NaturalSpline
    grid: np.ndarray  # (N,) path parameter grid
    qd_max: np.ndarray | None
    qdd_max: np.ndarray | None
    tau_max: np.ndarray | None
    straight: bool  # the path is a straight joint-space line
    ref_duration: float  # high-resolution toppra duration (nan if it failed)
    ref_gridpoints: int
    mvc: np.ndarray  # (K, 2) maximum-velocity curve (s, ṡ_max)
    rest_infeasible: str  # "" or why the end points cannot be held at rest
    dense_s: np.ndarray = field(repr=False, default=None)
    dense_q: np.ndarray = field(repr=False, default=None)

    @property
    def n(self) -> int:
        return self.robot.n

    def inv_dyn(self, q, qd, qdd) -> np.ndarray:
        return pin.rnea(self.robot.model, self.robot.data, q, qd, qdd)

    def path_dynamics(self, s: np.ndarray):
        """m(s) = M q', c(s) = M q'' + C(q, q') q', g(s) = G(q) on ``s`` (each (len(s), n))."""
        q, qs, qss = self.path(s), self.path(s, 1), self.path(s, 2)
        z = np.zeros(self.n)
        g = np.array([self.inv_dyn(a, z, z) for a in q])
        m = np.array([self.inv_dyn(a, z, b) for a, b in zip(q, qs)]) - g
        c = np.array([self.inv_dyn(a, b, d) for a, b, d in zip(q, qs, qss)]) - g
        return m, c, g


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
        "gridpoints",
        "int",
        200,
        "number of path grid points (toppra/convex) or time nodes (collocation)",
        min=3,
        max=100000,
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
        "absolute joint acceleration limit (rad/s²), a scalar or one per joint (none if unset)",
        min=0.0,
    ),
    Param(
        "torque_scale",
        "float",
        0.0,
        "joint torque limit as a multiple of the robot's tau_max (0 = no torque limit)",
        min=0.0,
    ),
)


def _accel(p: dict, n: int) -> np.ndarray | None:
    a = p.get("acceleration_limit")
    if a is None:
        return None
    a = np.full(n, float(a)) if not isinstance(a, list) else np.asarray(a, float)
    return a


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
    if np.any(np.linalg.norm(np.diff(W, axis=0), axis=1) <= 1e-12):
        raise ValueError("consecutive 'waypoints' must differ")
    for i, w in enumerate(W):
        if not robot.within_limits(w):
            raise ValueError(f"waypoint {i}: {robot.limit_violation(w)} (robot {robot.name})")
    a = p.get("acceleration_limit")
    if isinstance(a, list) and len(a) != n:
        raise ValueError(f"'acceleration_limit' must be a scalar or {n} values, got {len(a)}")
    acc = _accel(p, n)
    if acc is not None and np.any(acc <= 0):
        raise ValueError("'acceleration_limit' must be positive (omit it for no limit)")
    if p["torque_scale"] > 0 and not (robot.has_dynamics and robot.has_torque_limits):
        lacks = "no dynamics" if not robot.has_dynamics else "no torque limit on every joint"
        raise ValueError(f"robot {robot.name} has {lacks}, so 'torque_scale' must be 0")
    if p["velocity_scale"] > 0 and not robot.has_velocity_limits:
        raise ValueError(
            f"robot {robot.name} has no velocity limit on every joint (give qd_max in its "
            "[[robot]] table), so 'velocity_scale' must be 0"
        )
    if p["velocity_scale"] == 0 and acc is None and p["torque_scale"] == 0:
        raise ValueError(
            "no limit set: give velocity_scale > 0, acceleration_limit or torque_scale > 0"
        )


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
    W = joint_waypoints(p, robot)
    path = NaturalSpline.through(W)
    n = robot.n
    qd = p["velocity_scale"] * robot.qd_max if p["velocity_scale"] > 0 else None
    qdd = _accel(p, n)
    tau = p["torque_scale"] * robot.tau_max if p["torque_scale"] > 0 else None
    # a straight joint-space line (collinear via points could backtrack; treated as curved)
    straight = len(W) == 2 and not p.get("cartesian")
    inst = MinTimeInstance(
        robot,
        path,
        np.linspace(0.0, 1.0, p["gridpoints"]),
        qd,
        qdd,
        tau,
        straight,
        math.nan,
        0,
        np.zeros((0, 2)),
        "",
    )
    inst.rest_infeasible = _rest_check(inst)
    # the reference: a high-resolution toppra solve, and the maximum-velocity curve
    nref = max(4000, 2 * p["gridpoints"])
    prob = toppra_problem(inst, np.linspace(0.0, 1.0, nref), "toppra:seidel")
    res = prob.solve()
    inst.ref_gridpoints = nref
    if res.ok:
        inst.ref_duration = res.duration
    X = prob.feasible_sets()
    keep = np.unique(np.linspace(0, nref - 1, min(nref, 1000)).astype(int))
    ub = X[keep, 1]
    ub = np.where(np.isfinite(ub) & (ub < 1e8), ub, np.nan)
    inst.mvc = np.column_stack([prob.gridpoints[keep], np.sqrt(np.maximum(ub, 0.0))])
    inst.dense_s = np.linspace(0.0, 1.0, 4001)
    inst.dense_q = path(inst.dense_s)
    return inst


def toppra_problem(inst: MinTimeInstance, grid, backend: str) -> toppra_backend.ToppraProblem:
    """The instance's path and limits as a toppra problem on ``grid`` (constraints built here)."""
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
    )


@dataclass
class MinTimeOutput:
    """What every method's ``solve`` returns: a rest-to-rest motion on the path, or why none."""

    status: str  # ok | infeasible | failed
    solver_status: str = ""
    message: str = ""
    duration: float = math.nan
    sample: Callable[[np.ndarray], tuple] | None = None  # t -> (q, q̇, q̈)
    phase: np.ndarray | None = None  # (K, 2) (s, ṡ) of the solution's own grid
    iterations: float | None = None
    objective: float | None = None


def on_path(inst: MinTimeInstance, law) -> Callable:
    """``t -> (q, q̇, q̈)`` of the motion along the instance's path under time law ``law``."""
    return lambda t: joint_motion(inst.path, law, t)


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
        gridpoints=1000,
    ),
    "planar2r_spline": dict(robot="planar2r", waypoints=PLANAR_PATH, torque_scale=0.8),
    "planar2r_accel": dict(
        robot="planar2r", waypoints=PLANAR_PATH, torque_scale=0.8, acceleration_limit=[6.0, 8.0]
    ),
    # arm held horizontal at the start (gravity loads ≈ 19.6 / 4.9 N·m) with 3 N·m limits
    "planar2r_infeasible": dict(
        robot="planar2r", waypoints=[[0.0, 0.0], [0.6, -0.3]], torque_scale=0.1, gridpoints=100
    ),
    # acceleration limits only, straight joint-space line (3-4-5 is +20.1 %, seed 5.4)
    "panda_line_accel": dict(
        robot="panda",
        velocity_scale=0.0,
        acceleration_limit=PANDA_ACC,
        waypoints=[_panda_path()[0], _panda_path()[2]],
        gridpoints=1000,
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
GRID_SWEEP = (50, 100, 200, 500, 1000, 2000)
for _n in GRID_SWEEP:
    INSTANCES[f"panda_grid{_n}"] = dict(INSTANCES["panda_spline"], gridpoints=_n)
