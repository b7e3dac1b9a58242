"""Instances of the ``ik_targets`` family: parameters, the seeded targets, initial guesses and
restart configurations (drawn once at build time, identical for every method), the output
every method returns, and the built-in instances."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bench.registry import Param
from problems.kinematics import fk_function
from problems.robots import Robot, load_robot

ROBOTS = ("planar3r", "puma560", "panda", "ur5", "iiwa14")

PARAMS = (
    Param("robot", "robot", "panda", "robot: a name or a [[robot]] table (problems/robots/)"),
    Param("targets", "int", 100, "number of seeded random reachable target poses", min=1),
    Param("seed", "int", 0, "seed of targets, initial guesses and restart configurations", min=0),
    Param(
        "tolerance",
        "float|list[float]",
        1e-6,
        "success tolerance: one number or [position m, orientation rad]",
        min=1e-15,
    ),
    Param(
        "restarts",
        "int",
        100,
        "random restarts allowed after the initial attempt",
        min=0,
        max=1000,
    ),
    Param("max_iter", "int", 30, "iterations per attempt (every method)", min=1, max=10000),
    Param(
        "initial",
        "str",
        "random",
        "initial guess: a seeded random q per target, or the robot's nominal q",
        choices=("random", "nominal"),
    ),
    Param(
        "time_budget",
        "float",
        0.005,
        "time budget per pose, s (TRAC-IK's timeout; default its 5 ms): a target is a success "
        "only if its answer came within it, for every method; ours start no iteration after "
        "it (rtb's C++ restart loop cannot be stopped)",
        min=1e-6,
    ),
    Param(
        "stop_test",
        "str",
        "per_component",
        "convergence test of the iterative methods: ‖e_p‖ ≤ tol_p and ‖e_o‖ ≤ tol_o, or "
        "'combined' ‖e‖² < min(tol)² (roboticstoolbox ik_LM's E < ½·min(tol)²; parity runs)",
        choices=("per_component", "combined"),
    ),
    Param(
        "pass_rate",
        "float",
        0.999,
        "a case succeeds when this share of targets is solved",
        min=0.0,
        max=1.0,
    ),
)


def _tolerances(tol) -> tuple[float, float]:
    if isinstance(tol, list):
        if len(tol) != 2:
            raise ValueError("tolerance must be one number or [position m, orientation rad].")
        return float(tol[0]), float(tol[1])
    return float(tol), float(tol)


def validate(p: dict) -> None:
    """Any robot the suite loads: the task is the full pose (planar: x, y, φ; spatial: 6-D) of
    targets made by FK of configurations inside the limits, so every target is reachable
    whatever the number of joints — with fewer joints than pose components (a 5-DoF arm such
    as so100, a 3-DoF leg) the IK is an over-determined, consistent least-squares problem with
    isolated solutions, which every method (peers included) solves on the same pose task.
    Tolerances positive; storage bounded."""
    load_robot(p["robot"])
    tp, tr = _tolerances(p["tolerance"])
    if not (tp > 0 and tr > 0):
        raise ValueError("tolerance must be positive (position m, orientation rad).")
    if p["targets"] * (p["restarts"] + 2) > 2_000_000:
        raise ValueError("targets × restarts is too large (at most 2e6 stored configurations).")


@dataclass
class IkTargetsInstance:
    """Targets, the configurations they were made from, and every method's starting points."""

    robot: Robot
    planar: bool
    targets: np.ndarray  # (N, 4, 4)
    q_true: np.ndarray  # (N, n) the configurations the targets were made from
    q0: np.ndarray  # (N, n) initial guess of every method
    q_restart: np.ndarray  # (N, R, n) restart configurations, identical for every method
    tol_pos: float
    tol_rot: float
    max_iter: int
    pass_rate: float
    revolute: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    time_budget: float = 0.005  # s per pose
    combined_stop: bool = False  # stop test ‖e‖² < min(tol)² instead of per component

    @property
    def budget_ns(self) -> int:
        return round(self.time_budget * 1e9)

    @property
    def n_targets(self) -> int:
        return len(self.targets)


@dataclass
class IkTargetsOutput:
    """What every method's ``solve`` returns: one answer and its cost per target."""

    q: np.ndarray  # (N, n) returned configurations
    time_s: np.ndarray  # (N,)
    iterations: np.ndarray  # (N,) summed over attempts
    restarts: np.ndarray  # (N,) restarts used (0 = solved from the initial guess)
    claimed: np.ndarray  # (N,) the method's own success flag
    qp_solver_time_s: float = math.nan
    qp_call_time_s: float = math.nan
    solver_status: str = ""
    counts_known: bool = True  # False: iterations/restarts not reported (a peer's internals)
    build_time_s: float = math.nan  # code generation + compilation done in prepare (setup)


def build(p: dict) -> IkTargetsInstance:
    """Seeded targets, initial guesses and restart configurations (same for every method)."""
    r = load_robot(p["robot"])
    fk = fk_function(r.model)
    n, N, R = r.n, p["targets"], p["restarts"]
    rng = np.random.default_rng([p["seed"], 0])
    q_true = np.array([r.random_q(rng) for _ in range(N)]).reshape(N, n)
    targets = np.array([fk(q).copy() for q in q_true]).reshape(N, 4, 4)
    rng0 = np.random.default_rng([p["seed"], 1])
    if p["initial"] == "nominal":
        q0 = np.tile(r.q_nominal, (N, 1))
    else:
        q0 = np.array([r.random_q(rng0) for _ in range(N)]).reshape(N, n)
    rngr = np.random.default_rng([p["seed"], 2])
    span = r.q_max - r.q_min
    q_restart = r.q_min + span * rngr.random((N, R, n))
    tp, tr = _tolerances(p["tolerance"])
    return IkTargetsInstance(
        robot=r,
        planar=bool(r.planar),
        targets=targets,
        q_true=q_true,
        q0=q0,
        q_restart=q_restart,
        tol_pos=tp,
        tol_rot=tr,
        max_iter=p["max_iter"],
        pass_rate=p["pass_rate"],
        revolute=np.array([t == "R" for t in r.joint_types]),
        time_budget=p["time_budget"],
        combined_stop=p["stop_test"] == "combined",
    )


INSTANCES = {f"{r}_{n}": {"robot": r, "targets": n} for r in ROBOTS for n in (100, 1000)}
# small instances for sweeps over every QP backend: 20 targets, a budget of 10 restarts
INSTANCES.update({f"{r}_20": {"robot": r, "targets": 20, "restarts": 10} for r in ROBOTS})
#: the nightly's TRAC-IK comparison (issue 13): 10,000 targets per robot at the suite's
#: tolerance, and at TRAC-IK's published eps 1e-5 (a per-component bound on the twist, so a
#: per-norm tolerance of √3·1e-5: the peer runs with exactly eps = 1e-5, see tracik_peer.py)
TRACIK_ROBOTS = ("panda", "ur5", "iiwa14", "puma560")
EPS5_TOL = math.sqrt(3.0) * 1e-5
INSTANCES.update({f"{r}_10000": {"robot": r, "targets": 10_000} for r in TRACIK_ROBOTS})
#: rtb's ik_LM stop test on both sides (issue 13 §1): the 1,000 targets of {r}_1000 with
#: stop_test = combined, so every method, the peer included, runs exactly rtb's E < ½·min(tol)²
INSTANCES.update(
    {
        f"{r}_1000_combined": {"robot": r, "targets": 1000, "stop_test": "combined"}
        for r in TRACIK_ROBOTS
    }
)
INSTANCES.update(
    {
        f"{r}_10000_eps1e5": {"robot": r, "targets": 10_000, "tolerance": EPS5_TOL}
        for r in TRACIK_ROBOTS
    }
)
