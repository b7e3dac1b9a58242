"""Method ``nlp_path`` of the ``redundancy`` family: one casadi NLP over a subsampled path, the
whole-path yardstick of the per-step methods.  Knots q_0..q_N at path samples t_k (uniform in
index), executed by linear interpolation in joint space between knots (piecewise-constant q̇),
which is how the plan is judged: on every control sample, like the step-wise methods.

    max mean over all points of w(q)  (or of log w)
    s.t. |x(q(t)) − x_d(t)| ≤ ε per task row at every knot and at ``checks`` interior points
         per interval (q(t) the interpolated configuration there),
         q_min ≤ q_k ≤ q_max,  |q_{k+1} − q_k| ≤ q̇max (t_{k+1} − t_k) (1 − 1e-6),
         q_0 = the start configuration.

ε = ``tube`` × the instance's tolerance / sqrt(rows of that kind) (a box inside the tolerance
ball, instance.tube_bounds; ``tube = 0`` with ``checks = 0`` gives the equality NLP).  Linear
interpolation keeps both limits: positions by convexity of the box, speeds because each
interval's velocity is the constant (q_{k+1} − q_k)/Δt.  w = sqrt(det(J_r J_rᵀ)) from the
robot's casadi Jacobian by the Cholesky product (problems/kinematics.py, exact derivatives);
the orientation rows are the skew part of R_dᵀR(q) (zero iff R = R_d near the solution).
Constraints and objective are casadi ``map``s over the points, the interpolation one sparse
product.  Started from the trajectory of a per-step method at its defaults (``start``:
``qp_tube``, the suite's best, inside the limits and the tracking tube, so that Ipopt starts
feasible and ends at least as high; or ``gradient_projection``) at the knots, clipped into the
position limits; that run is part of ``setup_time_s`` (the message says so).

The answer is returned as the solver gives it, never clipped into the limits (the suite's limit
checks judge it), with the NLP it answers (:class:`PathNLP`): the verdict ``solved`` is the
suite's KKT re-measurement on the NLP's own functions (bench/verdicts.py ``nlp_kkt``), not the
solver's flag, which only decides the message.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.backends.nlp import nlp_backend
from bench.registry import Choice, Ctx, IntRange, Param, Range
from bench.verdicts import KKT, nlp_kkt
from problems import codegen
from problems.kinematics import sx_manipulability
from problems.redundancy.instance import NLPCheck, RedundancyOutput, tube_bounds
from problems.redundancy.resolved_rate import GP_GAIN
from problems.redundancy.scales import speed_gain
from problems.redundancy.steps import run_steps

#: speed bound shrink (Ipopt satisfies bounds to ~1e-8 relative; the suite checks at 1e-6)
VEL_MARGIN = 1e-6

#: Ipopt's options for a start near the optimum (the ``warm`` parameter)
IPOPT_WARM = {"ipopt": {"bound_push": 1e-9, "bound_frac": 1e-9, "mu_init": 1e-6}}

NLP_PARAMS = (
    Param(
        "knots",
        "int",
        200,
        "path knots of the NLP (subsampled from the control grid)",
        min=3,
        max=400,
        space=IntRange(50, 400, log=True),
    ),
    Param(
        "checks",
        "int",
        3,
        "interior points per knot interval where the interpolated plan must track too",
        min=0,
        max=20,
    ),
    Param(
        "tube",
        "float",
        0.9,
        "tracking box half-width at every point, as a fraction of the instance tolerance",
        min=0.0,
        max=1.0,
        space=Range(0.5, 0.99),
    ),
    Param(
        "start",
        "str",
        "qp_tube",
        "the warm start: the trajectory of qp_tube or of gradient_projection at its defaults "
        "(run in setup), at the knots",
        choices=("qp_tube", "gradient_projection"),
    ),
    Param(
        "warm",
        "bool",
        True,
        "Ipopt warm-started from the start trajectory (a feasible point near the optimum): "
        "the start kept where it is inside its bounds (bound_push = bound_frac = 1e-9) and a "
        "small first barrier parameter (mu_init = 1e-6); false: Ipopt's cold defaults",
    ),
    Param(
        "compiled",
        "bool",
        True,
        "the NLP's functions compiled to C (casadi's generated code, cached per machine: the "
        "first case of a robot, task and size compiles in setup) instead of casadi's virtual "
        "machine; the same NLP, about ten times faster iterations",
    ),
    Param(
        "objective",
        "str",
        "sum_w",
        "maximise the mean of w or of log w over knots and interior points",
        choices=("sum_w", "sum_log_w"),
        space=Choice("sum_w", "sum_log_w"),
    ),
)


def knot_index(T: int, knots: int) -> np.ndarray:
    """Path sample indices of the NLP knots (first and last included)."""
    return np.unique(np.linspace(0, T - 1, min(knots, T)).round().astype(int))


def interpolate(t_knots: np.ndarray, Q_knots: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Joint-space linear interpolation of the knot plan (N, n) onto the times ``t`` (T, n)."""
    j = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, len(t_knots) - 2)
    s = ((t - t_knots[j]) / (t_knots[j + 1] - t_knots[j]))[:, None]
    return (1.0 - s) * Q_knots[j] + s * Q_knots[j + 1]


def check_points(idx: np.ndarray, checks: int, t: np.ndarray):
    """The NLP's points after q_0: per knot interval ``checks`` interior control samples, then
    the knot. Returns (sample indices (P,), and the triplets (knot, point, weight) of the
    interpolation q(point) = Σ weight · q_knot)."""
    Wi, Wj, Wv, pts = [], [], [], []
    for k in range(len(idx) - 1):
        a, b = int(idx[k]), int(idx[k + 1])
        for c in range(1, checks + 1):
            i = round(a + (b - a) * c / (checks + 1))
            if a < i < b and (not pts or pts[-1] != i):
                s = (t[i] - t[a]) / (t[b] - t[a])
                j = len(pts)
                Wi += [k, k + 1]
                Wj += [j, j]
                Wv += [1.0 - s, s]
                pts.append(i)
        Wi.append(k + 1)
        Wj.append(len(pts))
        Wv.append(1.0)
        pts.append(b)
    return np.asarray(pts), (Wi, Wj, Wv)


@dataclass
class PathNLP:
    """The NLP ``nlp_path`` poses: min f(x) s.t. lbg ≤ g(x, p) ≤ ubg, lbx ≤ x ≤ ubx, with the
    casadi expressions ``sym`` = (x, f, g, p) and the parameter value ``p``. Its KKT
    functions (∇f, g, ∂g/∂x, sparse) are built on first use, in evaluate, outside the
    method's timed setup, and kept for the next repeat."""

    sym: tuple
    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    _fn: Any = None

    def kkt(self, x: np.ndarray, active_tol: float) -> KKT:
        """Constraint violation and NNLS-fitted stationarity at x (bench/verdicts.py)."""
        import casadi as ca

        if self._fn is None:
            xs, f, g, ps = self.sym
            self._fn = ca.Function("kkt", [xs, ps], [ca.gradient(f, xs), g, ca.jacobian(g, xs)])
        gf, g, J = self._fn(x, self.p)
        return nlp_kkt(
            x,
            np.asarray(gf, float).ravel(),
            np.asarray(g, float).ravel(),
            J.sparse(),
            self.lbx,
            self.ubx,
            self.lbg,
            self.ubg,
            active_tol,
        )


def warm_start(inst, method: str) -> np.ndarray:
    """The joint trajectory (T, n) of ``method`` at its defaults on the instance (qp_tube on
    direct:daqp, or gradient_projection); where a run stops early, its last sample is held."""
    from types import SimpleNamespace

    if method == "gradient_projection":
        return run_steps(inst, "gradient_projection", k_w=speed_gain(inst, GP_GAIN)).q
    from problems.redundancy.qp_tube import TUBE_PARAMS, TubeRun

    mp = {p.name: p.default for p in TUBE_PARAMS}
    ctx = SimpleNamespace(
        instance=inst, method_params=mp, backend="direct:daqp", settings="default", time_limit=None
    )
    Q = TubeRun(ctx)().q
    T = inst.path.steps
    return Q if len(Q) == T else np.vstack((Q, np.repeat(Q[-1:], T - len(Q), axis=0)))


def prepare_nlp_path(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    """Build the NLP once (setup, with its warm start); ``solve`` solves it."""
    import casadi as ca

    inst = ctx.instance
    mp = ctx.method_params
    r, rows, sp = inst.robot, inst.rows, inst.path
    n = r.n
    idx = knot_index(sp.steps, mp["knots"])
    N = len(idx)
    tk = sp.t[idx]
    C = int(mp["checks"])
    if C and not mp["tube"] > 0.0:
        raise ValueError(
            "nlp_path: tube = 0 makes every point an equality; use checks = 0 "
            "with it (interior points would overconstrain the plan)"
        )
    fk, jac = r.casadi_fk(), r.casadi_jacobian()
    qs = ca.SX.sym("q", n)
    w = sx_manipulability(jac(qs)[list(rows), :])
    wexpr = ca.log(w) if mp["objective"] == "sum_log_w" else w
    wfun = ca.Function("w", [qs], [wexpr])
    pos_rows = [i for i in rows if i < 3]
    Tq = fk(qs)
    P12 = ca.SX.sym("P", 12)  # p_d (3) and R_d column-major (9)
    res = [(Tq[:3, 3] - P12[:3])[pos_rows]]
    if inst.orient:
        M = ca.reshape(P12[3:], 3, 3).T @ Tq[:3, :3]
        rot = 0.5 * ca.vertcat(M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1])
        res.append(rot[[i - 3 for i in rows if i >= 3]])
    cfun = ca.Function("c", [qs, P12], [ca.vertcat(*res)])

    pts, (Wi, Wj, Wv) = check_points(idx, C, sp.t)
    P = len(pts)
    W = ca.DM(ca.Sparsity.triplet(N, P, Wi, Wj), Wv)
    X = ca.MX.sym("X", n, N)
    Xp = ca.mtimes(X, W)
    Pv = ca.MX.sym("P", 12, P)
    f = -ca.sum2(wfun.map(P)(Xp)) / P
    g_task = cfun.map(P)(Xp, Pv)
    g_vel = X[:, 1:] - X[:, :-1]
    g = ca.vertcat(ca.vec(g_task), ca.vec(g_vel))
    eps_row = tube_bounds(inst, float(mp["tube"]))
    eps = np.tile(eps_row, P)  # g_task is (r, P), vec by columns
    dt = np.diff(tk)
    qd_bound = inst.qd_max * (1.0 - VEL_MARGIN)
    vb = (qd_bound[None, :] * dt[:, None]).ravel()
    lbg = np.r_[-eps, -vb]
    ubg = np.r_[eps, vb]
    lbx = np.tile(inst.q_min, N)
    ubx = np.tile(inst.q_max, N)
    lbx[:n] = ubx[:n] = inst.q0
    pval = np.vstack((sp.p[pts].T, sp.R[pts].transpose(0, 2, 1).reshape(P, 9).T))
    q_init = warm_start(inst, mp["start"])  # in setup, like building the NLP
    x0 = np.clip(q_init[idx], inst.q_min, inst.q_max).ravel()
    x0[:n] = inst.q0
    warm = mp["warm"] and ctx.backend == "casadi:ipopt"
    nb = nlp_backend(
        ctx.backend, ctx.settings, ctx.time_limit, options=IPOPT_WARM if warm else None
    )
    nlp = {"x": ca.vec(X), "f": f, "g": g, "p": ca.vec(Pv)}
    if mp["compiled"] and ctx.backend == "casadi:ipopt" and codegen.probe()[0]:
        nlp = str(codegen.compiled_nlp(nlp, "tb_rdnlp"))
    h = nb.build(nlp)
    pv = pval.ravel(order="F")
    problem = PathNLP((ca.vec(X), f, g, ca.vec(Pv)), pv, lbx, ubx, lbg, ubg)
    t_grid = sp.t
    note = (
        f"NLP on {N} knots + {P - (N - 1)} interior points of the {sp.steps}-sample path, "
        "executed by linear interpolation and judged on every control sample; warm start: "
        f"the {mp['start']} run (in setup_time_s)"
    )

    def solve() -> RedundancyOutput:
        res = nb.solve(h, x0, lbx, ubx, lbg, ubg, p=pv)
        if res.x is None or not np.isfinite(res.x).all():
            return RedundancyOutput(
                tk[:1],
                inst.q0[None, :].copy(),
                failed_at=0,
                fail_msg=f"NLP failed: {res.status}",
                solver_status=res.status,
                note=note,
            )
        Qk = res.x.reshape(N, n)  # as returned: the limit checks judge it, unclipped
        return RedundancyOutput(
            t_grid,
            interpolate(tk, Qk, t_grid),
            None,
            iterations=res.iterations,
            objective=-res.f,
            fail_msg="" if res.found else f"the NLP solver reports {res.status}",
            solver_status=res.status,
            note=note,
            nlp=NLPCheck(idx, pts, eps_row, qd_bound, res.x.copy(), problem),
        )

    return solve
