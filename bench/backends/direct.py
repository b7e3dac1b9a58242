"""``direct:<solver>`` backends: each solver's own Python API, lean, for per-step QP loops.

Same inputs, outputs and residual checks as ``qpsolvers:<solver>``.  Families call these
thousands of times per case with the same dimensions every step, so each backend prepares
what depends only on the problem's *shape* (dimensions, which bounds are finite, sparsity
pattern) once, keyed on that shape, and per call only copies the new data into preallocated
buffers: solver objects are kept and ``update``d (proxqp, osqp, piqp, clarabel), constraint
stacks are preallocated with their constant rows (daqp, quadprog, clarabel), and warm starts
are used where the solver allows them.  New data is passed on every call, so a kept solver
never answers a previous problem.

``solve_time_s`` is the solver's own reported time including its own setup/factorisation (a
per-step loop pays both), else perf_counter_ns tightly around the solver call.
"""

from __future__ import annotations

import math
from time import perf_counter_ns

import numpy as np

from bench.backends.base import DAQP_EXIT, BackendInfo, package_version
from bench.backends.qp import QP, QPBackend, RawResult
from bench.settings import apply_options

BIG = 1e30  # stands in for an infinite bound where a solver wants finite numbers
_add = np.add.reduce
_max = np.maximum.reduce
_min = np.minimum.reduce


def _dims(qp: QP) -> tuple[int, int, int, bool]:
    n = qp.q.shape[0]
    m_in = 0 if qp.G is None else qp.G.shape[0]
    m_eq = 0 if qp.A is None else qp.A.shape[0]
    return n, m_in, m_eq, (qp.lb is not None or qp.ub is not None)


def _finite_rows(v: np.ndarray | None):
    """Key for which entries of a bound vector are finite: None (no vector), True (all), else
    the mask's bytes.  The fast path is one reduction: a sum is finite iff every term is (an
    overflowing sum of finite terms only sends it to the exact, slower path)."""
    if v is None:
        return None
    if math.isfinite(_add(v)):
        return True
    return np.isfinite(v).tobytes()


def _rows_of(mask_key, size: int) -> np.ndarray:
    """Indices of the kept rows for a key from :func:`_finite_rows` (or the like)."""
    if mask_key is True:
        return np.arange(size)
    return np.flatnonzero(np.frombuffer(mask_key, dtype=bool))


# --------------------------------------------------------------------------- daqp

_DAQP_STATUS = DAQP_EXIT


class DaqpDirect(QPBackend):
    """``daqp.solve(H, f, A, bupper, blower, sense)``; box bounds as DAQP simple bounds.

    DAQP has no persistent Python object: per shape, the stacked ``[G; A]`` matrix and the
    bound vectors are preallocated (``-BIG`` lower bounds of the inequalities filled once) and
    each call copies G, A, h, b, lb, ub into them (daqp reads them, never writes).
    """

    name = "direct:daqp"
    solver_key = "daqp"

    def __init__(self, settings="default", time_limit=None):
        super().__init__(settings, time_limit)
        import daqp

        self._daqp_solve = daqp.solve
        self._key = None

    def _prepare(self, key):
        n, m_in, m_eq, box = key
        ms = n if box else 0
        from ctypes import c_int

        m = ms + m_in + m_eq
        sense = np.zeros(m, dtype=c_int)
        sense[ms + m_in :] = 5  # equality
        self._sense = sense
        self._ms = ms
        self._M = np.empty((m_in + m_eq, n)) if m_in and m_eq else None
        self._empty = np.zeros((0, n))
        self._bu = np.empty(m)
        self._bl = np.empty(m)
        self._bl[ms : ms + m_in] = -BIG
        # one block alone is passed as it is, without a copy
        self._single = (box + (m_in > 0) + (m_eq > 0)) <= 1
        self._key = key

    def _solve(self, qp: QP, initvals) -> RawResult:
        key = _dims(qp)
        if key != self._key:
            self._prepare(key)
        n, m_in, m_eq, box = key
        ms = self._ms
        if m_in and m_eq:
            M = self._M
            M[:m_in] = qp.G
            M[m_in:] = qp.A
        elif m_in:
            M = qp.G
        elif m_eq:
            M = qp.A
        else:
            M = self._empty
        bu, bl = self._bu, self._bl
        if self._single and not box:
            if m_in:
                bu = qp.h
                bl = self._bl  # −BIG, prefilled
            elif m_eq:
                bu = bl = qp.b
        else:
            if box:
                if qp.ub is None:
                    bu[:n] = BIG
                else:
                    bu[:n] = qp.ub
                if qp.lb is None:
                    bl[:n] = -BIG
                else:
                    bl[:n] = qp.lb
            if m_in:
                bu[ms : ms + m_in] = qp.h
            if m_eq:
                bu[ms + m_in :] = qp.b
                bl[ms + m_in :] = qp.b
        kw = self.options
        if initvals is not None:
            kw = {**kw, "primal_start": np.asarray(initvals, dtype=float)}
        x, _, flag, info = self._daqp_solve(qp.P, qp.q, M, bu, bl, self._sense, **kw)
        t = info["setup_time"] + info["solve_time"]
        if flag <= 0:
            return (
                x,
                False,
                _DAQP_STATUS.get(flag, f"exitflag {flag}"),
                info.get("iterations"),
                t,
                None,
                None,
                None,
            )
        lam = info["lam"]
        return (
            x,
            True,
            _DAQP_STATUS.get(flag, f"exitflag {flag}"),
            info["iterations"],
            t,
            lam[ms + m_in :] if m_eq else None,
            lam[ms : ms + m_in] if m_in else None,
            lam[:ms] if box else None,
        )


# --------------------------------------------------------------------------- proxqp


class ProxqpDirect(QPBackend):
    """``proxsuite.proxqp.dense.QP`` kept while dimensions hold; ``update`` + warm start."""

    name = "direct:proxqp"
    solver_key = "proxqp"

    def __init__(self, settings="default", time_limit=None):
        super().__init__(settings, time_limit)
        from proxsuite import proxqp

        self._proxqp = proxqp
        self._solved = proxqp.QPSolverOutput.PROXQP_SOLVED
        self._key = None
        self._qp = None

    def _new(self, key):
        px = self._proxqp
        n, m_in, m_eq, box = key
        obj = px.dense.QP(n, m_eq, m_in, box)
        apply_options(obj.settings, self.options)
        obj.settings.compute_timings = True
        obj.settings.initial_guess = px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self._qp, self._key = obj, key
        self._inf = np.full(max(n, m_in), np.inf)
        self._ninf = -self._inf
        self._initialised = False

    def _solve(self, qp: QP, initvals) -> RawResult:
        key = _dims(qp)
        if key != self._key:
            self._new(key)
        n, m_in, m_eq, box = key
        obj = self._qp
        lb = ub = None
        if box:
            lb = self._ninf[:n] if qp.lb is None else qp.lb
            ub = self._inf[:n] if qp.ub is None else qp.ub
        lo = self._ninf[:m_in] if m_in else None
        args = (
            (qp.P, qp.q, qp.A, qp.b, qp.G, lo, qp.h, lb, ub)
            if box
            else (qp.P, qp.q, qp.A, qp.b, qp.G, lo, qp.h)
        )
        if not self._initialised:
            obj.init(*args)
            self._initialised = True
        else:
            obj.update(*args)
        if initvals is not None:
            obj.settings.initial_guess = self._proxqp.InitialGuess.WARM_START
            # x only (as qpsolvers does): proxsuite 0.8 with box constraints mishandles a
            # warm-start z (NaN result, heap corruption), and zero duals carry nothing
            obj.solve(np.asarray(initvals, dtype=float), None, None)
            obj.settings.initial_guess = self._proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        else:
            obj.solve()
        res = obj.results
        info = res.info
        found = info.status == self._solved
        t, iters = info.run_time, int(info.iter)
        if not found:
            # a warm start from a far-off previous QP (its duals and proximal parameters) can
            # make proxqp report a feasible QP infeasible: settle it with proxqp's cold start;
            # time and iterations count both solves
            px = self._proxqp
            obj.settings.initial_guess = px.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
            obj.solve()
            obj.settings.initial_guess = px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            res = obj.results
            info = res.info
            found = info.status == self._solved
            t, iters = t + info.run_time, iters + int(info.iter)
        z_all = res.z
        return (
            res.x.copy(),
            found,
            info.status.name,
            iters,
            t * 1e-6,
            res.y.copy() if m_eq else None,
            z_all[:m_in].copy() if m_in else None,
            z_all[m_in:].copy() if box else None,
        )


# --------------------------------------------------------------------------- osqp


class OsqpDirect(QPBackend):
    """osqp 1.x with csc matrices of fixed dense pattern; the solver is kept and ``update``d.

    Per shape: the csc index arrays of triu(P) (dense) and of ``[G; A; I]`` (dense G and A,
    diagonal box block), as flat indices into P and into a preallocated stack whose identity
    rows are filled once; per call the data are gathered with one ``take`` each.
    """

    name = "direct:osqp"
    solver_key = "osqp"

    def __init__(self, settings="default", time_limit=None):
        super().__init__(settings, time_limit)
        import osqp
        import scipy.sparse as sp

        self._osqp, self._sp = osqp, sp
        self._solved = osqp.SolverStatus.OSQP_SOLVED
        self._key = None
        self._solver = None

    def _pattern(self, key):
        n, m_in, m_eq, box = key
        m = m_in + m_eq
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))  # column-major
        pr, pc = rows[order], cols[order]
        self._p_take = pr * n + pc  # flat index into P (C order)
        p_indptr = np.concatenate(([0], np.cumsum(np.arange(1, n + 1))))
        self._p_struct = (pr.astype(np.int64), p_indptr.astype(np.int64))
        per_col = m + (1 if box else 0)
        a_idx = np.tile(np.arange(m), (n, 1))
        if box:
            a_idx = np.hstack((a_idx, m + np.arange(n)[:, None]))
        a_rows = a_idx.ravel()
        a_cols = np.repeat(np.arange(n), per_col)
        self._a_struct = (a_rows.astype(np.int64), np.arange(n + 1, dtype=np.int64) * per_col)
        self._a_shape = (m + (n if box else 0), n)
        stack = np.zeros(self._a_shape)
        if box:
            stack[m:] = np.eye(n)
        self._stack = stack
        self._a_take = a_rows * n + a_cols  # flat index into the stack (C order)
        lo, up = np.empty(self._a_shape[0]), np.empty(self._a_shape[0])
        lo[:m_in] = -np.inf
        self._lo, self._up = lo, up
        self._key = key

    def _solve(self, qp: QP, initvals) -> RawResult:
        key = _dims(qp)
        new = key != self._key or self._solver is None
        if new:
            self._pattern(key)
        n, m_in, m_eq, box = key
        m = m_in + m_eq
        stack, lo, up = self._stack, self._lo, self._up
        if m_in:
            stack[:m_in] = qp.G
            up[:m_in] = qp.h
        if m_eq:
            stack[m_in:m] = qp.A
            lo[m_in:m] = qp.b
            up[m_in:m] = qp.b
        if box:
            if qp.lb is None:
                lo[m:] = -np.inf
            else:
                lo[m:] = qp.lb
            if qp.ub is None:
                up[m:] = np.inf
            else:
                up[m:] = qp.ub
        Px = qp.P.take(self._p_take)
        Ax = stack.take(self._a_take)
        if new:
            sp = self._sp
            P = sp.csc_matrix((Px, *self._p_struct), shape=(n, n))
            A = sp.csc_matrix((Ax, *self._a_struct), shape=self._a_shape)
            solver = self._osqp.OSQP()
            solver.setup(P, qp.q, A, lo.copy(), up.copy(), **self.options)
            self._solver = solver
        else:
            # osqp copies l, u (clipped) and the matrix data into its own workspace
            self._solver.update(q=qp.q, l=lo, u=up, Px=Px, Ax=Ax)
        if initvals is not None:
            self._solver.warm_start(x=np.asarray(initvals, dtype=float))
        res = self._solver.solve(raise_error=False)
        info = res.info
        found = info.status_val == self._solved
        y = res.y
        return (
            res.x,
            found,
            str(info.status),
            int(info.iter),
            float(info.run_time),
            y[m_in:m] if m_eq else None,
            y[:m_in] if m_in else None,
            y[m:] if box else None,
        )


# --------------------------------------------------------------------------- piqp


class PiqpDirect(QPBackend):
    """``piqp.DenseSolver`` kept while dimensions hold and ``update``d (PIQP has no warm start)."""

    name = "direct:piqp"
    solver_key = "piqp"

    def __init__(self, settings="default", time_limit=None):
        super().__init__(settings, time_limit)
        import piqp

        self._piqp = piqp
        self._solved = piqp.PIQP_SOLVED
        self._key = None
        self._solver = None

    def _solve(self, qp: QP, initvals) -> RawResult:
        key = _dims(qp)
        _, m_in, m_eq, box = key
        P = qp.P
        # piqp takes column-major matrices; P is symmetric, so a C-ordered P's transpose is it
        P = P.T if P.flags.c_contiguous else np.asfortranarray(P)
        if m_eq:
            A, b = np.asfortranarray(qp.A), qp.b
        else:
            A = b = None
        if m_in:
            G, h = np.asfortranarray(qp.G), qp.h
        else:
            G = h = None
        solver = self._solver
        if key != self._key or solver is None:
            solver = self._piqp.DenseSolver()
            apply_options(solver.settings, self.options)
            solver.settings.compute_timings = True
            solver.setup(P, qp.q, A, b, G, None, h, qp.lb, qp.ub)
            self._solver, self._key = solver, key
        else:
            solver.update(P, qp.q, A, b, G, None, h, qp.lb, qp.ub)
        status = solver.solve()
        r = solver.result  # views into the solver's memory: copied before the next call
        info = r.info
        return (
            r.x.copy(),
            status == self._solved,
            status.name,
            info.iter,
            info.run_time,
            r.y.copy() if m_eq else None,
            (r.z_u - r.z_l) if m_in else None,
            (r.z_bu - r.z_bl) if box else None,
        )


# --------------------------------------------------------------------------- clarabel

_CL_INF = 1e20  # clarabel's default infinity: a bound at or beyond it is no constraint


def _below(v, thr=_CL_INF):
    """Key for the entries of ``v`` below ``thr`` (NaN is not): None, True (all), or bytes."""
    if v is None:
        return None
    if _max(v) < thr:
        return True
    return (v < thr).tobytes()


def _above(v, thr=-_CL_INF):
    if v is None:
        return None
    if _min(v) > thr:
        return True
    return (v > thr).tobytes()


class ClarabelDirect(QPBackend):
    """``clarabel.DefaultSolver`` with a zero cone (equalities) and a nonnegative cone.

    Rows are ``[A; G; I; −I]`` with the bound rows that are no constraint (±inf, or beyond
    clarabel's infinity) left out, as clarabel's presolve would.  The solver is kept, with
    presolve off, while the shape holds — dimensions, which bounds are finite, and the
    sparsity pattern of triu(P), A and G (union of the nonzeros seen; a nonzero outside it
    rebuilds the solver) — and each call passes all the new data to ``solver.update``
    (gathered with one ``take`` per matrix, as Python lists: the fastest input for its
    bindings).  Clarabel keeps the equilibration of the problem it was built on.
    """

    name = "direct:clarabel"
    solver_key = "clarabel"

    def __init__(self, settings="default", time_limit=None):
        super().__init__(settings, time_limit)
        import clarabel
        import scipy.sparse as sp

        self._cl, self._sp = clarabel, sp
        st = apply_options(clarabel.DefaultSettings(), self.options)
        st.presolve_enable = False  # data updates need it off; infinite rows are dropped here
        st.input_sparse_dropzeros = False
        self._settings = st
        self._solved = clarabel.SolverStatus.Solved
        self._key = None
        self._solver = None
        self._p_nz = self._m_nz = None

    def _prepare(self, key):
        n, m_in, m_eq, _ = key[0]
        kh, ku, kl = key[1:]
        self._ig = None if kh in (None, True) else _rows_of(kh, m_in)
        self._iu = None if ku is None else _rows_of(ku, n)
        self._il = None if kl is None else _rows_of(kl, n)
        self._u_all, self._l_all = ku is True, kl is True
        k_in = m_in if self._ig is None else self._ig.size
        k_u = 0 if self._iu is None else self._iu.size
        k_l = 0 if self._il is None else self._il.size
        m = m_eq + k_in + k_u + k_l
        self._sizes = (k_in, k_u, k_l, m)
        stack = np.zeros((m, n))
        r = m_eq + k_in
        if k_u:
            stack[r + np.arange(k_u), self._iu] = 1.0
        if k_l:
            stack[r + k_u + np.arange(k_l), self._il] = -1.0
        self._stack, self._rhs = stack, np.empty(m)
        cl = self._cl
        self._cones = ([cl.ZeroConeT(m_eq)] if m_eq else []) + (
            [cl.NonnegativeConeT(m - m_eq)] if m > m_eq else []
        )
        self._key = key
        self._solver = None
        self._p_nz = self._m_nz = None  # sparsity patterns, set at the first build

    def _build(self, qp: QP, P_mask: np.ndarray, M_mask: np.ndarray) -> int:
        """New solver on the patterns ``P_mask`` (upper triangle) and ``M_mask`` (the stack);
        returns the perf_counter_ns just before its construction."""
        n = qp.q.shape[0]
        sp = self._sp
        arange = np.arange(n + 1)
        # nonzero() of a transposed mask lists (col, row) in column-major (csc) order
        pc, pr = np.nonzero(P_mask.T)
        mc, mr = np.nonzero(M_mask.T)
        self._p_take, self._m_take = pr * n + pc, mr * n + mc  # flat indices, C order
        m_mat = self._key[0][2] + self._sizes[0]  # rows of A and G; bound rows are fixed
        self._p_out = np.flatnonzero(np.triu(~P_mask))
        self._m_out = np.flatnonzero(~M_mask[:m_mat])
        self._p_nz, self._m_nz = P_mask, M_mask
        P = sp.csc_matrix((qp.P.take(self._p_take), pr, np.searchsorted(pc, arange)), shape=(n, n))
        A = sp.csc_matrix(
            (self._stack.take(self._m_take), mr, np.searchsorted(mc, arange)),
            shape=self._stack.shape,
        )
        t0 = perf_counter_ns()
        self._solver = self._cl.DefaultSolver(P, qp.q, A, self._rhs, self._cones, self._settings)
        return t0

    def _fill(self, qp: QP) -> bool:
        """Copy the new data into the stack and rhs; False if a nonzero left the pattern."""
        m_eq = self._key[0][2]
        k_in, k_u, k_l, _ = self._sizes
        stack, rhs = self._stack, self._rhs
        if m_eq:
            stack[:m_eq] = qp.A
            rhs[:m_eq] = qp.b
        r = m_eq
        if k_in:
            if self._ig is None:
                stack[r : r + k_in] = qp.G
                rhs[r : r + k_in] = qp.h
            else:
                stack[r : r + k_in] = qp.G[self._ig]
                rhs[r : r + k_in] = qp.h[self._ig]
            r += k_in
        if k_u:
            rhs[r : r + k_u] = qp.ub if self._u_all else qp.ub[self._iu]
            r += k_u
        if k_l:
            np.negative(qp.lb if self._l_all else qp.lb[self._il], out=rhs[r : r + k_l])
        if self._p_nz is None:
            return False
        if self._p_out.size and qp.P.take(self._p_out).any():
            return False
        return not (self._m_out.size and stack[: m_eq + k_in].take(self._m_out).any())

    def _solve(self, qp: QP, initvals) -> RawResult:
        dims = _dims(qp)
        key = (dims, _below(qp.h) if dims[1] else None, _below(qp.ub), _above(qp.lb))
        if key != self._key:
            self._prepare(key)
        solver = self._solver
        if self._fill(qp):
            Pd, qd = qp.P.take(self._p_take).tolist(), qp.q.tolist()
            Ad, bd = self._stack.take(self._m_take).tolist(), self._rhs.tolist()
            t0 = perf_counter_ns()
            solver.update(P=Pd, q=qd, A=Ad, b=bd)
        else:  # first call for this shape, or a nonzero outside the pattern
            m_mat = dims[2] + self._sizes[0]
            P_mask = np.triu(qp.P != 0.0)
            M_mask = self._stack != 0.0
            if self._p_nz is not None:  # grow the pattern: alternating zeros never thrash
                P_mask |= self._p_nz
                M_mask[:m_mat] |= self._m_nz[:m_mat]
            t0 = self._build(qp, P_mask, M_mask)  # timed from the solver's construction
            solver = self._solver
        r = solver.solve()
        # clarabel's own solve_time keeps counting the set-up of the solver's construction
        # after updates, so time the update (or construction) and the solve here
        t = (perf_counter_ns() - t0) * 1e-9
        n, m_in, m_eq, box = dims
        found = r.status == self._solved
        zc = np.asarray(r.z)
        k_in, k_u, k_l, _ = self._sizes
        z = None
        if m_in:
            if self._ig is None:
                z = zc[m_eq : m_eq + m_in]
            else:
                z = np.zeros(m_in)
                z[self._ig] = zc[m_eq : m_eq + k_in]
        z_box = None
        if box:
            k = m_eq + k_in
            if self._u_all and self._l_all:
                z_box = zc[k : k + k_u] - zc[k + k_u :]
            else:
                z_box = np.zeros(n)
                if k_u:
                    z_box[self._iu] += zc[k : k + k_u]
                if k_l:
                    z_box[self._il] -= zc[k + k_u : k + k_u + k_l]
        return (
            np.asarray(r.x),
            found,
            str(r.status),
            r.iterations,
            t,
            zc[:m_eq] if m_eq else None,
            z,
            z_box,
        )


# --------------------------------------------------------------------------- quadprog


class QuadprogDirect(QPBackend):
    """``quadprog.solve_qp(G=P, a=−q, C, b, meq)`` with constraints Cᵀx ≥ b; P must be PD.

    Rows ``[A; G; I; −I]`` as ``rows · x ≤ rhs`` (quadprog gets C = −rowsᵀ, b = −rhs), the
    infinite bounds left out.  Per shape (dimensions and which bounds are finite) the stack
    −rows is preallocated with its constant bound rows; per call A, G and the right-hand
    sides are copied in and quadprog gets the stack's transpose (column-major, no copy).
    """

    name = "direct:quadprog"
    solver_key = "quadprog"

    def __init__(self, settings="default", time_limit=None):
        super().__init__(settings, time_limit)
        import quadprog

        self._qp_solve = quadprog.solve_qp
        self._key = None

    def _prepare(self, key):
        n, m_in, m_eq, _ = key[0]
        ku, kl = key[1:]
        self._iu = None if ku is None else _rows_of(ku, n)
        self._il = None if kl is None else _rows_of(kl, n)
        self._u_all, self._l_all = ku is True, kl is True
        k_u = 0 if self._iu is None else self._iu.size
        k_l = 0 if self._il is None else self._il.size
        m = m_eq + m_in + k_u + k_l
        self._sizes = (k_u, k_l, m)
        neg_rows = np.zeros((m, n))  # −rows, C order: its transpose is C, column-major
        r = m_eq + m_in
        if k_u:
            neg_rows[r + np.arange(k_u), self._iu] = -1.0
        if k_l:
            neg_rows[r + k_u + np.arange(k_l), self._il] = 1.0
        self._neg_rows, self._C, self._b = neg_rows, neg_rows.T, np.empty(m)
        self._key = key

    def _solve(self, qp: QP, initvals) -> RawResult:
        dims = _dims(qp)
        key = (dims, _finite_rows(qp.ub), _finite_rows(qp.lb))
        if key != self._key:
            self._prepare(key)
        n, m_in, m_eq, box = dims
        k_u, k_l, m = self._sizes
        neg_rows, b = self._neg_rows, self._b
        if m_eq:
            np.negative(qp.A, out=neg_rows[:m_eq])
            np.negative(qp.b, out=b[:m_eq])
        r = m_eq
        if m_in:
            np.negative(qp.G, out=neg_rows[r : r + m_in])
            np.negative(qp.h, out=b[r : r + m_in])
            r += m_in
        if k_u:
            np.negative(qp.ub if self._u_all else qp.ub[self._iu], out=b[r : r + k_u])
            r += k_u
        if k_l:
            b[r:] = qp.lb if self._l_all else qp.lb[self._il]
        neg_q = -qp.q
        t0 = perf_counter_ns()
        try:
            if m:
                x, _, _, iters, lam, _ = self._qp_solve(qp.P, neg_q, self._C, b, m_eq)
            else:
                x, _, _, iters, lam, _ = self._qp_solve(qp.P, neg_q)
        except ValueError as exc:  # "constraints are inconsistent, no solution", not PD, ...
            return None, False, str(exc), None, (perf_counter_ns() - t0) * 1e-9, None, None, None
        t = (perf_counter_ns() - t0) * 1e-9
        z_box = None
        if box:
            k = m_eq + m_in
            if self._u_all and self._l_all:
                z_box = lam[k : k + k_u] - lam[k + k_u :]
            else:
                z_box = np.zeros(n)
                if k_u:
                    z_box[self._iu] += lam[k : k + k_u]
                if k_l:
                    z_box[self._il] -= lam[k + k_u :]
        return (
            x,
            True,
            "optimal",
            int(iters[0]),
            t,
            lam[:m_eq] if m_eq else None,
            lam[m_eq : m_eq + m_in] if m_in else None,
            z_box,
        )


# --------------------------------------------------------------------------- registry

_DIRECT = (
    ("daqp", "daqp", DaqpDirect),
    ("proxqp", "proxsuite", ProxqpDirect),
    ("osqp", "osqp", OsqpDirect),
    ("piqp", "piqp", PiqpDirect),
    ("clarabel", "clarabel", ClarabelDirect),
    ("quadprog", "quadprog", QuadprogDirect),
)


def register() -> list[BackendInfo]:
    """One entry per direct backend; unavailable (with the import error) if it fails to load."""
    out = []
    for solver, dist, cls in _DIRECT:
        name = f"direct:{solver}"
        try:
            cls()  # imports the solver module
        except Exception as exc:  # noqa: BLE001 - a failing solver is a result
            out.append(BackendInfo(name, "qp", False, "", f"{type(exc).__name__}: {exc}"))
            continue
        out.append(BackendInfo(name, "qp", True, f"{solver} {package_version(dist)}", "", cls))
    return out
