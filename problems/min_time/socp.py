"""The path-domain convex problem of Verscheure et al. 2009 as an SOCP, assembled directly as
sparse CSC arrays and handed to Clarabel or ECOS through their own Python APIs.

Variables, in normalised time (b̃ = b / B with B from :func:`time_scale`, so the solver sees
O(1) numbers at every scale of the path and its limits): ``x = [b̃_1 … b̃_{N−2},
c_1 … c_{N−2}, d_0 … d_{N−2}]`` with b̃_0 = b̃_{N−1} = 0 (rest to rest) and a = s̈
eliminated by b' = 2a on each interval, ã_k = (b̃_{k+1} − b̃_k) / (2 Δs_k).

    minimise   Σ_k 2 Δs_k d_k                         (= T √B, the ConstAccel duration)
    subject to c_k² ≤ b̃_k            as ‖(2 c_k, b̃_k − 1)‖ ≤ b̃_k + 1
               d_k (c_k + c_{k+1}) ≥ 1 as ‖(2, d_k − e_k)‖ ≤ d_k + e_k, e_k = c_k + c_{k+1}
               B α_e ã_k + B β_e b̃_e ∈ [lo_e, hi_e]  at both ends e ∈ {k, k+1} of interval k
               b̃_k ≤ b_max,k / B                      (velocity)

(Verscheure et al. 2009, their SOCP in a, b, c, d; the limits at both ends of every interval with that
interval's a_k are toppra's "Interpolation" discretisation, so both solve the same discrete
problem.)  Rows whose b-coefficient is exactly zero at both ends (every acceleration row of a
straight line) are the same bound on ã_k and are merged into one interval per grid interval.

The sparsity pattern (row/column indices and the CSC permutation) depends only on N and on
which rows are kept; it is cached and reused, each call only gathers the new values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from time import perf_counter_ns

import numpy as np

from problems.min_time.path_data import SecondOrderRows


@dataclass
class CscPattern:
    """A fixed sparsity pattern: ``matrix(values)`` puts triplet values (given in the order
    of the triplets the pattern was built from) into CSC arrays without re-sorting."""

    shape: tuple[int, int]
    perm: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray

    @classmethod
    def of(cls, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> CscPattern:
        perm = np.lexsort((rows, cols))
        indptr = np.zeros(shape[1] + 1, dtype=np.int64)
        np.cumsum(np.bincount(cols, minlength=shape[1]), out=indptr[1:])
        return cls(shape, perm, rows[perm].astype(np.int64), indptr)

    def matrix(self, values: np.ndarray):
        import scipy.sparse as sp

        return sp.csc_matrix((values[self.perm], self.indices, self.indptr), shape=self.shape)


@dataclass
class SocpData:
    """The conic problem ``min q·x  s.t.  h − G x ∈ R₊^l × SOC(3)^ncone`` and what is needed
    to scale its solution back."""

    q: np.ndarray
    G: object  # scipy.sparse.csc_matrix
    h: np.ndarray
    n_lin: int
    n_cone: int
    nb: int
    B: float  # b = B b̃

    def sd(self, x: np.ndarray) -> np.ndarray:
        """Grid path velocities ṡ_k (rest at both ends) from a solution x."""
        b = np.concatenate([[0.0], np.maximum(x[: self.nb], 0.0), [0.0]])
        return np.sqrt(self.B * b)


@dataclass
class TwoPointRows:
    """The linear rows of the problem in b̃ only, ``c0 b̃_k + c1 b̃_{k+1} ≤ h`` on interval
    ``k`` (one-sided: a two-sided limit gives two rows), and the velocity bounds
    ``b̃_j ≤ vmax`` for the interior points ``vel`` (1 … N−2)."""

    k: np.ndarray
    c0: np.ndarray
    c1: np.ndarray
    h: np.ndarray
    vel: np.ndarray
    vmax: np.ndarray
    N: int
    sources: frozenset = frozenset()  # (kind, joint) of the rows kept (merged rows: all)
    loose: np.ndarray = None  # interior points whose (huge) velocity bound was left out
    loose_max: np.ndarray = None  # those bounds: check the solution against them

    def loose_violated(self, b: np.ndarray) -> bool:
        """Does b̃ (interior points 1 … N−2) break a velocity bound that was left out?"""
        if self.loose is None or not self.loose.size:
            return False
        return bool(np.any(b[self.loose - 1] > self.loose_max * (1.0 + 1e-9)))

    @property
    def count(self) -> int:
        return self.k.size


#: velocity bounds on b̃ above this (b̃ is O(1) by the time scale) are left out of the
#: solver's problem and checked on its solution instead (near q' = 0 they reach 1e13 and
#: spoil the conic solvers' scaling); a violated one is put back and the problem re-solved
LOOSE_VMAX = 1e3


def two_point_rows(
    rows: SecondOrderRows,
    s: np.ndarray,
    B: float,
    prune: bool = True,
    loose_vmax: float = LOOSE_VMAX,
) -> TwoPointRows:
    """Rows B α_e ã_k + B β_e b̃_e ∈ [lo_e, hi_e] at both ends e ∈ {k, k+1} of every interval,
    with ã_k = (b̃_{k+1} − b̃_k)/(2 Δs_k) substituted, vectorised over the grid.  Rows whose
    b-coefficient is zero bound ã_k alone and are merged into one interval [L_k, U_k] per grid
    interval; with ``prune`` the rows implied by the others on their interval are dropped
    (:func:`_irredundant`), which leaves the feasible set unchanged."""
    N = len(s)
    ds = np.diff(s)
    w = (1.0 / (2.0 * ds))[:, None]  # dã_k / db̃_{k+1}
    aL, aR = rows.alpha[:-1] * B, rows.alpha[1:] * B
    bL, bR = rows.beta[:-1] * B, rows.beta[1:] * B
    c0 = np.concatenate([-aL * w + bL, -aR * w], axis=1)  # coefficient of b̃_k
    c1 = np.concatenate([aL * w, aR * w + bR], axis=1)  # of b̃_{k+1}
    LO = np.concatenate([rows.lo[:-1], rows.lo[1:]], axis=1)
    HI = np.concatenate([rows.hi[:-1], rows.hi[1:]], axis=1)
    al = np.concatenate([aL, aR], axis=1)
    be = np.concatenate([bL, bR], axis=1)
    merge = (be == 0.0) & (al != 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        alm = np.where(merge, al, np.nan)
        lo_a = np.where(alm > 0, LO / alm, np.where(alm < 0, HI / alm, -np.inf))
        hi_a = np.where(alm > 0, HI / alm, np.where(alm < 0, LO / alm, np.inf))
    La = np.max(lo_a, axis=1, initial=-np.inf)
    Ua = np.min(hi_a, axis=1, initial=np.inf)
    trivial = (al == 0.0) & (be == 0.0) & (LO <= 0) & (HI >= 0)
    gen = ~merge & ~trivial
    # every one-sided row as  C0 b̃_k + C1 b̃_{k+1} ≤ H, (na, m) with m = 2·2r + 2
    C0 = np.concatenate([c0, -c0, -w, w], axis=1)
    C1 = np.concatenate([c1, -c1, w, -w], axis=1)
    H = np.concatenate([HI, -LO, Ua[:, None], -La[:, None]], axis=1)
    act = np.concatenate(
        [
            gen & np.isfinite(HI),
            gen & np.isfinite(LO),
            np.isfinite(Ua)[:, None],
            np.isfinite(La)[:, None],
        ],
        axis=1,
    )
    vmax = rows.bmax / B
    if prune:
        # a velocity bound above what the other rows allow at that point is implied (and,
        # near q' = 0, huge: it would only spoil the solver's scaling)
        vmax = np.where(vmax > point_caps(rows, B) * (1.0 + 1e-9), np.inf, vmax)
        act = _irredundant(C0, C1, H, act, vmax)
    kk, jj = np.nonzero(act)
    big = np.flatnonzero(np.isfinite(vmax[1:-1]) & (vmax[1:-1] > loose_vmax)) + 1
    loose_max = vmax[big]
    vmax = vmax.copy()
    vmax[big] = np.inf
    vel = np.flatnonzero(np.isfinite(vmax[1:-1])) + 1
    r = rows.count
    src = {(rows.kind[j % r], int(rows.joint[j % r])) for j in np.unique(jj) if j < 4 * r}
    if np.any(jj >= 4 * r):  # a merged ã bound: every row that went into it
        src |= {
            (rows.kind[j % r], int(rows.joint[j % r])) for j in np.flatnonzero(merge.any(axis=0))
        }
    return TwoPointRows(
        kk, C0[kk, jj], C1[kk, jj], H[kk, jj], vel, vmax[vel], N, frozenset(src), big, loose_max
    )


def _bound(coef, rhs, lo, hi, other_min):
    """Bounds on z from rows coef·z + (other terms ≥ other_min) ≤ rhs."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        r = (rhs - other_min) / coef
    hi = np.minimum(hi, np.min(np.where(coef > 0, r, np.inf), axis=1))
    lo = np.maximum(lo, np.max(np.where(coef < 0, r, -np.inf), axis=1))
    return lo, hi


def _lin_min(coef, lo, hi):
    """min of coef·z over z ∈ [lo, hi] per row (−inf when unbounded that way)."""
    with np.errstate(invalid="ignore"):
        return np.where(coef > 0, coef * lo[:, None], np.where(coef < 0, coef * hi[:, None], 0.0))


def _inside_box(C0, C1, H, act, vmax) -> np.ndarray:
    """False for the rows strictly inside their bound over the outer box of
    :func:`_propagate` (implied rows), True otherwise."""
    return _propagate(C0, C1, H, act, vmax)[0]


def _propagate(C0, C1, H, act, vmax, rounds: int = 4):
    """False for the rows that stay strictly inside their bound over an outer box of the
    interval's polygon, in (x, y) and in (x, v = y − x) (the polygon is a thin band around
    y = x, since every torque or acceleration row bounds ã = v / (2 Δs)); True otherwise.
    The boxes are tightened by interval propagation, and a row strictly inactive on an outer
    approximation of the feasible set is redundant (any set of such rows can go at once)."""
    na = C0.shape[0]
    Hs = np.where(act, H, np.inf)
    P = C0 + C1  # row as P x + C1 v ≤ h
    xl, xu = np.zeros(na), vmax[:-1].copy()
    yl, yu = np.zeros(na), vmax[1:].copy()
    vl, vu = np.full(na, -np.inf), np.full(na, np.inf)
    for _ in range(rounds):
        xl, xu = _bound(C0, Hs, xl, xu, _lin_min(C1, yl, yu))
        yl, yu = _bound(C1, Hs, yl, yu, _lin_min(C0, xl, xu))
        vl, vu = _bound(C1, Hs, vl, vu, _lin_min(P, xl, xu))
        xl, xu = _bound(P, Hs, xl, xu, _lin_min(C1, vl, vu))
        vl, vu = np.maximum(vl, yl - xu), np.minimum(vu, yu - xl)
        yl, yu = np.maximum(yl, xl + vl), np.minimum(yu, xu + vu)
        xl, xu = np.maximum(xl, yl - vu), np.minimum(xu, yu - vl)
    with np.errstate(invalid="ignore"):
        reach_xy = -_lin_min(-C0, xl, xu) - _lin_min(-C1, yl, yu)
        reach_xv = -_lin_min(-P, xl, xu) - _lin_min(-C1, vl, vu)
    reach = np.fmin(reach_xy, reach_xv)
    with np.errstate(invalid="ignore"):
        return ~(reach < H - 1e-9 * (1.0 + np.abs(H))), xl, xu, yl, yu


def point_caps(rows: SecondOrderRows, B: float) -> np.ndarray:
    """The largest b̃ each grid point's own rows allow for some ã (the maximum-velocity
    curve, squared, in units of B, velocity excluded): a = s̈ eliminated by Fourier–Motzkin
    from every pair of half-planes p ã + q b̃ ≤ h with opposite signs of p (exact for the
    projection onto b̃), plus the rows without ã; inf where nothing bounds b̃."""
    N = rows.alpha.shape[0]
    if rows.count == 0:
        return np.full(N, np.inf)
    P = np.hstack([rows.alpha, -rows.alpha]) * B
    Q = np.hstack([rows.beta, -rows.beta]) * B
    Hh = np.hstack([rows.hi, -rows.lo])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        direct = np.where((P == 0) & (Q > 0), Hh / Q, np.inf).min(axis=1)
        pi, pj = P[:, :, None], P[:, None, :]
        coef = np.abs(pj) * Q[:, :, None] + pi * Q[:, None, :]
        rhs = np.abs(pj) * Hh[:, :, None] + pi * Hh[:, None, :]
        pair = (pi > 0) & (pj < 0) & (coef > 0)
        fm = np.where(pair, rhs / coef, np.inf).reshape(N, -1).min(axis=1)
    return np.minimum(direct, fm)


def _irredundant(C0, C1, H, act, vmax) -> np.ndarray:
    """The rows of ``act`` (na, m) not implied by the others on their own interval.  Every
    row of interval k is a half-plane a·x ≤ h in x = (b̃_k, b̃_{k+1}); with the velocity box
    and x ≥ 0 they cut out a polygon, and a row is kept iff the polygon touches its line.
    First a bounding box of the polygon is tightened by interval propagation (three rounds)
    and a row that stays strictly inside its bound over that box is dropped (a row that
    defines the box reaches its bound on it, so it is kept); the exact test then runs on the
    survivors, from a strictly interior point: row i is kept iff the segment
    {a_i·x = h_i} ∩ (every other half-plane) is not empty (a duplicate line is kept once).
    The first and last interval (b̃_0 = 0 or b̃_{N−1} = 0: a 1-D set) and any interval
    without an interior point are left as they are.  Removing implied rows leaves the
    feasible set, hence the optimum, unchanged."""
    m = C0.shape[1]
    act = act & _inside_box(C0, C1, H, act, vmax)
    X, Y = vmax[:-1, None], vmax[1:, None]
    # an interior point (t, t): every row reads (C0 + C1) t ≤ H there
    S = C0 + C1
    with np.errstate(divide="ignore", invalid="ignore"):
        lim = np.where(act & (S > 0), H / S, np.inf)
    t = np.minimum(0.25 * np.min(lim, axis=1), 0.25 * np.minimum(X, Y)[:, 0])
    t = np.where(np.isfinite(t), t, 1.0)
    slack = H - S * t[:, None]
    ok = (t > 0) & np.all(~act | (slack > 0), axis=1)
    ok[0] = ok[-1] = False
    cnt = act.sum(axis=1)
    kin = np.flatnonzero(ok & (cnt > 1))
    if kin.size == 0:
        return act
    keep_max = int(cnt[kin].max())
    # the survivors of each interval, padded to keep_max columns (+ box and x ≥ 0: 4 more)
    order = np.argsort(~act[kin], axis=1, kind="stable")[:, :keep_max]
    take = lambda M: np.take_along_axis(M[kin], order, axis=1)
    A0, A1, HH, AC = take(C0), take(C1), take(slack), take(act)
    one, zero = np.ones((kin.size, 1)), np.zeros((kin.size, 1))
    big = 1e300
    tk = t[kin, None]
    bx = np.minimum(vmax[:-1][kin, None] - tk, big)
    by = np.minimum(vmax[1:][kin, None] - tk, big)
    A0 = np.hstack([A0, one, zero, -one, zero])
    A1 = np.hstack([A1, zero, one, zero, -one])
    HH = np.hstack([HH, bx, by, tk, tk])  # slacks at the interior point, all > 0
    AC = np.hstack([AC, np.isfinite(bx), np.isfinite(by), one > 0, one > 0])
    nrm = np.hypot(A0, A1)
    nrm = np.where(nrm > 0, nrm, 1.0)
    ux, uy, hh = A0 / nrm, A1 / nrm, HH / nrm  # unit normals, distances from the point
    M = ux.shape[1]
    # line i: foot point hh_i u_i, direction d_i = (−uy_i, ux_i); for row j on it:
    # (u_j·d_i) τ ≤ hh_j − hh_i (u_j·u_i)
    ud = -ux[:, None, :] * uy[:, :, None] + uy[:, None, :] * ux[:, :, None]  # [k, i, j]
    up = ux[:, None, :] * ux[:, :, None] + uy[:, None, :] * uy[:, :, None]
    rhs = hh[:, None, :] - up * hh[:, :, None]
    tol = 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        tj = rhs / ud
    aj = np.broadcast_to(AC[:, None, :], ud.shape)
    t_hi = np.min(np.where(aj & (ud > tol), tj, np.inf), axis=2)
    t_lo = np.max(np.where(aj & (ud < -tol), tj, -np.inf), axis=2)
    par = aj & (np.abs(ud) <= tol) & (up > 0)  # parallel, facing the same way
    scale = 1e-9 * (1.0 + hh[:, :, None])
    other = ~np.eye(M, dtype=bool)[None]
    earlier = np.arange(M)[None, None, :] < np.arange(M)[None, :, None]
    dead = np.any(par & (rhs < -scale) & other, axis=2) | np.any(
        par & (np.abs(rhs) <= scale) & other & earlier, axis=2
    )
    alive = (t_hi - t_lo > -1e-9 * (1.0 + np.abs(t_hi) + np.abs(t_lo))) & ~dead
    out = act.copy()
    sub = np.zeros((kin.size, m), bool)
    np.put_along_axis(sub, order, alive[:, :keep_max] & AC[:, :keep_max], axis=1)
    out[kin] = sub
    return out


_PATTERNS: dict[tuple, tuple] = {}


def assemble(tp: TwoPointRows, s: np.ndarray, B: float) -> SocpData:
    """The SOCP of the module docstring on the rows ``tp``, as CSC arrays (vectorised over the
    grid; the pattern is cached by shape and reused)."""
    N = len(s)
    nb, na = N - 2, N - 1
    ds = np.diff(s)
    ob, oc, od = 0, nb, 2 * nb  # offsets of b̃, c, d
    nx = 2 * nb + na
    key = (N, tp.k.tobytes(), tp.vel.tobytes())
    if key not in _PATTERNS:
        if len(_PATTERNS) > 32:
            _PATTERNS.clear()
        _PATTERNS[key] = _pattern(N, tp.k, tp.vel, nx, ob, oc, od)
    pat, n_lin, n_cone, (h_cone, v_cone), (m0, m1) = _PATTERNS[key]
    vals = np.concatenate([tp.c0[m0], tp.c1[m1], np.ones(tp.vel.size), v_cone])
    h = np.concatenate([tp.h, tp.vmax, h_cone])
    q = np.concatenate([np.zeros(2 * nb), 2.0 * ds])
    return SocpData(q, pat.matrix(vals), h, n_lin, n_cone, nb, B)


def _pattern(N, kint, vel, nx, ob, oc, od):
    """(CscPattern, n_lin, n_cone, (cone h, cone values), (b̃_k kept, b̃_{k+1} kept))."""
    nb, na = N - 2, N - 1
    ri = np.arange(kint.size)
    m0, m1 = kint >= 1, kint + 1 <= nb  # b̃_0 and b̃_{N−1} are 0, not variables
    R = [ri[m0], ri[m1]]
    C = [ob + kint[m0] - 1, ob + kint[m1]]  # column of b̃_j is j − 1
    row0 = kint.size
    R.append(row0 + np.arange(vel.size)), C.append(ob + vel - 1)
    row0 += vel.size
    n_lin = row0
    # cones 1..nb: h − G x = (1 + b̃, 2c, b̃ − 1): G rows −e_b, −2 e_c, −e_b; h = (1, 0, −1)
    kb = np.arange(nb)
    base = row0 + 3 * kb
    R += [base, base + 1, base + 2]
    C += [ob + kb, oc + kb, ob + kb]
    v_cone = [np.full(nb, -1.0), np.full(nb, -2.0), np.full(nb, -1.0)]
    h_cone = [np.tile([1.0, 0.0, -1.0], nb)]
    row0 += 3 * nb
    # cones 0..na−1: (d + e, 2, d − e), e = c_k + c_{k+1}: G rows −(e_d + e_c…), 0, −e_d + e_c…
    kd = np.arange(na)
    base = row0 + 3 * kd
    R += [base, base + 2]
    C += [od + kd, od + kd]
    v_cone += [np.full(na, -1.0), np.full(na, -1.0)]
    for off in (-1, 0):  # c_k (column k − 1) and c_{k+1} (column k)
        col = kd + off
        m = (col >= 0) & (col < nb)
        R += [base[m], base[m] + 2]
        C += [oc + col[m], oc + col[m]]
        v_cone += [np.full(m.sum(), -1.0), np.full(m.sum(), 1.0)]
    h_cone.append(np.tile([0.0, 2.0, 0.0], na))
    row0 += 3 * na
    pat = CscPattern.of(np.concatenate(R), np.concatenate(C), (row0, nx))
    return pat, n_lin, nb + na, (np.concatenate(h_cone), np.concatenate(v_cone)), (m0, m1)


@dataclass
class ConicResult:
    x: np.ndarray | None
    ok: bool
    infeasible: bool
    status: str
    iterations: int | None
    solver_time_s: float  # the solver's own reported time


#: named Clarabel tunings of the convex method (parameter ``tuning``, recorded in the method
#: label; a preset's tolerances are never changed by them). ``fast`` (the convex method's
#: default): no iterative refinement of the KKT solves (measured: the refinement is 30–50 %
#: of Clarabel's time on these problems; durations unchanged to 3e-9 on every built-in
#: instance, scripts/bench_convex_defaults.py).
CLARABEL_TUNINGS: dict[str, dict] = {"default": {}, "fast": {"iterative_refinement_enable": False}}


def clarabel_solver(data: SocpData, options: dict):
    """Clarabel's DefaultSolver constructed on ``data`` (its setup: equilibration, presolve,
    the KKT's symbolic factorisation)."""
    import clarabel
    import scipy.sparse as sp

    st = clarabel.DefaultSettings()
    st.verbose = False
    for k, v in options.items():
        setattr(st, k, v)
    cones = [clarabel.NonnegativeConeT(data.n_lin), clarabel.SecondOrderConeT(3)]
    cones = ([cones[0]] if data.n_lin else []) + [cones[1]] * data.n_cone
    nx = data.q.size
    return clarabel.DefaultSolver(sp.csc_matrix((nx, nx)), data.q, data.G, data.h, cones, st)


def clarabel_result(solver, setup_s: float = 0.0) -> ConicResult:
    """``solver.solve()`` (each call starts from Clarabel's default initial point, so every
    call does the same work) as a ConicResult; its own time is Clarabel's solve_time, which
    counts Clarabel's setup too, less ``setup_s`` when the solver was built earlier."""
    sol = solver.solve()
    status = str(sol.status).split(".")[-1]
    ok = status in ("Solved", "AlmostSolved")
    infeas = status in ("PrimalInfeasible", "AlmostPrimalInfeasible")
    return ConicResult(
        np.asarray(sol.x),
        ok,
        infeas,
        status,
        int(sol.iterations),
        max(float(sol.solve_time) - setup_s, 0.0),
    )


def solve_clarabel(data: SocpData, options: dict) -> ConicResult:
    """Clarabel's DefaultSolver on ``data``, constructed and solved here."""
    return clarabel_result(clarabel_solver(data, options))


def solve_ecos(data: SocpData, options: dict) -> ConicResult:
    """ECOS (``ecos.solve``) on ``data``; its own time is info.timing.runtime (setup +
    solve)."""
    import ecos

    eopts = {k: v for k, v in options.items() if k in ("feastol", "abstol", "reltol", "max_iters")}
    dims = {"l": data.n_lin, "q": [3] * data.n_cone}
    t0 = perf_counter_ns()
    sol = ecos.solve(data.q, data.G, data.h, dims, verbose=False, **eopts)
    t1 = perf_counter_ns()
    info = sol["info"]
    flag = info["exitFlag"]
    tm = info.get("timing") or {}
    rt = tm.get("runtime")
    return ConicResult(
        np.asarray(sol["x"]),
        flag in (0, 10),
        flag == 1,
        info.get("infostring", str(flag)),
        info.get("iter"),
        float(rt) if rt is not None else (t1 - t0) * 1e-9,
    )


SOLVERS = {"clarabel": solve_clarabel, "ecos": solve_ecos}


def duration(data: SocpData, x: np.ndarray) -> float:
    """The objective scaled back to seconds, T = q·x / √B."""
    return float(data.q @ x) / math.sqrt(data.B)
