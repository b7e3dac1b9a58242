"""Time-domain direct transcription of the min_time problem in the path coordinate, free
final time, built once per instance and reused across calls.

K uniform time nodes t_k = k T/(K−1), h = T/(K−1) (third order: one variable per interval,
chained equal, so that the KKT matrix is banded).  Second order (no jerk limit): states
(s_k, ṡ_k), control u_k = s̈ constant on each interval, integrated exactly
(s_{k+1} = s_k + h ṡ_k + h² u_k/2, ṡ_{k+1} = ṡ_k + h u_k); the joint limits at both ends of
every interval with that interval's u_k (the same "Interpolation" rule as the path-domain
methods).  Third order (a jerk limit): a triple integrator, states (s, ṡ, s̈), control
u_k = s⃛ constant on each interval (s_{k+1} = s + h ṡ + h² s̈/2 + h³ u/6, ṡ_{k+1} = ṡ + h s̈ +
h² u/2, s̈_{k+1} = s̈ + h u); velocity, acceleration and torque at the nodes, the joint jerk
q⃛ = q' s⃛ + 3 q'' ṡ s̈ + q''' ṡ³ at both ends of every interval; rest to rest means
ṡ = s̈ = 0 at both ends.  Minimise T.

What the solver sees is normalised (problems/min_time/path_data.py): time in units of
T0 = 1/√B, every row divided by its own limit, so the NLP is O(1) at every scale of the path
and its limits.  On a straight joint-space line (q' constant, q'' = q''' = 0) the kinematic
rows are exactly bounds on ṡ, s̈ or s⃛ and are given to the solver as variable bounds.

The NLP is one casadi SX function per interval (path, RNEA, rows), ``map``-ped over the K−1
intervals in an MX graph, so its derivatives (exact Hessian) are maps of SX derivatives;
with ``codegen`` the NLP functions are compiled to C (casadi's JIT through the system C
compiler) once per instance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from time import perf_counter_ns

import numpy as np

from problems.min_time.path_data import path_coefficients, second_order_rows, time_scale


@dataclass
class CollocationResult:
    ok: bool
    status: str
    iterations: int | None
    T: float
    t: np.ndarray | None  # (K,) time nodes (s)
    s: np.ndarray | None
    sd: np.ndarray | None
    sdd: np.ndarray | None  # third order: s̈ at the nodes
    u: np.ndarray | None  # (K−1,) s̈ (second order) or s⃛ (third order) per interval
    solver_time_s: float  # Ipopt's own wall time, summed over the solves
    timings: dict  # where the time went (casadi stats t_wall_*, summed; s)
    solves: int = 1  # 1 + re-solves after a dropped row was found violated
    x: np.ndarray | None = None  # the normalised solution (a warm start)


KINDS = ("vel", "acc", "tau", "jerk")


def binding_rows(inst, grid, tp_sources=None) -> dict[str, tuple[int, ...]]:
    """The joints whose rows the time-domain NLP carries, per kind: for velocity the joints
    that set the velocity bound somewhere on the grid (argmin_j q̇max_j/|q'_j|), for
    acceleration and torque those whose rows survive the path-domain pruning somewhere
    (``tp_sources``, problems/min_time/socp.py), every joint for jerk.  The rest are checked
    on the solution (:meth:`CollocationNLP.violated`) and added back if violated."""
    n = inst.n
    co = path_coefficients(inst, grid)
    sel = {k: () for k in KINDS}
    if inst.qd_max is not None:
        with np.errstate(divide="ignore"):
            r = inst.qd_max / np.abs(co.qs)
        sel["vel"] = tuple(sorted(set(np.argmin(r, axis=1).tolist())))
    if tp_sources is None:
        for k, lim in (("acc", inst.qdd_max), ("tau", inst.tau_max)):
            sel[k] = tuple(range(n)) if lim is not None else ()
    else:
        for k in ("acc", "tau"):
            sel[k] = tuple(sorted(j for kk, j in tp_sources if kk == k))
    if inst.qddd_max is not None:
        sel["jerk"] = tuple(range(n))
    return sel


class CollocationNLP:
    """The NLP of the module docstring for ``inst`` with K nodes and the rows ``select``
    (kind -> joints; built in the constructor; :meth:`solve` runs it from a guess)."""

    def __init__(
        self,
        inst,
        grid: np.ndarray,
        select: dict | None = None,
        backend: str = "casadi:ipopt",
        settings: str = "default",
        time_limit: float | None = None,
        codegen: bool = False,
        ipopt: dict | None = None,
    ) -> None:
        import casadi as ca

        from bench.backends.nlp import nlp_backend

        t_build = perf_counter_ns()
        K = len(grid)
        self.inst, self.K = inst, K
        self.order = 3 if inst.qddd_max is not None else 2
        rows = second_order_rows(inst, path_coefficients(inst, grid))
        self.T0 = T0 = 1.0 / math.sqrt(time_scale(rows))
        self.straight = straight = bool(inst.straight)
        self.select = sel = {k: tuple(v) for k, v in (select or binding_rows(inst, grid)).items()}
        qd, qdd, qddd, tau = inst.qd_max, inst.qdd_max, inst.qddd_max, inst.tau_max
        # ---------------- per-interval function F(τ̃, z_k, z_{k+1}, u_k) -> rows
        nz = self.order  # (s, ṽ[, ã])
        h = ca.SX.sym("h")  # this interval's (normalised) duration
        zk, zk1, uk = ca.SX.sym("zk", nz), ca.SX.sym("zk1", nz), ca.SX.sym("u")
        if self.order == 2:
            dyn = [zk1[0] - zk[0] - h * zk[1] - 0.5 * h**2 * uk, zk1[1] - zk[1] - h * uk]
        else:
            dyn = [
                zk1[0] - zk[0] - h * zk[1] - 0.5 * h**2 * zk[2] - h**3 * uk / 6.0,
                zk1[1] - zk[1] - h * zk[2] - 0.5 * h**2 * uk,
                zk1[2] - zk[2] - h * uk,
            ]
        out, lo, hi = list(dyn), [0.0] * len(dyn), [0.0] * len(dyn)
        s_sym = ca.SX.sym("s")
        q_, qs_, qss_ = inst.path.casadi(s_sym)
        outs = [q_, qs_, qss_] + ([_third(inst.path, s_sym)] if self.order == 3 else [])
        pf = ca.Function("p", [s_sym], outs)
        rnea = inst.robot.casadi_rnea() if tau is not None and sel["tau"] else None

        def add(expr, joints, lim):
            if not joints:
                return
            J = list(joints)
            out.append(expr[J] / ca.DM(lim[J]))
            lo.extend([-1.0] * len(J)), hi.extend([1.0] * len(J))

        for z, left in ((zk, True), (zk1, False)):
            P = pf(z[0])
            q, qs, qss = P[0], P[1], P[2]
            v = z[1]
            acc = z[2] if self.order == 3 else uk  # s̈ (normalised)
            node = self.order == 2 or left  # third order: node rows once per node
            if qd is not None and not straight and left:
                add(qs * v, sel["vel"], qd * T0)
            if qdd is not None and not straight and node:
                add(qss * v**2 + qs * acc, sel["acc"], qdd * T0**2)
            if rnea is not None and node:
                add(rnea(q, qs * v / T0, (qss * v**2 + qs * acc) / T0**2), sel["tau"], tau)
            if self.order == 3 and not straight:
                add(qs * uk + 3 * qss * v * z[2] + P[3] * v**3, sel["jerk"], qddd * T0**3)
        F = ca.Function("F", [h, zk, zk1, uk], [ca.vertcat(*out)])
        self.nrow = F.size1_out(0)
        # ---------------- the NLP: x = [T̃ or h (K−1), Z (nz × K, column-major), U (K−1)].
        # Third order: one duration per interval, all equal (h_{k+1} = h_k), instead of one
        # T shared by every row, which is a dense row and column of the KKT matrix: measured,
        # the banded form is 4× faster per Ipopt iteration there; second order: one T (fewer
        # iterations, the same time per iteration)
        self.chain = chain = self.order == 3
        nh = K - 1 if chain else 1
        self.oz, self.ou = nh, nh + nz * K
        nx = nh + nz * K + (K - 1)
        x = ca.MX.sym("x", nx)
        Z = ca.reshape(x[self.oz : self.ou], nz, K)
        U = ca.reshape(x[self.ou :], 1, K - 1)
        Hh = x[:nh].T if chain else ca.repmat(x[0] / (K - 1), 1, K - 1)
        G = F.map(K - 1, "serial")(Hh, Z[:, :-1], Z[:, 1:], U)
        g = [ca.vec(G)] + ([x[1:nh] - x[: nh - 1]] if chain else [])
        self.lbg = np.concatenate([np.tile(lo, K - 1), np.zeros(nh - 1)])
        self.ubg = np.concatenate([np.tile(hi, K - 1), np.zeros(nh - 1)])
        self.nz, self.nx = nz, nx
        self.lbx, self.ubx = self._bounds(nx, nz)
        nlp = {"x": x, "f": ca.sum1(x[:nh]), "g": ca.vertcat(*g)}
        self._nlp = nlp_backend(backend, settings, time_limit, options={"ipopt": dict(ipopt or {})})
        self.codegen = ""
        if codegen:
            self.codegen = compiled_nlp(nlp)
            nlp = self.codegen
        self._handle = self._nlp.build(nlp)
        self.build_time_s = (perf_counter_ns() - t_build) * 1e-9

    def _bounds(self, nx, nz):
        inst, K, T0 = self.inst, self.K, self.T0
        lbx, ubx = np.full(nx, -np.inf), np.full(nx, np.inf)
        lbx[: self.oz] = 1e-9 / (K - 1 if self.chain else 1)
        zl, zu = np.full((nz, K), -np.inf), np.full((nz, K), np.inf)
        zl[0], zu[0] = 0.0, 1.0
        zl[1] = 0.0
        zl[:, 0] = zu[:, 0] = 0.0  # s = ṡ (= s̈) = 0 at the start
        zl[0, -1] = zu[0, -1] = 1.0
        zl[1:, -1] = zu[1:, -1] = 0.0  # at rest at the end
        ul, uu = np.full(K - 1, -np.inf), np.full(K - 1, np.inf)
        if self.straight:  # q' constant: every kinematic row is a bound on ṽ, ã or the control
            qs0 = np.abs(inst.path(np.array([0.5]), 1)[0])
            mv = qs0 > 0
            if inst.qd_max is not None:
                zu[1, 1:-1] = float(np.min(inst.qd_max[mv] * T0 / qs0[mv]))
            if inst.qdd_max is not None:
                ab = float(np.min(inst.qdd_max[mv] * T0**2 / qs0[mv]))
                if self.order == 2:
                    ul[:], uu[:] = -ab, ab
                else:
                    zl[2, 1:-1], zu[2, 1:-1] = -ab, ab
            if self.order == 3:
                jb = float(np.min(inst.qddd_max[mv] * T0**3 / qs0[mv]))
                ul[:], uu[:] = -jb, jb
        lbx[self.oz : self.ou] = zl.ravel(order="F")
        ubx[self.oz : self.ou] = zu.ravel(order="F")
        lbx[self.ou :], ubx[self.ou :] = ul, uu
        return lbx, ubx

    # ------------------------------------------------------------------ guesses
    def guess_from_law(self, law) -> np.ndarray:
        """x0 from a time law s(t) (s, ṡ[, s̈] at K uniform nodes over its duration)."""
        T = float(law.duration)
        K, T0 = self.K, self.T0
        t = np.linspace(0.0, T, K)
        s, sd, sdd = law(t)
        sdd = np.broadcast_to(np.asarray(sdd, float), s.shape)
        Z = [np.clip(s, 0, 1), np.maximum(sd, 0.0) * T0]
        if self.order == 3:
            Z.append(sdd * T0**2)
            u = np.diff(sdd) / (T / (K - 1)) * T0**3
        else:
            u = 0.5 * (sdd[:-1] + sdd[1:]) * T0**2
        Z = np.vstack(Z)
        Z[:, 0] = 0.0
        Z[0, -1] = 1.0
        Z[1:, -1] = 0.0
        hh = np.full(self.oz, T / T0 / (K - 1)) if self.chain else [T / T0]
        return np.clip(np.concatenate([hh, Z.ravel(order="F"), u]), self.lbx, self.ubx)

    # ------------------------------------------------------------------ solve
    def solve_once(self, x0: np.ndarray) -> CollocationResult:
        r = self._nlp.solve(self._handle, x0, self.lbx, self.ubx, self.lbg, self.ubg)
        try:
            st = self._handle.stats()
        except Exception:  # noqa: BLE001 - a failing solver is a result
            st = {}
        timings = {
            k[len("t_wall_") :]: float(v) for k, v in st.items() if k.startswith("t_wall_") and v
        }
        if r.x is None or not r.found:
            return CollocationResult(
                False,
                r.status,
                r.iterations,
                math.nan,
                None,
                None,
                None,
                None,
                None,
                r.solve_time_s,
                timings,
            )
        X = r.x
        nz, K, T0 = self.nz, self.K, self.T0
        T = float(np.sum(X[: self.oz])) * T0
        Z = X[self.oz : self.ou].reshape((nz, K), order="F")
        U = X[self.ou :]
        sdd = Z[2] / T0**2 if nz == 3 else None
        u = U / T0**nz  # s̈ = ũ/T0² (second order) or s⃛ = ũ/T0³ (third order)
        return CollocationResult(
            True,
            r.status,
            r.iterations,
            T,
            np.linspace(0.0, T, K),
            Z[0],
            Z[1] / T0,
            sdd,
            u,
            r.solve_time_s,
            timings,
            1,
            X,
        )

    def violated(self, r: CollocationResult, tol: float = 1e-6) -> dict[str, tuple[int, ...]]:
        """(kind -> joints) of the rows left out of the NLP that the solution ``r`` violates
        by more than ``tol`` (relative), evaluated where the NLP would have put them."""
        inst, n = self.inst, self.inst.n
        sL, sR = r.s[:-1], r.s[1:]
        vL, vR = r.sd[:-1], r.sd[1:]
        if self.order == 2:
            ends = [(sL, vL, r.u), (sR, vR, r.u)]
        else:
            ends = [(r.s[1:-1], r.sd[1:-1], r.sdd[1:-1])]
        bad: dict[str, set] = {k: set() for k in KINDS}

        def check(kind, val, lim):
            left = [j for j in range(n) if j not in self.select[kind]]
            if lim is None or not left:
                return
            exc = np.max(np.abs(val[:, left]) / lim[left], axis=0) - 1.0
            bad[kind] |= {left[i] for i in np.flatnonzero(exc > tol)}

        for s, v, a in ends:
            qs, qss = inst.path(s, 1), inst.path(s, 2)
            check("vel", qs * v[:, None], inst.qd_max)
            qdd = qss * (v**2)[:, None] + qs * a[:, None]
            check("acc", qdd, inst.qdd_max)
            if inst.tau_max is not None:
                q = inst.path(s)
                check(
                    "tau",
                    np.array([inst.inv_dyn(x, y, z) for x, y, z in zip(q, qs * v[:, None], qdd)]),
                    inst.tau_max,
                )
        return {k: tuple(sorted(v)) for k, v in bad.items() if v}


#: flags of the collocation NLP's library (-O1: it compiles in a third of -O2's time, and
#: the generated code is straight-line arithmetic that -O2 barely speeds up)
COLLOC_CFLAGS = ("-O1", "-shared", "-fPIC")


def compiled_nlp(nlp: dict) -> str:
    """Path of a shared library of the NLP's functions (f, g, their derivatives, the exact
    Hessian of the Lagrangian): casadi's ``generate_dependencies`` of an Ipopt solver on
    ``nlp``, compiled by the engine's codegen helper (problems/codegen.py: compiler, cache
    keyed by the source's sha256, compiled once per machine)."""
    import os
    import tempfile
    from pathlib import Path

    import casadi as ca

    from problems.codegen import compile_library

    with tempfile.TemporaryDirectory() as d:
        cwd = os.getcwd()
        try:
            os.chdir(d)
            ca.nlpsol(
                "tb_colloc", "ipopt", nlp, {"ipopt": {"print_level": 0}, "print_time": False}
            ).generate_dependencies("tb_colloc.c")
            src = Path(d, "tb_colloc.c").read_text()
        finally:
            os.chdir(cwd)
    return str(compile_library(src, COLLOC_CFLAGS, prefix="colloc_"))


def _third(path, s):
    """Symbolic q'''(s) of the natural spline (piecewise constant 6A)."""
    import casadi as ca

    out = None
    for k in range(len(path.knots) - 2, -1, -1):
        val = ca.DM(6.0 * path.A[k])
        out = val if out is None else ca.if_else(s < path.knots[k + 1], val, out)
    return out
