"""``direct:<solver>`` backends: each solver's own Python API, lean, for per-step QP loops.

Same inputs, outputs and residual checks as ``qpsolvers:<solver>``.  Solver objects are kept
and updated while the problem dimensions do not change (proxqp, osqp, piqp), and warm
started where the solver allows it.  ``solve_time_s`` is the solver's own reported time
including its own setup/factorisation (a per-step loop pays both), else perf_counter_ns
tightly around the solver call.
"""

from __future__ import annotations

from time import perf_counter_ns

import numpy as np

from bench.backends.qp import QP, BackendInfo, QPBackend, RawResult, package_version

BIG = 1e30  # stands in for an infinite bound where a solver wants finite numbers


def _dims(qp: QP) -> tuple[int, int, int, bool]:
    n = qp.q.shape[0]
    m_in = 0 if qp.G is None else qp.G.shape[0]
    m_eq = 0 if qp.A is None else qp.A.shape[0]
    return n, m_in, m_eq, (qp.lb is not None or qp.ub is not None)


# --------------------------------------------------------------------------- daqp

_DAQP_STATUS = {1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling",
                -3: "unbounded", -4: "iteration limit", -5: "nonconvex",
                -6: "overdetermined initial active set"}


class DaqpDirect(QPBackend):
    """``daqp.solve(H, f, A, bupper, blower, sense)``; box bounds as DAQP simple bounds."""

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

        sense = np.zeros(ms + m_in + m_eq, dtype=c_int)
        sense[ms + m_in:] = 5  # equality
        self._sense = sense
        self._ms = ms
        self._up_inf = np.full(n, BIG)
        self._lo_inf = np.full(max(n, m_in), -BIG)
        self._empty = np.zeros((0, n))
        self._none = np.zeros(0)
        self._key = key

    def _solve(self, qp: QP, initvals) -> RawResult:
        key = _dims(qp)
        if key != self._key:
            self._prepare(key)
        n, m_in, m_eq, box = key
        ms = self._ms
        G, A = qp.G, qp.A
        if m_in and m_eq:
            M = np.concatenate((G, A))
        elif m_in:
            M = G
        elif m_eq:
            M = A
        else:
            M = self._empty
        up, lo = [], []
        if box:
            up.append(self._up_inf if qp.ub is None else qp.ub)
            lo.append(self._lo_inf[:n] if qp.lb is None else qp.lb)
        if m_in:
            up.append(qp.h)
            lo.append(self._lo_inf[:m_in])
        if m_eq:
            up.append(qp.b)
            lo.append(qp.b)
        if len(up) == 1:
            bupper, blower = up[0], lo[0]
        elif up:
            bupper, blower = np.concatenate(up), np.concatenate(lo)
        else:
            bupper = blower = self._none
        kw = self.options
        if initvals is not None:
            kw = {**kw, "primal_start": np.asarray(initvals, dtype=float)}
        x, _, flag, info = self._daqp_solve(qp.P, qp.q, M, bupper, blower, self._sense, **kw)
        t = info["setup_time"] + info["solve_time"]
        found = flag > 0
        status = _DAQP_STATUS.get(flag, f"exitflag {flag}")
        if not found:
            return x, False, status, info.get("iterations"), t, None, None, None
        lam = info["lam"]
        return (x, True, status, info["iterations"], t, lam[ms + m_in:] if m_eq else None,
                lam[ms:ms + m_in] if m_in else None, lam[:ms] if box else None)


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
        for k, v in self.options.items():
            setattr(obj.settings, k, v)
        obj.settings.compute_timings = True
        obj.settings.initial_guess = px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self._qp, self._key = obj, key
        self._inf = np.full(max(n, m_in), np.inf)
        self._ninf = -self._inf
        self._z0 = np.zeros(m_in + (n if box else 0))
        self._y0 = np.zeros(m_eq)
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
        args = (qp.P, qp.q, qp.A, qp.b, qp.G, lo, qp.h, lb, ub) if box else \
            (qp.P, qp.q, qp.A, qp.b, qp.G, lo, qp.h)
        if not self._initialised:
            obj.init(*args)
            self._initialised = True
        else:
            obj.update(*args)
        if initvals is not None:
            obj.settings.initial_guess = self._proxqp.InitialGuess.WARM_START
            obj.solve(np.asarray(initvals, dtype=float), self._y0, self._z0)
            obj.settings.initial_guess = self._proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        else:
            obj.solve()
        res = obj.results
        info = res.info
        found = info.status == self._solved
        z_all = res.z
        return (res.x.copy(), found, info.status.name, int(info.iter), info.run_time * 1e-6,
                res.y.copy() if m_eq else None, z_all[:m_in].copy() if m_in else None,
                z_all[m_in:].copy() if box else None)


# --------------------------------------------------------------------------- osqp


class OsqpDirect(QPBackend):
    """osqp 1.x with csc matrices of fixed dense pattern; the solver is kept and ``update``d."""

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
        self._pr, self._pc = rows[order], cols[order]
        p_indptr = np.concatenate(([0], np.cumsum(np.arange(1, n + 1))))
        self._p_struct = (self._pr.astype(np.int64), p_indptr)
        per_col = m + (1 if box else 0)
        a_idx = np.tile(np.arange(m), (n, 1))
        if box:
            a_idx = np.hstack((a_idx, m + np.arange(n)[:, None]))
        self._a_struct = (a_idx.ravel().astype(np.int64),
                          np.arange(n + 1, dtype=np.int64) * per_col)
        self._a_shape = (m + (n if box else 0), n)
        self._ax = np.ones((n, per_col))
        self._inf = np.full(max(n, m_in), np.inf)
        self._key = key

    def _data(self, qp: QP):
        n, m_in, m_eq, box = self._key
        Px = qp.P[self._pr, self._pc]
        ax = self._ax
        if m_in:
            ax[:, :m_in] = qp.G.T
        if m_eq:
            ax[:, m_in:m_in + m_eq] = qp.A.T
        Ax = ax.ravel().copy()
        lo, up = [], []
        if m_in:
            lo.append(-self._inf[:m_in])
            up.append(qp.h)
        if m_eq:
            lo.append(qp.b)
            up.append(qp.b)
        if box:
            lo.append(-self._inf[:n] if qp.lb is None else qp.lb)
            up.append(self._inf[:n] if qp.ub is None else qp.ub)
        lo = np.concatenate(lo) if lo else np.zeros(0)
        up = np.concatenate(up) if up else np.zeros(0)
        return Px, Ax, lo, up

    def _solve(self, qp: QP, initvals) -> RawResult:
        key = _dims(qp)
        new = key != self._key or self._solver is None
        if new:
            self._pattern(key)
        Px, Ax, lo, up = self._data(qp)
        n, m_in, m_eq, box = key
        if new:
            sp = self._sp
            P = sp.csc_matrix((Px, *self._p_struct), shape=(n, n))
            A = sp.csc_matrix((Ax, *self._a_struct), shape=self._a_shape)
            solver = self._osqp.OSQP()
            solver.setup(P, qp.q, A, lo, up, **self.options)
            self._solver = solver
        else:
            self._solver.update(q=qp.q, l=lo, u=up, Px=Px, Ax=Ax)
        if initvals is not None:
            self._solver.warm_start(x=np.asarray(initvals, dtype=float))
        res = self._solver.solve(raise_error=False)
        info = res.info
        found = info.status_val == self._solved
        y = res.y
        return (res.x, found, str(info.status), int(info.iter), float(info.run_time),
                y[m_in:m_in + m_eq] if m_eq else None, y[:m_in] if m_in else None,
                y[m_in + m_eq:] if box else None)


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
        A = np.asfortranarray(qp.A) if m_eq else None
        G = np.asfortranarray(qp.G) if m_in else None
        P = qp.P.T if qp.P.flags.c_contiguous else np.asfortranarray(qp.P)  # symmetric
        args = (P, qp.q, A, qp.b if m_eq else None, G, None, qp.h if m_in else None,
                qp.lb, qp.ub)
        if key != self._key or self._solver is None:
            solver = self._piqp.DenseSolver()
            for k, v in self.options.items():
                setattr(solver.settings, k, v)
            solver.settings.compute_timings = True
            solver.setup(*args)
            self._solver, self._key = solver, key
        else:
            self._solver.update(*args)
        status = self._solver.solve()
        r = self._solver.result
        info = r.info
        return (r.x.copy(), status == self._solved, str(status.name), int(info.iter),
                float(info.run_time), r.y.copy() if m_eq else None,
                (r.z_u - r.z_l) if m_in else None, (r.z_bu - r.z_bl) if box else None)


# --------------------------------------------------------------------------- clarabel


class ClarabelDirect(QPBackend):
    """``clarabel.DefaultSolver`` with a zero cone (equalities) and a nonnegative cone."""

    name = "direct:clarabel"
    solver_key = "clarabel"

    def __init__(self, settings="default", time_limit=None):
        super().__init__(settings, time_limit)
        import clarabel
        import scipy.sparse as sp

        self._cl, self._sp = clarabel, sp
        st = clarabel.DefaultSettings()
        for k, v in self.options.items():
            setattr(st, k, v)
        self._settings = st

    def _solve(self, qp: QP, initvals) -> RawResult:
        cl = self._cl
        n, m_in, m_eq, box = _dims(qp)
        blocks, rhs = [], []
        if m_eq:
            blocks.append(qp.A)
            rhs.append(qp.b)
        if m_in:
            blocks.append(qp.G)
            rhs.append(qp.h)
        eye = np.eye(n)
        iu = il = None
        if qp.ub is not None:
            iu = np.flatnonzero(np.isfinite(qp.ub))
            blocks.append(eye[iu])
            rhs.append(qp.ub[iu])
        if qp.lb is not None:
            il = np.flatnonzero(np.isfinite(qp.lb))
            blocks.append(-eye[il])
            rhs.append(-qp.lb[il])
        M = np.concatenate(blocks) if blocks else np.zeros((0, n))
        rhs = np.concatenate(rhs) if rhs else np.zeros(0)
        cones = []
        if m_eq:
            cones.append(cl.ZeroConeT(m_eq))
        if M.shape[0] > m_eq:
            cones.append(cl.NonnegativeConeT(M.shape[0] - m_eq))
        # dense → csc drops structural zeros (smaller KKT than a dense pattern); the
        # conversion is most of this backend's overhead (scipy validation, ~40 µs/matrix)
        P, Mc = self._sp.csc_matrix(np.triu(qp.P)), self._sp.csc_matrix(M)
        solver = cl.DefaultSolver(P, qp.q, Mc, rhs, cones, self._settings)
        r = solver.solve()
        found = r.status == cl.SolverStatus.Solved
        zc = np.asarray(r.z)
        z_box = None
        if box:
            z_box = np.zeros(n)
            k = m_eq + m_in
            if iu is not None:
                z_box[iu] += zc[k:k + iu.size]
                k += iu.size
            if il is not None:
                z_box[il] -= zc[k:k + il.size]
        return (np.asarray(r.x), found, str(r.status), int(r.iterations), float(r.solve_time),
                zc[:m_eq] if m_eq else None, zc[m_eq:m_eq + m_in] if m_in else None, z_box)


# --------------------------------------------------------------------------- quadprog


class QuadprogDirect(QPBackend):
    """``quadprog.solve_qp(G=P, a=−q, C, b, meq)`` with constraints Cᵀx ≥ b; P must be PD."""

    name = "direct:quadprog"
    solver_key = "quadprog"

    def __init__(self, settings="default", time_limit=None):
        super().__init__(settings, time_limit)
        import quadprog

        self._qp_solve = quadprog.solve_qp

    def _solve(self, qp: QP, initvals) -> RawResult:
        n, m_in, m_eq, box = _dims(qp)
        rows, rhs = [], []  # as  rows · x ≤ rhs ; quadprog gets C = −rowsᵀ, b = −rhs
        if m_eq:
            rows.append(qp.A)
            rhs.append(qp.b)
        if m_in:
            rows.append(qp.G)
            rhs.append(qp.h)
        iu = il = None
        if box:
            eye = np.eye(n)
            if qp.ub is not None:
                iu = np.flatnonzero(np.isfinite(qp.ub))
                rows.append(eye[iu])
                rhs.append(qp.ub[iu])
            if qp.lb is not None:
                il = np.flatnonzero(np.isfinite(qp.lb))
                rows.append(-eye[il])
                rhs.append(-qp.lb[il])
        neg_q = -qp.q
        t0 = perf_counter_ns()
        try:
            if rows:
                C = -np.concatenate(rows).T
                b = -np.concatenate(rhs)
                t0 = perf_counter_ns()
                x, _, _, iters, lam, _ = self._qp_solve(qp.P, neg_q, C, b, m_eq)
            else:
                x, _, _, iters, lam, _ = self._qp_solve(qp.P, neg_q)
        except ValueError as exc:  # "constraints are inconsistent, no solution", not PD, ...
            return None, False, str(exc), None, (perf_counter_ns() - t0) * 1e-9, None, None, None
        t = (perf_counter_ns() - t0) * 1e-9
        z_box = None
        if box:
            z_box = np.zeros(n)
            k = m_eq + m_in
            if iu is not None:
                z_box[iu] += lam[k:k + iu.size]
                k += iu.size
            if il is not None:
                z_box[il] -= lam[k:k + il.size]
        return (x, True, "optimal", int(iters[0]), t, lam[:m_eq] if m_eq else None,
                lam[m_eq:m_eq + m_in] if m_in else None, z_box)


# --------------------------------------------------------------------------- registry

_DIRECT = (("daqp", "daqp", DaqpDirect), ("proxqp", "proxsuite", ProxqpDirect),
           ("osqp", "osqp", OsqpDirect), ("piqp", "piqp", PiqpDirect),
           ("clarabel", "clarabel", ClarabelDirect), ("quadprog", "quadprog", QuadprogDirect))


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
