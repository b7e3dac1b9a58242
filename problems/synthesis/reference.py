"""The reference solutions the ``synthesis`` verdict ``solved`` compares with: the least-squares
design k* = argmin ½‖Tk − b‖² (seed 4.66–4.71), unbounded and within the box of method
``qp_ls``, solved *exactly* — in rational arithmetic on the instance's floating-point T and b,
the bounded one by enumerating every active set of the box (3³ = 27 for k ∈ ℝ³) and keeping
the one whose KKT conditions hold exactly.  Computed once per instance at build time (never
timed) and independent of every solver the suite benchmarks (docs/verdicts.md).

The QP form is the one the backends receive (bench/backends/qp.py, ``ls_to_qp``):
f(k) = ½kᵀPk + qᵀk with P = TᵀT, q = −Tᵀb, i.e. f = ½‖Tk − b‖² − ½‖b‖².
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

K_MIN, K_MAX = 1e-2, 1e2  # |k2|, |k3| in [K_MIN, K_MAX]: link lengths a2, a4 in [0.01, 100]·a1

#: the box of ``qp_ls`` per orientation parameter value (``auto`` depends on the task)
ORIENTATIONS = ("task", "auto")


def qp_bounds(orientation_sign: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box on k: |k1| ≤ K_MAX; k2, k3 of the given sign with |k| in [K_MIN, K_MAX].

    a2 = 1/k2 and a4 = 1/k3 are then finite and non-zero; a3 is real wherever the linkage
    assembles (4.58 makes a3² a squared norm), which evaluate checks.
    """
    lb = np.array([-K_MAX, K_MIN, K_MIN])
    ub = np.array([K_MAX, K_MAX, K_MAX])
    lo = np.where(orientation_sign > 0, lb, -ub)
    hi = np.where(orientation_sign > 0, ub, -lb)
    lo[0], hi[0] = -K_MAX, K_MAX
    return lo, hi


def orientation_sign(orientation: str, k_lstsq: np.ndarray | None) -> np.ndarray:
    """Signs of (k1, k2, k3) the box of ``qp_ls`` keeps: ``task`` k2, k3 > 0; ``auto`` the
    unconstrained answer's signs (seed, after 4.65: ψ + π or φ + π flips k3 or k2)."""
    sign = np.ones(3)
    if orientation == "auto" and k_lstsq is not None:
        sign[1:] = np.where(np.asarray(k_lstsq)[1:] < 0, -1.0, 1.0)
    return sign


@dataclass(frozen=True)
class LsReference:
    """The exact optimum of ½kᵀPk + qᵀk (within ``lb``/``ub`` when given), rounded to floats.

    ``z_box``: its box multipliers in qpsolvers' convention (Pk + q + z_box = 0, z_box ≥ 0 on
    an active upper bound, ≤ 0 on an active lower one); ``active``: "k3=lb"-style names;
    ``mu``: λ_min(P), the strong-convexity modulus the tolerances use."""

    k: np.ndarray
    objective: float
    z_box: np.ndarray
    active: tuple[str, ...]
    mu: float
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None
    method: str = "exact rational normal equations"
    # the exact data and optimum, for exact cost differences
    exact: tuple = field(default=(), repr=False, compare=False)

    def cost_error(self, k: np.ndarray) -> float:
        """f(k) − f(k*) evaluated exactly (rational arithmetic) for the float answer k."""
        P, q, x = self.exact
        return float(_f(P, q, _frac(k)) - _f(P, q, x))


def _frac(v) -> list[Fraction]:
    return [Fraction(float(x)) for x in np.ravel(v)]


def _exact_pq(T: np.ndarray, b: np.ndarray) -> tuple[list[list[Fraction]], list[Fraction]]:
    """P = TᵀT and q = −Tᵀb exactly, from the float entries of T and b."""
    Tf = [_frac(row) for row in np.asarray(T, float)]
    bf = _frac(b)
    n = len(Tf[0])
    P = [[sum((r[i] * r[j] for r in Tf), Fraction(0)) for j in range(n)] for i in range(n)]
    q = [-sum((r[i] * bk for r, bk in zip(Tf, bf)), Fraction(0)) for i in range(n)]
    return P, q


def _f(P, q, x) -> Fraction:
    n = len(x)
    return sum(
        (Fraction(1, 2) * x[i] * P[i][j] * x[j] for i in range(n) for j in range(n)), Fraction(0)
    ) + sum((q[i] * x[i] for i in range(n)), Fraction(0))


def _solve_exact(A: list[list[Fraction]], rhs: list[Fraction]) -> list[Fraction] | None:
    """Gaussian elimination in rationals; None if A is singular."""
    n = len(rhs)
    M = [list(A[i]) + [rhs[i]] for i in range(n)]
    for c in range(n):
        piv = next((r for r in range(c, n) if M[r][c] != 0), None)
        if piv is None:
            return None
        M[c], M[piv] = M[piv], M[c]
        for r in range(n):
            if r != c and M[r][c] != 0:
                f = M[r][c] / M[c][c]
                M[r] = [a - f * p for a, p in zip(M[r], M[c])]
    return [M[i][n] / M[i][i] for i in range(n)]


def exact_least_squares(
    T: np.ndarray,
    b: np.ndarray,
    lb: np.ndarray | None = None,
    ub: np.ndarray | None = None,
    pq: tuple | None = None,
) -> LsReference | None:
    """The exact minimiser of ½‖Tk − b‖² (over the box ``lb ≤ k ≤ ub`` when given), or None
    when TᵀT is singular (k not determined).

    Bounded: every assignment of each variable to free / at lb / at ub is tried; the free part
    solves P_FF k_F = −(q_F + P_FA k_A) exactly and the assignment whose point is feasible and
    whose multipliers have the right signs is the KKT point — unique, since P ≻ 0.
    """
    P, q = pq if pq is not None else _exact_pq(T, b)
    n = len(q)
    sv = np.linalg.svd(np.asarray(T, float), compute_uv=False)
    mu = float(sv[-1] ** 2) if sv.size == n else 0.0
    if lb is None or ub is None:
        k = _solve_exact(P, [-v for v in q])
        if k is None:
            return None
        return LsReference(
            np.array([float(v) for v in k]),
            float(_f(P, q, k)),
            np.zeros(n),
            (),
            mu,
            exact=(P, q, k),
        )
    lo, hi = _frac(lb), _frac(ub)
    names = [f"k{i + 1}" for i in range(n)]
    for assign in itertools.product((0, -1, 1), repeat=n):  # 0 free, -1 at lb, +1 at ub
        x: list[Fraction | None] = [
            None if a == 0 else (lo[i] if a < 0 else hi[i]) for i, a in enumerate(assign)
        ]
        free = [i for i, a in enumerate(assign) if a == 0]
        if free:
            A = [[P[i][j] for j in free] for i in free]
            rhs = [
                -q[i] - sum((P[i][j] * x[j] for j in range(n) if assign[j] != 0), Fraction(0))
                for i in free
            ]
            sol = _solve_exact(A, rhs)
            if sol is None:
                continue
            for i, v in zip(free, sol):
                x[i] = v
        if any(not (lo[i] <= x[i] <= hi[i]) for i in range(n)):
            continue
        g = [sum((P[i][j] * x[j] for j in range(n)), Fraction(0)) + q[i] for i in range(n)]
        z = [-gi for gi in g]  # Pk + q + z_box = 0
        if any(assign[i] > 0 and z[i] < 0 for i in range(n)):
            continue
        if any(assign[i] < 0 and z[i] > 0 for i in range(n)):
            continue
        active = tuple(
            f"{names[i]}={'lb' if assign[i] < 0 else 'ub'}" for i in range(n) if assign[i]
        )
        return LsReference(
            np.array([float(v) for v in x]),
            float(_f(P, q, x)),
            np.array([float(v) if assign[i] else 0.0 for i, v in enumerate(z)]),
            active,
            mu,
            np.asarray(lb, float),
            np.asarray(ub, float),
            "exact rational active-set enumeration",
            exact=(P, q, x),
        )
    return None


@dataclass(frozen=True)
class References:
    """The instance's references: the unbounded least-squares optimum (methods
    ``normal_equations``, ``qr``, ``svd``, ``exact``) and the bounded one per ``qp_ls``
    orientation (None where T is singular)."""

    ls: LsReference | None
    box: dict[str, LsReference | None]


def instance_references(T: np.ndarray, b: np.ndarray) -> References:
    """Every reference of an instance, from one exact P = TᵀT, q = −Tᵀb (build time)."""
    pq = _exact_pq(T, b)
    ls = exact_least_squares(T, b, pq=pq)
    box: dict[str, LsReference | None] = {}
    for o in ORIENTATIONS:
        lb, ub = qp_bounds(orientation_sign(o, None if ls is None else ls.k))
        box[o] = None if ls is None else exact_least_squares(T, b, lb, ub, pq=pq)
    return References(ls, box)
