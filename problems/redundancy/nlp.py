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
product.  Started from the ``gradient_projection`` trajectory at the knots, clipped into the
position limits; that run is part of ``setup_time_s`` (the message says so).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.backends.nlp import nlp_backend
from bench.registry import Choice, Ctx, Param, Range
from problems.kinematics import sx_manipulability
from problems.redundancy.instance import NLPCheck, RedundancyOutput, tube_bounds
from problems.redundancy.steps import run_steps

#: speed bound shrink (Ipopt satisfies bounds to ~1e-8 relative; the suite checks at 1e-6)
VEL_MARGIN = 1e-6

NLP_PARAMS = (
    Param(
        "knots",
        "int",
        200,
        "path knots of the NLP (subsampled from the control grid)",
        min=3,
        max=400,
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


def prepare_nlp_path(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    """Build the NLP once (setup, with the gradient_projection start); ``solve`` solves it."""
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
    q_init = run_steps(inst, "gradient_projection").q  # part of setup, like building the NLP
    x0 = np.clip(q_init[idx], inst.q_min, inst.q_max).ravel()
    x0[:n] = inst.q0
    nb = nlp_backend(ctx.backend, ctx.settings, ctx.time_limit)
    h = nb.build({"x": ca.vec(X), "f": f, "g": g, "p": ca.vec(Pv)})
    pv = pval.ravel(order="F")
    t_grid = sp.t
    note = (
        f"NLP on {N} knots + {P - (N - 1)} interior points of the {sp.steps}-sample path, "
        "executed by linear interpolation and judged on every control sample; warm start: "
        "the gradient_projection run (in setup_time_s)"
    )

    def solve() -> RedundancyOutput:
        res = nb.solve(h, x0, lbx, ubx, lbg, ubg, p=pv)
        if res.x is None:
            return RedundancyOutput(
                tk[:1],
                inst.q0[None, :].copy(),
                failed_at=0,
                fail_msg=f"NLP failed: {res.status}",
                solver_status=res.status,
                note=note,
            )
        Qk = np.clip(res.x.reshape(N, n), inst.q_min, inst.q_max)
        return RedundancyOutput(
            t_grid,
            interpolate(tk, Qk, t_grid),
            None,
            iterations=res.iterations,
            objective=-res.f,
            failed_at=None if res.found else 0,
            fail_msg="" if res.found else f"NLP not solved: {res.status}",
            solver_status=res.status,
            note=note,
            nlp=NLPCheck(idx, pts, eps_row, qd_bound, res.found),
        )

    return solve
