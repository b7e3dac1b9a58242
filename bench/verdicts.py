"""Re-measurements behind the verdict ``solved`` that several families share (docs/verdicts.md).

- :func:`qp_solved`: a QP answer is solved when the suite's residuals (primal, dual, duality
  gap, qpsolvers' conventions, bench/backends/qp.py) are within the preset's tolerance ε — as
  qpbenchmark judges success — *and* its cost agrees with a reference optimum f* within the
  stated bound :func:`qp_cost_tolerance`, the error a KKT point at tolerance ε can have.
- :func:`nlp_kkt`: an NLP answer's constraint violation and stationarity, re-measured from the
  problem's own functions: the multipliers are found by non-negative least squares on the
  near-active constraints (scipy ``nnls``), never taken from the solver.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from bench.backends.qp import QP, QPResult, primal_dual_residuals
from bench.settings import SETTINGS_TOL


def preset_tolerance(settings: str) -> float:
    """ε of an accuracy preset (bench/settings.py ``SETTINGS_TOL``): what ``solved`` asks."""
    return SETTINGS_TOL.get(settings, SETTINGS_TOL["default"])


def qp_cost_tolerance(eps: float, x_ref: np.ndarray, z_ref: np.ndarray, mu: float) -> float:
    """The largest |f(x) − f*| a point with residuals ≤ ε can have on a strongly convex QP
    with box or inequality constraints: ε(1 + ‖x*‖₁ + ‖z*‖₁) + n ε²/(2μ).

    From weak duality with the answer's own multipliers (the upper side: gap + ‖x‖₁ r_d +
    ‖r‖²/(2μ)) and convexity at the optimum (the lower side: ‖z*‖₁ r_p); μ = λ_min(P) > 0.
    """
    n = len(x_ref)
    quad = n * eps * eps / (2.0 * mu) if mu > 0 else math.inf
    return eps * (1.0 + float(np.abs(x_ref).sum()) + float(np.abs(z_ref).sum())) + quad


@dataclass(frozen=True)
class QPVerdict:
    """The suite's residuals of one QP answer and its agreement with the reference."""

    solved: bool
    primal_residual: float
    dual_residual: float
    duality_gap: float
    cost_error: float  # f(x) − f* (signed)
    cost_tolerance: float
    reason: str  # empty when solved, else the first check that failed


def qp_solved(
    qp: QP,
    res: QPResult,
    eps: float,
    f_ref: float,
    x_ref: np.ndarray,
    z_ref: np.ndarray,
    mu: float,
    cost_error: float | None = None,
) -> QPVerdict:
    """Residuals of ``res`` on ``qp`` within ``eps`` and |f(x) − f_ref| within
    :func:`qp_cost_tolerance`. ``cost_error`` may be given when the caller evaluates
    f(x) − f* more accurately (e.g. in exact arithmetic); by default it is computed in floats."""
    ctol = qp_cost_tolerance(eps, x_ref, z_ref, mu)
    nan = math.nan
    if not res.found or res.x is None or not np.isfinite(res.x).all():
        return QPVerdict(False, nan, nan, nan, nan, ctol, f"no answer ({res.status})")
    x = np.asarray(res.x, float)
    rp, rd, gap = primal_dual_residuals(qp, x, res.y, res.z, res.z_box)
    if cost_error is None:
        cost_error = float(0.5 * x @ (qp.P @ x) + qp.q @ x - f_ref)
    checks = (
        (rp <= eps, f"primal residual {rp:.2g} > {eps:g}"),
        (
            rd <= eps,
            f"dual residual {rd:.2g} > {eps:g}"
            if np.isfinite(rd)
            else "no multipliers: dual residual unknown",
        ),
        (gap <= eps, f"duality gap {gap:.2g} > {eps:g}"),
        (
            abs(cost_error) <= ctol,
            f"cost {cost_error:+.2g} from the reference optimum (tolerance {ctol:.2g})",
        ),
    )
    reason = next((why for ok, why in checks if not ok), "")
    return QPVerdict(not reason, rp, rd, gap, float(cost_error), ctol, reason)


@dataclass(frozen=True)
class QPReference:
    """A certified optimum of a QP: x*, f*, every multiplier (equalities, inequalities,
    bounds: what the cost bound's ‖z*‖₁ takes), λ_min(P), and the solver that found it."""

    x: np.ndarray
    f: float
    z: np.ndarray
    mu: float
    solver: str


#: the reference certificate: the suite's residuals of the reference's own primal-dual answer
#: within this, relative to 1 + the data's scale (an optimum up to rounding)
REFERENCE_TOL = 1e-9


def _quadprog_reference(qp: QP) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    """quadprog's own API (Goldfarb–Idnani dual active-set, exact up to rounding on a strictly
    convex QP), no wrapper of this suite: (x, y, z, z_box) in qpsolvers' sign conventions."""
    import quadprog

    n = qp.n
    cols, rhs, parts = [], [], []
    if qp.A is not None and qp.A.shape[0]:
        cols.append(qp.A)
        rhs.append(qp.b)
        parts.append(("y", qp.A.shape[0], -1.0, None))
    meq = qp.A.shape[0] if qp.A is not None else 0
    if qp.G is not None and qp.G.shape[0]:
        cols.append(-qp.G)
        rhs.append(-qp.h)
        parts.append(("z", qp.G.shape[0], 1.0, None))
    eye = np.eye(n)
    for bound, sign in ((qp.lb, 1.0), (qp.ub, -1.0)):
        if bound is not None:
            fin = np.flatnonzero(np.isfinite(bound))
            cols.append(sign * eye[fin])
            rhs.append(sign * bound[fin])
            parts.append(("box", len(fin), -sign, fin))
    P, a = np.asarray(qp.P, float), -np.asarray(qp.q, float)
    if cols:
        C = np.vstack(cols).T
        x, _, _, _, lag, _ = quadprog.solve_qp(P, a, C, np.concatenate(rhs), meq)
    else:
        x, lag = quadprog.solve_qp(P, a)[0], np.zeros(0)
    y, z, zb = None, np.zeros(0), np.zeros(n)
    i = 0
    for kind, k, sign, fin in parts:
        seg = lag[i : i + k]
        i += k
        if kind == "y":
            y = sign * seg
        elif kind == "z":
            z = sign * seg
        else:
            zb[fin] += sign * seg
    return x, y, z, zb


def qp_reference(qp: QP, avoid: str = "") -> QPReference | None:
    """The optimum of ``qp`` from a solver independent of the method's (``avoid``: the
    backend name the method used): quadprog's own API, else Clarabel at high accuracy
    (through qpsolvers) — whichever comes first that is not the method's own solver and whose
    answer the suite certifies (its residuals, primal, dual and gap, ≤ REFERENCE_TOL × (1 +
    the data's scale)). None when no solver gives a certified optimum."""
    import qpsolvers

    scale = 1.0 + max(
        float(np.abs(a).max()) if a is not None and np.size(a) else 0.0
        for a in (qp.q, qp.h, qp.b, np.where(np.isfinite(qp.lb), qp.lb, 0) if qp.lb is not None
                  else None, np.where(np.isfinite(qp.ub), qp.ub, 0) if qp.ub is not None
                  else None)
    )  # fmt: skip
    tried = []
    if "quadprog" not in avoid:
        tried.append("quadprog")
    if "clarabel" not in avoid:
        tried.append("clarabel")
    for name in tried:
        try:
            if name == "quadprog":
                x, y, z, zb = _quadprog_reference(qp)
            else:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    sol = qpsolvers.solve_problem(
                        qpsolvers.Problem(qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub),
                        solver="clarabel",
                        tol_gap_abs=1e-12,
                        tol_gap_rel=1e-12,
                        tol_feas=1e-12,
                    )
                if sol.x is None:
                    continue
                x, y, z, zb = sol.x, sol.y, sol.z, sol.z_box
        except Exception:  # noqa: BLE001, S112 - the next solver is tried
            continue
        rp, rd, gap = primal_dual_residuals(qp, x, y, z, zb)
        if max(rp, rd, gap) <= REFERENCE_TOL * scale:
            mults = [np.ravel(v) for v in (y, z, zb) if v is not None]
            mu = float(np.linalg.eigvalsh(np.asarray(qp.P, float))[0])
            f = float(0.5 * x @ (qp.P @ x) + qp.q @ x)
            return QPReference(np.asarray(x, float), f, np.concatenate(mults), mu, name)
    return None


@dataclass(frozen=True)
class KKT:
    """Constraint violation (absolute, in the constraints' units) and stationarity
    ‖∇f + Σ λᵢ∇cᵢ‖∞ / max(1, ‖∇f‖∞) with 0 ≤ λᵢ ≤ κ/sᵢ fitted on the near-active constraints
    (:func:`nlp_kkt`); ``active`` counts them."""

    violation: float
    stationarity: float
    active: int


#: the solvers of the multiplier fit, in order: PIQP (a proximal interior-point method, which
#: takes the semidefinite least-squares QP and reaches ~1e-13 on it), Clarabel if PIQP fails
_FIT_SOLVERS = (
    (
        "piqp",
        {
            "eps_abs": 1e-14,
            "eps_rel": 1e-14,
            "eps_duality_gap_abs": 1e-14,
            "eps_duality_gap_rel": 1e-14,
        },
    ),
    ("clarabel", {"tol_gap_abs": 1e-14, "tol_gap_rel": 1e-14, "tol_feas": 1e-14, "max_iter": 500}),
)


#: fits with at most this many multipliers go to scipy's exact bounded-variable least squares
#: (its active-set iterations grow fast: ~1 s at 300, minutes at 1000); larger ones to the QP
EXACT_FIT_MAX = 400


def _bounded_lsq(A, b: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """argmin ‖Aλ + b‖₂ over 0 ≤ λ ≤ ub (ub may be inf), A sparse (n × m): the sparse QP
    min ½‖r‖² s.t. Aλ − r = −b, 0 ≤ λ ≤ ub (b scaled to ‖b‖∞ = 1), by each of
    ``_FIT_SOLVERS``, keeping the best fit of their answers and λ = 0 (a solver that stops
    short never makes the fit worse than no multiplier at all). The λ returned is within the
    bounds, so an inexact fit can only make a KKT point look less stationary, never let a
    point that is none pass."""
    import qpsolvers
    from scipy import sparse

    A = sparse.csc_matrix(A)
    n, m = A.shape
    beta = float(np.abs(b).max())
    if m == 0 or beta == 0.0:
        return np.zeros(m)
    if m <= EXACT_FIT_MAX:  # small: scipy's bounded-variable least squares, an exact active set
        from scipy.optimize import lsq_linear

        res = lsq_linear(A.toarray(), -b, bounds=(np.zeros(m), ub), method="bvls", tol=1e-15)
        return np.clip(res.x, 0.0, ub)
    P = sparse.block_diag([sparse.csc_matrix((m, m)), sparse.eye(n)], format="csc")
    Aeq = sparse.hstack([A, -sparse.eye(n)], format="csc")
    lb = np.r_[np.zeros(m), np.full(n, -np.inf)]
    up = np.r_[ub / beta, np.full(n, np.inf)]
    prob = qpsolvers.Problem(P, np.zeros(m + n), None, None, Aeq, -b / beta, lb, up)
    best, fit = np.zeros(m), float(np.linalg.norm(b))
    for solver, opts in _FIT_SOLVERS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                sol = qpsolvers.solve_problem(prob, solver=solver, **opts)
            except Exception:  # noqa: BLE001, S112 - the next solver is tried
                continue
        if sol.x is None or not np.isfinite(sol.x).all():
            continue
        lam = np.clip(sol.x[:m] * beta, 0.0, ub)
        f = float(np.linalg.norm(A @ lam + b))
        if f < fit:
            best, fit = lam, f
        if sol.found and fit <= 1e-12 * beta:
            break
    return best


def nlp_kkt(
    x: np.ndarray,
    grad_f: np.ndarray,
    g: np.ndarray,
    jac_g,
    lbx: np.ndarray,
    ubx: np.ndarray,
    lbg: np.ndarray,
    ubg: np.ndarray,
    active_tol: float,
    complementarity: float | None = None,
) -> KKT:
    """KKT re-measurement of min f(x) s.t. lbg ≤ g(x) ≤ ubg, lbx ≤ x ≤ ubx at ``x``
    (docs/verdicts.md): the ε-KKT conditions with multipliers fitted by the suite.

    A bound within ``active_tol`` (√ε) of the value is active (both sides of a range narrower
    than that count, each with its own multiplier); its outward normal (∇c for an upper bound,
    −∇c for a lower one) enters the fit min ‖∇f + Nᵀλ‖ over 0 ≤ λᵢ ≤ κ/sᵢ, sᵢ the bound's slack
    and κ = ``complementarity`` (default active_tol² = ε): approximate complementarity
    λᵢsᵢ ≤ κ, as an interior-point solver's own test (Ipopt's ``compl_inf_tol``). Without that
    cap a constraint a little inside its bound would take any multiplier, and on an NLP whose
    constraint ranges are narrower than √ε (a tracking tube of 1e-3 m) every point would pass.
    An equality, or a bound met to within 1e-6 κ or passed, is uncapped. The fit:
    :func:`_bounded_lsq`. ``jac_g`` is dense (m × n) or
    a scipy sparse matrix. The solver's multipliers are not used.
    """
    from scipy import sparse

    kappa = active_tol**2 if complementarity is None else complementarity
    x, g = np.asarray(x, float).ravel(), np.asarray(g, float).ravel()
    n, m = len(x), len(g)
    J = (
        sparse.csr_matrix(jac_g)
        if sparse.issparse(jac_g)
        else sparse.csr_matrix(np.atleast_2d(np.asarray(jac_g, float)).reshape(m, n))
    )
    lo = np.r_[np.asarray(lbx, float), np.asarray(lbg, float)]
    hi = np.r_[np.asarray(ubx, float), np.asarray(ubg, float)]
    val = np.r_[x, g]
    viol = max(0.0, float(np.max(lo - val, initial=0.0)), float(np.max(val - hi, initial=0.0)))
    Jall = sparse.vstack([sparse.identity(n, format="csr"), J], format="csr")
    with np.errstate(invalid="ignore"):
        s_up, s_dn = hi - val, val - lo
        up = np.flatnonzero(np.isfinite(hi) & (s_up <= active_tol))
        dn = np.flatnonzero(np.isfinite(lo) & (s_dn <= active_tol))
    N = sparse.vstack([Jall[up], -Jall[dn]], format="csr")
    slack = np.r_[s_up[up], s_dn[dn]]
    equal = np.r_[(lo == hi)[up], (lo == hi)[dn]]
    with np.errstate(divide="ignore"):
        # a bound met to within 1e-6 κ (rounding: slacks of 1e-18) is active outright, uncapped
        cap = np.where(equal | (slack <= 1e-6 * kappa), np.inf, kappa / np.maximum(slack, 1e-300))
    gf = np.asarray(grad_f, float).ravel()
    scale = max(1.0, float(np.abs(gf).max()))
    r = gf
    if N.shape[0]:
        lam = np.clip(_bounded_lsq(N.T, gf, cap), 0.0, cap)
        r = gf + N.T @ lam
    return KKT(viol, float(np.abs(r).max()) / scale, int(N.shape[0]))
