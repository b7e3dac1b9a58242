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
class KKT:
    """Constraint violation (absolute, in the constraints' units) and stationarity
    ‖∇f + Σ λᵢ∇cᵢ‖∞ / max(1, ‖∇f‖∞) with λ ≥ 0 fitted on the near-active constraints."""

    violation: float
    stationarity: float
    active: int


def nlp_kkt(
    x: np.ndarray,
    grad_f: np.ndarray,
    g: np.ndarray,
    jac_g: np.ndarray,
    lbx: np.ndarray,
    ubx: np.ndarray,
    lbg: np.ndarray,
    ubg: np.ndarray,
    active_tol: float,
) -> KKT:
    """KKT re-measurement of min f(x) s.t. lbg ≤ g(x) ≤ ubg, lbx ≤ x ≤ ubx at ``x``.

    A constraint within ``active_tol`` of a bound is active; its outward normal (∇c for an
    upper bound, −∇c for a lower one) enters the fit ∇f + Nᵀλ ≈ 0, λ ≥ 0 (scipy ``nnls``).
    """
    from scipy.optimize import nnls

    x, g = np.asarray(x, float), np.asarray(g, float)
    J = np.atleast_2d(np.asarray(jac_g, float)).reshape(len(g), len(x))
    n = len(x)
    eye = np.eye(n)
    viol = max(
        0.0,
        float(np.max(lbx - x, initial=0.0)),
        float(np.max(x - ubx, initial=0.0)),
        float(np.max(lbg - g, initial=0.0)),
        float(np.max(g - ubg, initial=0.0)),
    )
    normals = []
    for val, lo, hi, grad in ((x, lbx, ubx, eye), (g, lbg, ubg, J)):
        for i in range(len(val)):
            if np.isfinite(hi[i]) and val[i] >= hi[i] - active_tol:
                normals.append(grad[i])
            if np.isfinite(lo[i]) and val[i] <= lo[i] + active_tol:
                normals.append(-grad[i])
    gf = np.asarray(grad_f, float).ravel()
    scale = max(1.0, float(np.abs(gf).max()))
    if normals:
        N = np.array(normals)
        lam, _ = nnls(N.T, -gf)
        r = gf + N.T @ lam
    else:
        r = gf
    return KKT(viol, float(np.abs(r).max()) / scale, len(normals))
