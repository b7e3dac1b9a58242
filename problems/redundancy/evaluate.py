"""Evaluation of the ``redundancy`` family: the suite re-measures tracking error,
manipulability w (seed 2.76) and both limits from the returned q trajectory with the robot
engine, independently of the method; the two verdicts; the metric columns; the series for
rerun and the report.

* ``solved`` (the method solved the problem it poses, every step): for a per-step QP method
  (``qp``, ``qp_tube``, the peer ``pink``) the suite's residuals of every step's QP as the
  method posed it — primal residual, dual residual and duality gap of the solver's
  primal-dual answer (bench/backends/qp.py) — all within the accuracy preset's tolerance, and
  on a sample of steps (REFERENCE_STEPS evenly spaced and the worst) its cost within the
  stated bound of the exact optimum of the same QP from an independent solver
  (:func:`reference_check`), so that solved means optimal;
  for the closed forms the defining equation's residual at every step, re-measured from q
  (``pinv``: J_r q̇ = v, 2.71; ``gradient_projection`` also (1 − J⁺J)(q̇ − k_w∇w) = 0, 2.75)
  within CLOSED_FORM_TOL; for ``nlp_path`` its own constraints re-measured from its knots as
  the solver returned them, unclipped (tracking box at every knot and interior point by the
  robot engine's FK, speed per interval, position limits) within the preset's tolerance ε, and
  the suite's KKT test on the NLP's own functions (bench/verdicts.py ``nlp_kkt``: violation ≤ ε,
  ‖∇f + Σλ∇c‖∞ ≤ ε·max(1, ‖∇f‖∞) with λ ≥ 0 fitted by NNLS on the constraints within √ε of a
  bound) — never the solver's own convergence flag.
* ``meets_task`` (the instance's engineering tolerances only, on the control grid, whatever
  the solver preset): position (and orientation) tracking error within tol_pos (tol_rot) at
  every control sample, no position or velocity limit exceeded by more than tol_limit, and a
  mean manipulability no worse than pinv's: w gain ≥ −W_GAIN_TOL_PCT.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from bench.backends.qp import QPResult, primal_dual_residuals
from bench.registry import QP_TIMES, Ctx, Metric, Outcome
from bench.verdicts import preset_tolerance, qp_reference, qp_solved
from problems.kinematics import ManipulabilityGradient, manipulability, orientation_error
from problems.redundancy.instance import RedundancyInstance, RedundancyOutput
from problems.redundancy.resolved_rate import null_gain
from problems.redundancy.scales import clik_gain
from problems.redundancy.steps import run_steps

#: meets_task: the mean-w gain over pinv may fall below 0 by at most this (percentage points)
W_GAIN_TOL_PCT = 0.01
#: solved, closed forms: defining-equation residual ≤ this × (1 + ‖v‖∞) (rad/s, m/s)
CLOSED_FORM_TOL = 1e-9
#: steps per run whose QP is also solved by an independent solver (evenly spaced, plus the
#: step of the largest residual): ``solved`` then means optimal, not only small residuals
REFERENCE_STEPS = 24

SOLVED_DOC = (
    "every step's subproblem solved, re-measured by the suite: per-step QP methods (qp, "
    "qp_tube, pink) — primal residual, dual residual and duality gap of the solver's answer "
    "to each step's QP within the preset's tolerance, and on "
    f"{REFERENCE_STEPS} evenly spaced steps and the worst, the cost within the stated bound of the exact optimum from an "
    "independent solver (quadprog, certified); closed forms (pinv, "
    "gradient_projection) — the defining equation's residual at every step ≤ "
    f"{CLOSED_FORM_TOL:g}·(1 + ‖v‖∞); nlp_path — its constraints re-measured at its unclipped "
    "knots and interior points within the preset's tolerance and the suite's KKT test "
    "(NNLS-fitted stationarity on the NLP's own functions) passed, not the solver's flag"
)
MEETS_TASK_DOC = (
    "tracking error within tol_pos (and tol_rot) at every control sample, no position or "
    "velocity limit exceeded by more than the instance's tol_limit (the solver preset plays no "
    f"part), and mean manipulability no worse than pinv's (w gain ≥ −{W_GAIN_TOL_PCT:g} %)"
)

METRICS = (
    (
        Metric("steps", "", "", "steps"),
        Metric("track_err_max", "m", "lower", "track err max"),
        Metric("track_err_rms", "m", "lower", "track err rms"),
        Metric("w_min", "", "higher", "w min"),
        Metric("w_mean", "", "higher", "w mean"),
        Metric("w_gain_vs_pinv_pct", "%", "higher", "w gain vs pinv"),
        Metric("qd_max_ratio", "", "", "max ‖q̇‖/limit"),
        Metric("pos_limit_violation", "rad", "lower", "pos. limit viol."),
        Metric("vel_limit_violation", "rad/s", "lower", "vel. limit viol."),
        Metric("step_time_median_s", "s", "", "step time median"),
        Metric("step_time_p95_s", "s", "", "step time p95"),
        Metric("step_time_max_s", "s", "", "step time max"),
    )
    + QP_TIMES
    + (
        Metric("step_kin_median_s", "s", "", "step: kinematics"),
        Metric("step_build_median_s", "s", "", "step: QP build"),
        Metric("step_qp_median_s", "s", "", "step: QP solve"),
        Metric("codegen_time_s", "s", "", "codegen (setup)"),
        Metric("residual_max", "", "", "subproblem residual"),
    )
)


def pinv_w_mean(inst: RedundancyInstance) -> float:
    """Mean w along the ``pinv`` trajectory of the instance: the baseline of
    ``w_gain_vs_pinv_pct`` (computed once per instance and kept on it)."""
    if inst.pinv_w_mean is None:
        Q = run_steps(inst, "pinv").q
        r = inst.robot
        inst.pinv_w_mean = float(np.mean([r.manipulability(q, inst.rows) for q in Q]))
    return inst.pinv_w_mean


def measure(inst: RedundancyInstance, out: RedundancyOutput) -> dict[str, np.ndarray]:
    """Independent re-measurement from the q trajectory (robot engine, not the solver's)."""
    r = inst.robot
    Q, t = out.q, out.t
    idx = np.searchsorted(inst.path.t, t - 1e-12)  # time -> path sample (knots or steps)
    e_pos = np.empty(len(Q))
    e_rot = np.zeros(len(Q))
    w = np.empty(len(Q))
    pos_rows = [i for i in inst.rows if i < 3]
    X = np.empty((len(Q), 3))
    E6 = np.zeros((len(Q), 6))  # [p_d − p; log3(R_d Rᵀ)] (the orientation part on pose tasks)
    Js = np.empty((len(Q), 6, r.n))
    for k, q in enumerate(Q):
        Tk, J = r.fk_jacobian(q)
        Js[k] = J
        X[k] = Tk[:3, 3]
        j = idx[k]
        E6[k, :3] = inst.path.p[j] - Tk[:3, 3]
        e_pos[k] = np.linalg.norm((inst.path.p[j] - Tk[:3, 3])[pos_rows])
        if inst.orient:
            eo = orientation_error(inst.path.R[j], Tk[:3, :3])
            E6[k, 3:] = eo
            e_rot[k] = np.linalg.norm(eo) if len(inst.rows) == 6 else abs(eo[2])
        w[k] = manipulability(J, inst.rows)
    dts = np.diff(t)
    qd = np.diff(Q, axis=0) / dts[:, None] if len(Q) > 1 else np.zeros((0, r.n))
    pos_v = np.maximum(np.maximum(Q - inst.q_max, inst.q_min - Q), 0.0).max(initial=0.0)
    vel_v = np.maximum(np.abs(qd) - inst.qd_max, 0.0).max(initial=0.0)
    return {
        "e_pos": e_pos,
        "e_rot": e_rot,
        "w": w,
        "qd": qd,
        "x": X,
        "e6": E6,
        "J": Js,
        "pos_viol": float(pos_v),
        "vel_viol": float(vel_v),
    }


def _median_s(ns: np.ndarray | None) -> float:
    return float(np.median(ns)) * 1e-9 if ns is not None and len(ns) else math.nan


def qp_residuals(out: RedundancyOutput) -> tuple[float, int]:
    """(largest of the primal residual, dual residual and duality gap over every step's QP,
    the step where it occurs): the suite's residuals (bench/backends/qp.py) of the solver's
    primal-dual answer to each step's QP as the method posed it; inf where one is missing."""
    worst, at = 0.0, -1
    for k, sq in enumerate(out.step_qps):
        r = max(primal_dual_residuals(sq.qp, sq.x, sq.y, sq.z, sq.z_box))
        r = math.inf if math.isnan(r) else r
        if r > worst or at < 0:
            worst, at = r, k
    return worst, at


def closed_form_residual(ctx: Ctx, out: RedundancyOutput, m: dict) -> tuple[float, int]:
    """(largest relative residual of the law's defining equation over the steps, its step),
    re-measured from q (``m``: :func:`measure`'s FK, Jacobians and pose errors):
    J_r q̇_k = v_k with v_k = ẋ_d + K e(q_k) (seed 2.71) and, for gradient_projection,
    (1 − J⁺J)(q̇_k − k_w ∇w(q_k)) = 0 (2.75); q̇_k = (q_{k+1} − q_k)/Δt; relative to
    1 + ‖v_k‖∞ (+ ‖k_w∇w‖∞)."""
    inst: RedundancyInstance = ctx.instance
    rows = list(inst.rows)
    S = len(out.q) - 1
    if S < 1:
        return math.nan, -1
    Jr = m["J"][:S][:, rows, :]
    v = inst.v_des[:S] + clik_gain(inst, ctx.method_params.get("K")) * m["e6"][:S][:, rows]
    qd = m["qd"][:S]
    res = np.abs(np.einsum("tij,tj->ti", Jr, qd) - v).max(axis=1)
    scale = 1.0 + np.abs(v).max(axis=1)
    if ctx.method.name == "gradient_projection":
        kw = null_gain(ctx)
        mg = ManipulabilityGradient(inst.robot.n, inst.rows)
        g = kw * np.array([mg(J)[1] for J in m["J"][:S]])
        x = qd - g  # its part in the null space of J_r must vanish
        y = np.linalg.solve(Jr @ Jr.transpose(0, 2, 1), (Jr @ x[:, :, None]))
        ns = x - (Jr.transpose(0, 2, 1) @ y)[:, :, 0]
        res = np.maximum(res, np.abs(ns).max(axis=1))
        scale = scale + np.abs(g).max(axis=1)
    rel = res / scale
    at = int(np.argmax(rel))
    return float(rel[at]), at


def nlp_violation(inst: RedundancyInstance, out: RedundancyOutput) -> tuple[float, str]:
    """(largest violation of nlp_path's own constraints re-measured from its knots, where):
    the tracking box |e_row| ≤ ε at every point (position rows: p − p_d, orientation rows: the
    skew part of R_dᵀR, as the NLP poses them), |q_{k+1} − q_k| ≤ q̇ bound · Δt_k per interval
    and the position limits, in the constraints' own units (m, rad)."""
    c = out.nlp
    Q, sp, rows = out.q, inst.path, inst.rows
    pos = [i for i in rows if i < 3]
    rot = [i - 3 for i in rows if i >= 3]
    worst, where = 0.0, ""
    for i in c.points:
        Tk = inst.robot.fk(Q[i])
        e = list(Tk[:3, 3] - sp.p[i])
        e = [e[j] for j in pos]
        if rot:
            M = sp.R[i].T @ Tk[:3, :3]
            sk = 0.5 * np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
            e += list(sk[rot])
        v = float((np.abs(e) - c.eps).max())
        if v > worst:
            worst, where = v, f"tracking box at sample {i}"
    Qk = Q[c.knots]
    dq = np.abs(np.diff(Qk, axis=0)) - c.qd_bound[None, :] * np.diff(out.t[c.knots])[:, None]
    v = float(dq.max(initial=0.0))
    if v > worst:
        worst, where = v, "joint speed between knots"
    v = float(np.maximum(Qk - inst.q_max, inst.q_min - Qk).max(initial=0.0))
    if v > worst:
        worst, where = v, "position limit at a knot"
    v = float(np.abs(Qk[0] - inst.q0).max())
    if v > worst:
        worst, where = v, "start configuration"
    return worst, where


def reference_steps(count: int, worst: int) -> list[int]:
    """The sampled steps of a run of ``count`` step QPs: REFERENCE_STEPS evenly spaced
    (first and last included) and the step of the largest residual."""
    idx = set(np.linspace(0, count - 1, min(count, REFERENCE_STEPS)).round().astype(int))
    return sorted(idx | ({worst} if 0 <= worst < count else set()))


def reference_check(ctx: Ctx, out: RedundancyOutput, tol: float, worst: int) -> tuple[bool, str]:
    """For the sampled steps (:func:`reference_steps`), the method's answer against the exact
    optimum of the same step QP from an independent solver (bench/verdicts.py
    ``qp_reference``: quadprog's own API, or Clarabel at high accuracy when the method ran on
    quadprog; certified by the suite's residuals): the suite's QP check ``qp_solved`` — the
    residuals within the preset's tolerance and the cost within the bound a KKT point at that
    tolerance can have of the optimum's (docs/verdicts.md). (solved, why not)."""
    steps = out.step_qps
    for k in reference_steps(len(steps), worst):
        sq = steps[k]
        ref = qp_reference(sq.qp, avoid=ctx.backend)
        if ref is None:
            return False, f"step {k}: no independent solver certified an optimum of its QP"
        res = QPResult(sq.x, True, "", None, math.nan, math.nan, y=sq.y, z=sq.z, z_box=sq.z_box)
        v = qp_solved(sq.qp, res, tol, ref.f, ref.x, ref.z, ref.mu)
        if not v.solved:
            return False, f"step {k}: {v.reason} ({ref.solver}'s certified optimum)"
    return True, ""


def verdict_solved(ctx: Ctx, out: RedundancyOutput, m: dict, tol: float) -> tuple[bool, float, str]:
    """``solved`` (module doc), the residual it is judged on and, when not solved, why
    (``m``: :func:`measure` of the same output)."""
    if out.step_qps is not None:
        worst, at = qp_residuals(out)
        if out.failed_at is not None:
            return False, worst, f"no solution at step {out.failed_at}"
        if at < 0:
            return False, math.nan, "no step recorded"
        if not worst <= tol:
            return False, worst, f"step {at}: QP residual {worst:.2g} > {tol:g}"
        ok, why = reference_check(ctx, out, tol, at)
        return ok, worst, why
    if out.nlp is not None:
        worst, where = nlp_violation(ctx.instance, out)
        kkt = out.nlp.problem.kkt(out.nlp.x, math.sqrt(tol))
        resid = max(worst, kkt.violation, kkt.stationarity)
        if max(worst, kkt.violation) > tol:
            what = where if worst >= kkt.violation else "its own constraint functions"
            v = max(worst, kkt.violation)
            return False, resid, f"NLP constraint violated by {v:.2g} ({what})"
        if kkt.stationarity > tol:
            return (
                False,
                resid,
                (
                    f"not stationary: KKT residual {kkt.stationarity:.2g} > {tol:g} "
                    f"({kkt.active} constraints active)"
                ),
            )
        return True, resid, ""
    if ctx.method.name in ("pinv", "gradient_projection"):
        if out.failed_at is not None:
            return False, math.nan, f"failed at step {out.failed_at}"
        worst, at = closed_form_residual(ctx, out, m)
        ok = worst <= CLOSED_FORM_TOL
        return ok, worst, "" if ok else f"step {at}: law residual {worst:.2g}"
    return False, math.nan, "no record to check the subproblems against"


def _solved_cached(ctx: Ctx, out: RedundancyOutput, m: dict, tol: float):
    """:func:`verdict_solved`, reused for a repeat whose trajectory is bit-identical to an
    earlier repeat's of the same case in this worker (a deterministic method repeated poses
    and answers the same subproblems; the residual loop is the costly part of evaluate)."""
    key = (
        ctx.method.name,
        repr(sorted(ctx.method_params.items())),
        ctx.backend,
        ctx.settings,
        out.failed_at,
        hashlib.blake2b(np.ascontiguousarray(out.q).tobytes(), digest_size=16).hexdigest(),
    )
    cache = ctx.instance.solved_cache
    if key not in cache:
        if len(cache) > 256:
            cache.clear()
        cache[key] = verdict_solved(ctx, out, m, tol)
    return cache[key]


def evaluate(ctx: Ctx, out: RedundancyOutput) -> Outcome:
    """The suite's verdicts ``solved`` and ``meets_task`` (module doc), re-measured from the
    returned q trajectory and the recorded subproblems, and the metric columns."""
    inst: RedundancyInstance = ctx.instance
    p = inst.params
    m = measure(inst, out)
    eps = preset_tolerance(ctx.settings)  # solved: the accuracy the solver was asked for
    tol_lim = float(p["tol_limit"])  # meets_task: the instance's own tolerance
    ns = out.step_ns
    st = (np.asarray(ns, float) * 1e-9) if ns is not None and len(ns) else None
    qd_ratio = np.abs(m["qd"]) / inst.qd_max
    solved, resid, why = _solved_cached(ctx, out, m, eps)
    metrics = {
        "steps": len(out.q) - 1,
        "track_err_max": float(m["e_pos"].max()),
        "track_err_rms": float(np.sqrt(np.mean(m["e_pos"] ** 2))),
        "w_min": float(m["w"].min()),
        "w_mean": float(m["w"].mean()),
        "w_gain_vs_pinv_pct": 100.0 * (float(m["w"].mean()) / pinv_w_mean(inst) - 1.0),
        "qd_max_ratio": float(qd_ratio.max(initial=0.0)),
        "pos_limit_violation": m["pos_viol"],
        "vel_limit_violation": m["vel_viol"],
        "step_time_median_s": float(np.median(st)) if st is not None else math.nan,
        "step_time_p95_s": float(np.percentile(st, 95)) if st is not None else math.nan,
        "step_time_max_s": float(st.max()) if st is not None else math.nan,
        "qp_solver_time_s": out.qp_solver_s,
        "qp_call_time_s": out.qp_call_s,
        "step_kin_median_s": _median_s(out.kin_ns),
        "step_build_median_s": _median_s(out.build_ns),
        "step_qp_median_s": _median_s(out.qp_ns),
        "codegen_time_s": out.codegen_s,
        "residual_max": resid,
    }
    rot_max = float(m["e_rot"].max())
    checks = []
    if metrics["track_err_max"] > p["tol_pos"]:
        checks.append(f"position error {metrics['track_err_max']:.3g} m > {p['tol_pos']:g}")
    if inst.orient and rot_max > p["tol_rot"]:
        checks.append(f"orientation error {rot_max:.3g} rad > {p['tol_rot']:g}")
    if m["pos_viol"] > tol_lim:
        checks.append(f"position limit exceeded by {m['pos_viol']:.3g} rad")
    if m["vel_viol"] > tol_lim:
        checks.append(f"velocity limit exceeded by {m['vel_viol']:.3g} rad/s")
    if not metrics["w_gain_vs_pinv_pct"] >= -W_GAIN_TOL_PCT:
        checks.append(f"w gain {metrics['w_gain_vs_pinv_pct']:+.3g} % below pinv's")
    status = "failed" if out.failed_at is not None else "ok"
    meets_task = out.failed_at is None and not checks
    msg = "; ".join(
        ([out.fail_msg] if out.fail_msg else [])
        + checks
        + ([f"not solved: {why}"] if not solved and why and out.failed_at is None else [])
    )
    extra = []
    if inst.orient:
        extra.append(f"orientation error max {rot_max:.3g} rad")
    if out.slack_steps:
        extra.append(f"{out.slack_steps} slack steps")
    if out.note:
        extra.append(out.note)
    if extra:
        msg = "; ".join(x for x in [msg] + extra if x)
    return Outcome(
        status=status,
        success=status == "ok" and solved and meets_task,
        solver_status=out.solver_status,
        iterations=out.iterations,
        objective=out.objective,
        message=msg,
        metrics=metrics,
        series=_series(inst, out, m, qd_ratio),
        solved=solved,
        meets_task=meets_task,
    )


def _stride(T: int, cap: int) -> np.ndarray:
    return np.unique(np.linspace(0, T - 1, min(T, cap)).round().astype(int))


def _series(inst: RedundancyInstance, out: RedundancyOutput, m: dict, qd_ratio: np.ndarray) -> dict:
    T = len(out.q)
    ix = _stride(T, 2000)
    qdr = np.vstack((qd_ratio, np.zeros((1, inst.robot.n))))  # at rest after the last step
    err = np.column_stack((m["e_pos"], m["e_rot"])) if inst.orient else m["e_pos"]
    sk = _stride(T, 200)
    pd = inst.path.p[_stride(inst.path.steps, 2000)]
    return {
        "t": out.t[ix],
        "ts/q": out.q[ix],
        "ts/qd_ratio": qdr[ix],
        "ts/w": m["w"][ix],
        "ts/track_err": err[ix],
        "path3d/desired": pd,
        "path3d/actual": m["x"][ix],
        "skeleton3d": np.array([inst.robot.link_positions(out.q[k]) for k in sk]),
    }
