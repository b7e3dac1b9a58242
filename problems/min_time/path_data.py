"""Path-domain data of a min_time instance, computed once per grid and shared by every
path-domain method (convex on Ipopt/Clarabel/ECOS, the rest check, the maximum-velocity
curve, the baselines' torque bisection, the jerk SCP).

Along the path q(s) the joint quantities are q̇ = q' ṡ, q̈ = q' s̈ + q'' ṡ²,
q⃛ = q' s⃛ + 3 q'' ṡ s̈ + q''' ṡ³ (seed 5.5 chain rule), and the inverse dynamics of the seed
(3.3, 3.4.4) is τ = m(s) a + c(s) b + g(s) with a = s̈, b = ṡ², m = M(q) q',
c = M(q) q'' + C(q, q') q', g = G(q) (Verscheure et al. 2009, eq. 9).

Every constraint of the second-order problem is one row ``α a + β b ∈ [lo, hi]`` per grid
point and joint; :class:`SecondOrderRows` holds them *normalised by their own limit* (the
acceleration row divided by q̈max_j, the torque row by τmax_j), so that a path scaled by ε
with its limits scaled by ε gives the solvers exactly the same numbers.  :func:`time_scale`
gives the ṡ² scale B that makes the normalised problem O(1) in time as well: the solvers
work in b̃ = b / B, ã = a / B (time in units of 1/√B) and the results are scaled back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class PathCoefficients:
    """q and its path derivatives, and the dynamics coefficients m, c, g, on a grid s.

    Each array is (N, n); m, c, g are None when the instance has no torque limit."""

    s: np.ndarray
    q: np.ndarray
    qs: np.ndarray
    qss: np.ndarray
    qsss: np.ndarray
    m: np.ndarray | None
    c: np.ndarray | None
    g: np.ndarray | None


def rnea_coefficients(robot, q: np.ndarray, qs: np.ndarray, qss: np.ndarray):
    """(m, c, g), each (N, n): m = M q', c = M q'' + C(q, q') q', g = G(q) by three numeric
    RNEA passes per point (pinocchio; τ(q, 0, 0) = g, τ(q, 0, q') = m + g,
    τ(q, q', q'') = c + g)."""
    model, data = robot.model, robot.data
    z = np.zeros(robot.n)
    rnea = pin.rnea
    g = np.array([rnea(model, data, a, z, z) for a in q])
    m = np.array([rnea(model, data, a, z, b) for a, b in zip(q, qs)]) - g
    c = np.array([rnea(model, data, a, b, d) for a, b, d in zip(q, qs, qss)]) - g
    return m, c, g


def path_coefficients(inst, s: np.ndarray) -> PathCoefficients:
    """The coefficients of ``inst`` on grid ``s``, cached on the instance (keyed by the grid's
    bytes): built once, whichever path-domain method asks first."""
    s = np.ascontiguousarray(s, dtype=float)
    cache = inst.__dict__.setdefault("_coeff_cache", {})
    key = s.tobytes()
    if key not in cache:
        if len(cache) > 8:
            cache.clear()
        q, qs, qss, qsss = (inst.path(s, k) for k in range(4))
        m = c = g = None
        if inst.tau_max is not None:
            m, c, g = rnea_coefficients(inst.robot, q, qs, qss)
        cache[key] = PathCoefficients(s, q, qs, qss, qsss, m, c, g)
    return cache[key]


@dataclass(frozen=True)
class SecondOrderRows:
    """Rows ``alpha[k, r] a + beta[k, r] b ∈ [lo[k, r], hi[k, r]]`` at grid point k, each
    divided by its own limit (dimensionless); ``bmax[k]`` the velocity bound on b = ṡ²
    (inf where none) and ``kind[r]`` 'acc' or 'tau' with ``joint[r]``."""

    alpha: np.ndarray  # (N, r)
    beta: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    bmax: np.ndarray  # (N,)
    kind: tuple[str, ...]
    joint: np.ndarray

    @property
    def count(self) -> int:
        return self.alpha.shape[1]


def second_order_rows(inst, co: PathCoefficients) -> SecondOrderRows:
    """The acceleration (|q' a + q'' b| ≤ q̈max) and torque (|m a + c b + g| ≤ τmax) rows of
    ``inst`` on the grid of ``co``, normalised by their limits, and the velocity bound
    b ≤ min_j (q̇max_j / |q'_j|)²."""
    N, n = co.qs.shape
    al, be, lo, hi, kind, joint = [], [], [], [], [], []
    if inst.qdd_max is not None:
        A = np.asarray(inst.qdd_max, float)
        al.append(co.qs / A), be.append(co.qss / A)
        lo.append(np.full((N, n), -1.0)), hi.append(np.full((N, n), 1.0))
        kind += ["acc"] * n
        joint.append(np.arange(n))
    if inst.tau_max is not None:
        T = np.asarray(inst.tau_max, float)
        al.append(co.m / T), be.append(co.c / T)
        lo.append((-T - co.g) / T), hi.append((T - co.g) / T)
        kind += ["tau"] * n
        joint.append(np.arange(n))
    if al:
        alpha, beta = np.hstack(al), np.hstack(be)
        lo_, hi_ = np.hstack(lo), np.hstack(hi)
        jj = np.concatenate(joint)
    else:
        alpha = beta = lo_ = hi_ = np.zeros((N, 0))
        jj = np.zeros(0, dtype=int)
    if inst.qd_max is not None:
        with np.errstate(divide="ignore"):
            bmax = np.min((np.asarray(inst.qd_max, float) / np.abs(co.qs)) ** 2, axis=1)
    else:
        bmax = np.full(N, np.inf)
    return SecondOrderRows(alpha, beta, lo_, hi_, bmax, tuple(kind), jj)


def time_scale(rows: SecondOrderRows) -> float:
    """A scale B (1/s²) of b = ṡ² from the rows alone: the median over the grid of a bound
    on b at each point (the velocity bound, and 1/(|α| + |β|) for every row, since a and b
    move together over s ∈ [0, 1]); the solvers see b / B = O(1)."""
    with np.errstate(divide="ignore"):
        cap = rows.bmax.copy()
        if rows.count:
            w = np.abs(rows.alpha) + np.abs(rows.beta)
            span = np.minimum(np.abs(rows.lo), np.abs(rows.hi))
            span = np.where(span > 0, span, 1.0)
            cap = np.minimum(cap, np.min(span / w, axis=1))
    cap = cap[np.isfinite(cap) & (cap > 0)]
    B = float(np.median(cap)) if cap.size else 1.0
    return B if math.isfinite(B) and B > 0 else 1.0
