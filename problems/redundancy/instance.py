"""Instances of the ``redundancy`` family: parameters, validation, the built instance and the
joint trajectory every method returns, and the built-in instances.

The path starts at fk(q0) and is sampled on the control grid (problems/paths.py); the task
rows are position (r = 3; planar: x, y) or pose (r = 6; planar: x, y, φ).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from bench.backends.qp import QP
from bench.registry import Param
from problems import paths
from problems.kinematics import clik_path, task_rows
from problems.robots import Robot, load_robot

PARAMS = (
    Param("robot", "robot", "panda", "robot: a name or a [[robot]] table; redundant for the task"),
    Param(
        "task",
        "str",
        "position",
        "tracked task: position (r = 3, planar: x, y) or pose (r = 6, planar: x, y, φ)",
        choices=("position", "pose"),
    ),
    Param(
        "path",
        "str",
        "line",
        "end-effector path shape, starting at fk(q0)",
        choices=("line", "circle"),
    ),
    Param("displacement", "list[float]", [0.3, 0.0, 0.0], "line: end point minus start point (m)"),
    Param("radius", "float", 0.15, "circle: radius (m)", min=1e-4),
    Param("normal", "list[float]", [0.0, 0.0, 1.0], "circle: plane normal"),
    Param("turns", "float", 1.0, "circle: number of turns", min=0.01),
    Param("duration", "float", 5.0, "path duration (s)", min=0.01),
    Param("dt", "float", 0.005, "control period (s)", min=1e-4, max=0.1),
    Param(
        "law", "str", "345", "timing law along the path (seed §5.2)", choices=("345", "constant")
    ),
    Param(
        "rotation",
        "list[float]",
        [0.0, 0.0, 0.0],
        "line: the tool's end orientation relative to its start, an axis-angle vector r (rad, "
        "base frame): R(s) = exp(s r) R₀ along the path's arc parameter s (0: fixed "
        "orientation, the only one a circle has)",
    ),
    Param("q0", "list[float]", None, "start configuration (default: the robot's q_nominal)"),
    Param(
        "qd_scale",
        "float",
        1.0,
        "fraction of the robot's joint velocity limits to enforce",
        min=1e-3,
        max=1.0,
    ),
    Param("tol_pos", "float", 1e-3, "success: max position tracking error (m)", min=0.0),
    Param("tol_rot", "float", 1e-3, "success: max orientation tracking error (rad)", min=0.0),
    Param(
        "tol_limit",
        "float",
        1e-6,
        "success: the largest excess over a joint's position limit (rad, m) or velocity limit "
        "(rad/s, m/s) that still meets the task, whatever the solver preset",
        min=0.0,
    ),
)


def validate(p: dict) -> None:
    """Raise ValueError for parameters that cannot make an instance (no redundancy left, a q0
    outside the limits, an unstable error loop)."""
    r = load_robot(p["robot"])
    rows = task_rows(p["task"], r.planar)
    if len(rows) >= r.n:
        raise ValueError(
            f"task '{p['task']}' (r = {len(rows)}) leaves robot {r.name} "
            f"(n = {r.n}) no redundancy; choose a smaller task or another robot"
        )
    if not r.has_velocity_limits:
        raise ValueError(
            f"robot {r.name} has no velocity limit on every joint (qd_scale × qd_max is "
            "enforced): give qd_max in its [[robot]] table"
        )
    if p["q0"] is not None and len(p["q0"]) != r.n:
        raise ValueError(f"q0 must have {r.n} values for robot {r.name}, got {len(p['q0'])}")
    if p["q0"] is not None and not r.within_limits(p["q0"]):
        raise ValueError(f"q0: {r.limit_violation(p['q0'])} (robot {r.name})")
    if len(p["displacement"]) != 3 or len(p["normal"]) != 3 or len(p["rotation"]) != 3:
        raise ValueError("displacement, normal and rotation must have 3 values each")
    if p["path"] == "circle" and any(p["rotation"]):
        raise ValueError("rotation applies to a line; a circle keeps the start orientation")
    if p["path"] == "circle" and np.linalg.norm(p["normal"]) == 0.0:
        raise ValueError("normal must be a non-zero vector")
    if round(p["duration"] / p["dt"]) < 2:
        raise ValueError("duration/dt must give at least 2 steps")
    _check_reachable(p, r)


#: samples of the up-front reachability check and its IK tolerance (a share of the tolerance)
REACH_SAMPLES = 100
REACH_TOL = 1e-3


def _check_reachable(p: dict, r: Robot) -> None:
    """ValueError unless closed-loop IK follows the whole path from q0 (REACH_SAMPLES samples,
    each converged to REACH_TOL × the tolerance on the task rows, joint limits not imposed):
    a path that leaves the workspace is bad input, found before anything runs."""
    rows = task_rows(p["task"], r.planar)
    q0 = r.q_nominal.copy() if p["q0"] is None else np.asarray(p["q0"], float)
    sp = sample_path(p, r, q0, p["duration"] / (REACH_SAMPLES - 1))
    tol = REACH_TOL * min(p["tol_pos"], p["tol_rot"] if any(i >= 3 for i in rows) else math.inf)
    res = clik_path(r.model, rows, sp.p, sp.R, q0, max(tol, 1e-12))
    if res.failed_at is not None:
        k = res.failed_at
        x = ", ".join(f"{v:.3f}" for v in sp.p[k])
        raise ValueError(
            f"the path is out of reach of robot {r.name}: closed-loop IK from q0 stops at "
            f"t = {sp.t[k]:.3g} s of {p['duration']:g} s (point [{x}] m, residual "
            f"{res.residual[k]:.2g}); shorten 'displacement' / 'radius' or move 'q0'"
        )


@dataclass
class RedundancyInstance:
    """A built instance: robot, task rows, sampled path, start and the limits enforced."""

    params: dict
    robot: Robot
    rows: tuple[int, ...]
    path: paths.SampledPath
    q0: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    v_des: np.ndarray  # (T, r) desired task velocity (feed-forward)
    pinv_w_mean: float | None = None  # mean w of the pinv run (the baseline), filled by evaluate
    scales: object | None = None  # the instance's scales (scales.py), filled on first use
    solved_cache: dict = field(default_factory=dict)  # evaluate's verdicts of repeated runs

    @property
    def dt(self) -> float:
        return float(self.params["dt"])

    @property
    def orient(self) -> bool:
        return any(r >= 3 for r in self.rows)


@dataclass
class RedundancyOutput:
    """What every method's ``solve`` returns: the joint trajectory on its time grid."""

    t: np.ndarray
    q: np.ndarray  # (T, n) states
    step_ns: np.ndarray | None = None  # (T-1,) per control step
    qp_solver_s: float = math.nan
    qp_call_s: float = math.nan
    iterations: float | None = None
    slack_steps: int = 0
    failed_at: int | None = None
    fail_msg: str = ""
    solver_status: str = ""
    objective: float | None = None
    note: str = ""
    # what ``solved`` is computed from (evaluate.py): each step's QP as the method posed it and
    # the solver's primal-dual answer, a sequence of StepQP (per-step QP methods and pink) ...
    step_qps: Sequence[StepQP] | None = None
    # ... or the NLP's own constraints re-measured (nlp_path)
    nlp: NLPCheck | None = None
    # the per-step split of the step time (ns) and the code generation time (s) of qp_tube
    kin_ns: np.ndarray | None = None
    build_ns: np.ndarray | None = None
    qp_ns: np.ndarray | None = None
    codegen_s: float = math.nan


@dataclass
class StepQP:
    """One control step's QP in the suite's form (bench/backends/qp.py) with the solver's
    primal-dual answer x, y (equalities), z (inequalities), z_box (bounds)."""

    qp: QP
    x: np.ndarray
    y: np.ndarray | None
    z: np.ndarray | None
    z_box: np.ndarray | None


@dataclass
class NLPCheck:
    """What the suite re-measures of ``nlp_path``'s answer: the control samples of its knots
    and of its interior check points, the half-widths ε of the tracking box per row, the
    per-interval joint speed bound (rad/s), the solver's answer as returned (never clipped)
    and the NLP itself, whose ``kkt(x, active_tol)`` re-measures feasibility and stationarity
    on the NLP's own functions (problems/redundancy/nlp.py ``PathNLP``)."""

    knots: np.ndarray  # path sample indices of the knots
    points: np.ndarray  # path sample indices where the tracking box is imposed
    eps: np.ndarray  # (r,) half-widths of the box (m or rad)
    qd_bound: np.ndarray  # (n,) speed bound of every interval
    x: np.ndarray  # the solver's answer, the knots stacked (N·n,)
    problem: Any  # the NLP posed (``PathNLP``): what ``solved`` is re-measured on


def sample_path(p: dict, robot: Robot, q0: np.ndarray, dt: float) -> paths.SampledPath:
    """The instance's path from fk(q0), sampled every ``dt`` seconds."""
    T0 = robot.fk(q0)
    p0, R0 = T0[:3, 3], T0[:3, :3]
    if p["path"] == "line":
        sp = paths.line(
            p0, p0 + np.asarray(p["displacement"]), p["duration"], dt, R0=R0, law=p["law"]
        )
        rot = np.asarray(p["rotation"], float)
        if any(rot):  # R(s) = exp(s r) R0, ω = ṡ r (base frame)
            s, ds = paths.timing_law(sp.t, p["duration"], p["law"])
            sp.R = np.array([pin.exp3(si * rot) @ R0 for si in s])
            sp.w = ds[:, None] * rot[None, :]
        return sp
    sp = paths.circle(
        np.zeros(3),
        p["radius"],
        p["normal"],
        p["duration"],
        dt,
        turns=p["turns"],
        R0=R0,
        law=p["law"],
    )
    sp.p += p0 - sp.p[0]
    return sp


def build(p: dict) -> RedundancyInstance:
    """Sample the path from fk(q0) on the control grid; the desired task velocity on its rows."""
    r = load_robot(p["robot"])
    rows = task_rows(p["task"], r.planar)
    q0 = r.q_nominal.copy() if p["q0"] is None else np.asarray(p["q0"], float)
    sp = sample_path(p, r, q0, p["dt"])
    v6 = np.hstack((sp.v, sp.w))
    return RedundancyInstance(
        p,
        r,
        rows,
        sp,
        q0,
        r.q_min.copy(),
        r.q_max.copy(),
        r.qd_max * p["qd_scale"],
        v_des=np.ascontiguousarray(v6[:, list(rows)]),
    )


def tube_bounds(inst: RedundancyInstance, tube: float) -> np.ndarray:
    """Per-row half-width ε of a tracking box inside the instance's tolerance ball (m or rad):
    ``tube`` × tolerance / sqrt(rows of that kind), so that |e_row| ≤ ε on every row keeps the
    position (orientation) error norm within ``tube`` × tol_pos (tol_rot)."""
    pos = [i for i in inst.rows if i < 3]
    rot = [i for i in inst.rows if i >= 3]
    p = inst.params
    eps_p = tube * p["tol_pos"] / math.sqrt(max(len(pos), 1))
    eps_r = tube * p["tol_rot"] / math.sqrt(max(len(rot), 1))
    return np.array([eps_p if i < 3 else eps_r for i in inst.rows])


# Start configurations and paths picked (seeded search, scripts/bench_redundancy.py --help) so
# that the minimum-norm baseline stays at, or drifts to, low manipulability or a joint limit.
INSTANCES = {
    # pinv runs into the joint-3 limit (−2.8 rad) on the second turn; the others do not
    "planar3r_circle": {
        "robot": "planar3r",
        "task": "position",
        "path": "circle",
        "radius": 0.5,
        "turns": 2.0,
        "q0": [0.2, 0.3, 2.4],
        "duration": 8.0,
        "dt": 0.005,
    },
    "planar3r_line": {
        "robot": "planar3r",
        "task": "position",
        "path": "line",
        "q0": [0.2, 2.2, 0.4],
        "displacement": [0.8, 0.6, 0.0],
        "duration": 5.0,
        "dt": 0.01,
    },
    # pinv keeps the poor start posture (w ≈ 0.085) all along
    "panda_line": {
        "robot": "panda",
        "task": "position",
        "path": "line",
        "q0": [0.764, -0.274, -1.48, -1.105, 0.103, 1.367, -0.057],
        "displacement": [-0.023, 0.139, 0.265],
        "duration": 5.0,
        "dt": 0.005,
    },
    # gradient projection pushes joint 6 past its limit; the QP's damper holds it
    "panda_limits": {
        "robot": "panda",
        "task": "position",
        "path": "line",
        "q0": [-0.387, -0.744, -1.66, -1.402, -0.817, 2.321, -1.219],
        "displacement": [0.15, 0.072, -0.25],
        "duration": 5.0,
        "dt": 0.002,
    },
    "panda_pose_line": {
        "robot": "panda",
        "task": "pose",
        "path": "line",
        "q0": [-1.304, -0.256, -2.004, -2.07, -0.32, 0.828, 0.54],
        "displacement": [0.007, -0.292, 0.068],
        "duration": 6.0,
        "dt": 0.005,
    },
    "iiwa14_line": {
        "robot": "iiwa14",
        "task": "position",
        "path": "line",
        "q0": [-0.99, -0.591, 1.305, -1.197, 0.416, 0.67, -1.335],
        "displacement": [0.234, 0.085, -0.167],
        "duration": 5.0,
        "dt": 0.001,
    },
    "iiwa14_pose_line": {
        "robot": "iiwa14",
        "task": "pose",
        "path": "line",
        "q0": [-1.328, 0.724, 1.048, 0.196, 1.749, -0.863, 1.5],
        "displacement": [0.084, 0.136, -0.254],
        "duration": 5.0,
        "dt": 0.005,
    },
}
# the same at a 10 ms period (the small panda case of the every-backend sweeps)
INSTANCES["panda_line_coarse"] = {**INSTANCES["panda_line"], "dt": 0.01}
