"""Instances of the ``synthesis`` family: the function-generation task (precision points, the
synthesis matrix T and vector b of eq 4.61, the input range to check), its parameters and
built-in instances, and the design every method returns."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.registry import Param
from problems.synthesis import fourbar as fb
from problems.synthesis.reference import References, instance_references

RANK_TOL = 1e-12  # σ_min/σ_max below this: T is treated as singular

PARAMS = (
    Param(
        "pairs",
        "list[list[float]]",
        None,
        "prescribed input–output pairs [[ψ, φ], ...] in degrees; overrides the function task",
    ),
    Param(
        "function",
        "str",
        "log10",
        "target function y = f(x) of the function task",
        choices=tuple(fb.FUNCTIONS),
    ),
    Param(
        "x_range",
        "list[float]",
        None,
        "[x0, x1] of the function task (default: the function's classic range)",
    ),
    Param("psi_range_deg", "list[float]", [45.0, 90.0], "input range [start, span] in degrees"),
    Param("phi_range_deg", "list[float]", [135.0, 90.0], "output range [start, span] in degrees"),
    Param(
        "points", "int", 50, "number m of precision points of the function task", min=3, max=100000
    ),
    Param(
        "spacing",
        "str",
        "uniform",
        "precision-point spacing in x",
        choices=("uniform", "chebyshev"),
    ),
    Param(
        "tolerance_deg",
        "float",
        5.0,
        "success: largest structural error at the task points, degrees",
        min=0.0,
    ),
    Param(
        "check_points",
        "int",
        721,
        "ψ samples over the input range for the assembly and transmission checks",
        min=2,
        max=100000,
    ),
)

CLASSIC = ("log10", "sin", "square", "exp", "reciprocal")


def _classic_instances() -> dict[str, dict]:
    out: dict[str, dict] = {}
    for f in CLASSIC:
        out[f"{f}_m3"] = {"function": f, "points": 3, "spacing": "chebyshev", "tolerance_deg": 1e-6}
        for m in (10, 50, 200):
            out[f"{f}_m{m}"] = {"function": f, "points": m, "spacing": "uniform"}
    return out


#: pairs read (to 0.1°) off a Grashof crank-rocker a = (1, 0.4, 1.2, 0.9), ψ = 30°…165°:
#: a least-squares task whose answer has k2, k3 > 0 (no qp_ls bound active).
CRANK_ROCKER_PAIRS = [
    [30.0, 65.4],
    [45.0, 67.0],
    [60.0, 71.3],
    [75.0, 77.3],
    [90.0, 84.1],
    [105.0, 91.2],
    [120.0, 98.3],
    [135.0, 105.2],
    [150.0, 111.5],
    [165.0, 117.1],
]

INSTANCES: dict[str, dict] = {
    **_classic_instances(),
    "crank_rocker_pairs": {"pairs": CRANK_ROCKER_PAIRS, "tolerance_deg": 0.2},
}


def validate(p: dict) -> None:
    """Raise ValueError for pairs or function tasks that cannot make an instance."""
    if p["pairs"] is not None:
        if len(p["pairs"][0]) != 2:
            raise ValueError("each entry of 'pairs' must be [psi_deg, phi_deg]")
        if len(p["pairs"]) < 3:
            raise ValueError("'pairs' needs at least 3 pairs (3 unknowns k1, k2, k3)")
        return
    f = fb.FUNCTIONS[p["function"]][0]
    xr = p["x_range"] if p["x_range"] is not None else fb.FUNCTIONS[p["function"]][1]
    if len(xr) != 2 or not xr[0] < xr[1]:
        raise ValueError("'x_range' must be [x0, x1] with x0 < x1")
    for name in ("psi_range_deg", "phi_range_deg"):
        if len(p[name]) != 2 or p[name][1] == 0:
            raise ValueError(f"'{name}' must be [start, span] with a non-zero span")
    with np.errstate(all="ignore"):
        y = f(np.linspace(xr[0], xr[1], 201))
    if not np.isfinite(y).all():
        raise ValueError(f"function {p['function']} is not finite on x_range {list(xr)}")
    if y[0] == y[-1]:
        raise ValueError(f"function {p['function']} has f(x0) = f(x1) on {list(xr)}: no φ range")


@dataclass
class SynthesisInstance:
    """The synthesis task: precision points, synthesis matrix and the input range to check."""

    psi: np.ndarray  # task ψ_k (rad)
    phi: np.ndarray  # prescribed φ̄_k (rad)
    T: np.ndarray
    b: np.ndarray
    psi_check: np.ndarray  # fine ψ grid over the whole input range (rad)
    phi_target: Any  # φ̄(ψ) callable for a function task, else None
    tolerance_deg: float
    sv: np.ndarray  # singular values of T
    k_lstsq: np.ndarray | None  # numpy.linalg.lstsq reference (None if T is singular)
    #: exact least-squares optima, unbounded and per qp_ls box (problems/synthesis/reference.py)
    refs: References | None = None

    @property
    def m(self) -> int:
        return len(self.psi)

    @property
    def singular(self) -> bool:
        return not (self.sv.size == 3 and self.sv[-1] > RANK_TOL * self.sv[0])

    @property
    def cond(self) -> float:
        return float(self.sv[0] / self.sv[-1]) if self.sv[-1] > 0 else math.inf

    @property
    def psi_range(self) -> tuple[float, float]:
        return float(self.psi_check[0]), float(self.psi_check[-1])


def build(p: dict) -> SynthesisInstance:
    """Precision points of the pairs or the function task, T and b, and T's singular values."""
    if p["pairs"] is not None:
        arr = np.radians(np.asarray(p["pairs"], float))
        psi, phi, target = arr[:, 0], arr[:, 1], None
        lo, hi = psi.min(), psi.max()
    else:
        xr = p["x_range"] if p["x_range"] is not None else fb.FUNCTIONS[p["function"]][1]
        psi_of, phi_of, target = fb.function_map(
            p["function"], xr, p["psi_range_deg"], p["phi_range_deg"]
        )
        x = fb.spacing_points(xr[0], xr[1], p["points"], p["spacing"])
        psi, phi = psi_of(x), phi_of(x)
        ends = psi_of(np.array(xr, float))
        lo, hi = ends.min(), ends.max()
    T, b = fb.synthesis_matrix(psi, phi)
    sv = np.linalg.svd(T, compute_uv=False)
    task = SynthesisInstance(
        psi, phi, T, b, np.linspace(lo, hi, p["check_points"]), target, p["tolerance_deg"], sv, None
    )
    if not task.singular:
        task.k_lstsq = np.linalg.lstsq(T, b, rcond=None)[0]
        task.refs = instance_references(T, b)  # exact, once per instance; never timed
    return task


@dataclass
class SynthesisOutput:
    """What a method returns: k (or None) and how it was obtained.

    ``problem`` names the problem the method poses, which the verdict ``solved`` checks
    (evaluate): ``"ls"`` the unbounded least squares, ``"box:<orientation>"`` the bounded one
    of ``qp_ls`` (with the QP it gave the backend, ``qp``, and the backend's answer, ``qp_raw``),
    ``"exact"`` the square system Tk = b, ``"nlp"`` the structural-error NLP (``nlp``: its
    definition, problems/synthesis/nlp.py)."""

    k: np.ndarray | None
    failed: str = ""  # non-empty: the method produced no answer, and why
    solver_status: str = ""
    iterations: float | None = None
    notes: list[str] = field(default_factory=list)
    qp_solver_time_s: float = math.nan
    qp_call_time_s: float = math.nan
    problem: str = "ls"
    qp: Any = None  # bench.backends.qp.QP given to the backend
    qp_raw: Any = None  # bench.backends.qp.QPResult as the backend returned it (no residuals)
    nlp: Any = None  # problems.synthesis.nlp.StructuralProblem
    nlp_x: np.ndarray | None = None  # the NLP variables of the kept answer (k, or k and t)
    kept: str = ""  # which candidate a method returned ("NLP", "LS start", "phase 1")
    # NLP methods: did the NLP's own answer improve on its start (a strictly smaller measure than
    # the feasible LS start, or any feasible answer from an infeasible one)? None: not an NLP
    improved: bool | None = None


def singular_message(task: SynthesisInstance) -> str:
    """Why a singular T yields no design."""
    return (
        f"synthesis matrix T is singular (rank < 3, cond(T) = {task.cond:.3g}): the pairs "
        "do not determine k"
    )
