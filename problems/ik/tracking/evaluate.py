"""Evaluation of the ``ik_tracking`` family: the suite re-measures the tracking error from FK
of the integrated q (independently of the method), the peak joint speed against the limits,
the smallest singular value met, and every step's q̇ against the step problem the method
poses (the verdict ``solved``); the metric columns and the series."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bench.registry import QP_TIMES, Ctx, Metric, Outcome
from bench.verdicts import preset_tolerance
from problems.ik.common import chiaverini_damping, nakamura_damping
from problems.ik.tracking.instance import IkTrackingInstance, IkTrackingOutput
from problems.ik.tracking.inverses import scales
from problems.kinematics import error_norms, manipulability, pose_error

METRICS = (
    Metric("steps", "", "", "steps"),
    Metric("track_err_max", "m", "lower", "track err max"),
    Metric("track_err_rms", "m", "lower", "track err rms"),
    Metric("qd_peak", "rad/s", "lower", "peak max|q̇ᵢ|"),
    Metric("qd_limit_ratio", "", "lower", "peak q̇/limit"),
    Metric("pos_limit_violation", "rad", "lower", "pos. limit viol."),
    Metric("sigma_min_min", "", "", "min σ_min"),
    Metric("step_time_median_s", "s", "", "step time median"),
    # what the verdict ``solved`` rests on: the worst step against the method's step problem
    Metric("step_residual_max", "", "", "worst step residual"),
    Metric("steps_unsolved", "", "", "steps not solved"),
) + QP_TIMES


@dataclass
class Along:
    """Per sample, from FK of the integrated q (independent of the method): position error (m),
    orientation error (rad), σ_min of the task Jacobian, actual tool position, and the step
    problem's data — the task Jacobian J and u = ẋ_d + G e (eq. 5.15) the method was given."""

    ep: np.ndarray
    er: np.ndarray
    sig: np.ndarray
    pa: np.ndarray
    J: np.ndarray  # (K, m, n)
    u: np.ndarray  # (K, m)


def errors_along(inst: IkTrackingInstance, Q: np.ndarray, gain: float) -> Along:
    """:class:`Along` for every sample of Q (``gain``: the method's G, 1/s)."""
    r = inst.robot
    K, rows = len(Q), inst.rows
    ep, er, sig, pa = np.zeros(K), np.zeros(K), np.zeros(K), np.zeros((K, 3))
    Js, us = np.zeros((K, len(rows), r.n)), np.zeros((K, len(rows)))
    vel = np.zeros(6)
    for k in range(K):
        T, J = r.fk_jacobian(Q[k])
        ep[k], er[k] = error_norms(T, inst.p[k], inst.R, r.planar)
        Js[k] = J[rows]
        sig[k] = np.linalg.svd(Js[k], compute_uv=False)[-1]
        pa[k] = T[:3, 3]
        vel[:3] = inst.v[k]
        us[k] = vel[rows] + gain * pose_error(T, inst.p[k], inst.R)[rows]
    return Along(ep, er, sig, pa, Js, us)


@dataclass(frozen=True)
class StepVerdict:
    """The verdict ``solved`` of a closed-loop run: every step's q̇ solves the step problem."""

    solved: bool
    worst: float  # the largest step residual (relative backward error, or QP distance ratio)
    unsolved: int  # steps that fail
    why: str


def _damping(ctx: Ctx, a: Along) -> np.ndarray:
    """λ = k² of every step, as the method chooses it (inverses.py): 0 for J⁻¹, k² for DLS and
    the QP, the schedule's value from σ_min(J) (Chiaverini) or w(J) (Nakamura) for the
    adaptive DLS."""
    name, mp = ctx.method.name, ctx.method_params
    sc = scales(ctx.instance, mp)  # the parameters in the instance's units
    K = len(a.J)
    if name == "jacobian_inverse":
        return np.zeros(K)
    if name in ("dls", "qp"):
        return np.full(K, sc.k**2)
    if mp["schedule"] == "chiaverini":
        return np.array([chiaverini_damping(s, sc.sigma0, sc.lam_max) ** 2 for s in a.sig])
    w = [manipulability(J) for J in a.J]
    return np.array([nakamura_damping(x, sc.w0, sc.lam_max) ** 2 for x in w])


def step_verdict(ctx: Ctx, a: Along, qd: np.ndarray, eps: float, qp_failures: int) -> StepVerdict:
    """Every step's q̇ against the problem the method poses there (docs/verdicts.md):

    - ``jacobian_inverse`` J q̇ = u (eq. 5.15; JᵀJ q̇ = Jᵀu for a non-square J): relative
      backward error ‖Jq̇ − u‖∞ / (‖J‖∞‖q̇‖∞ + ‖u‖∞) ≤ ε;
    - ``dls``, ``dls_adaptive`` (JᵀJ + λ1) q̇ = Jᵀu (eqs. 5.16–5.17, λ recomputed by the
      method's schedule): the same backward error of that system ≤ ε;
    - ``qp`` min ½‖Jq̇ − u‖² + ½k²‖q̇‖², |q̇| ≤ q̇_max: no failed step, and ‖q̇ − q̇*‖∞ ≤
      √n ε / λ_min(JᵀJ + k²1) — the distance a KKT point at tolerance ε may have — from the
      step's exact optimum q̇* (the unconstrained solve where it is inside the box, else
      scipy's bounded-variable least squares, an active-set method; KKT checked).

    Returns the worst step's residual in units of its tolerance (≤ 1: solved).
    """
    K = len(qd)
    if K == 0:
        return StepVerdict(False, math.nan, 0, "no step")
    J, u, x = a.J[:K], a.u[:K], qd
    lam = _damping(ctx, a)[:K]
    n = J.shape[2]
    JtJ = np.einsum("kji,kjl->kil", J, J) + lam[:, None, None] * np.eye(n)
    Jtu = np.einsum("kji,kj->ki", J, u)
    if ctx.method.name == "qp":
        k = scales(ctx.instance, ctx.method_params).k
        res = _qp_steps(J, u, JtJ, Jtu, k, ctx.instance.robot.qd_max, x, eps)
    else:
        direct = (lam == 0.0) if J.shape[1] == n else np.zeros(K, bool)
        A = np.where(direct[:, None, None], J, JtJ) if J.shape[1] == n else JtJ
        rhs = np.where(direct[:, None], u, Jtu) if J.shape[1] == n else Jtu
        r = np.abs(np.einsum("kij,kj->ki", A, x) - rhs).max(1)
        den = np.abs(A).sum(2).max(1) * np.abs(x).max(1) + np.abs(rhs).max(1)
        with np.errstate(divide="ignore", invalid="ignore"):
            res = np.where(den > 0, r / den / eps, np.where(r == 0, 0.0, np.inf))
    bad = ~(res <= 1.0)
    worst = float(np.nanmax(np.where(np.isnan(res), np.inf, res)))
    if qp_failures:
        return StepVerdict(False, worst, int(bad.sum()), f"{qp_failures} QP steps failed")
    if bad.any():
        k = int(np.argmax(np.where(np.isfinite(res), res, np.inf)))
        what = "from the step QP's optimum" if ctx.method.name == "qp" else "backward error"
        return StepVerdict(
            False,
            worst,
            int(bad.sum()),
            f"{int(bad.sum())} steps off ({what} {res[k]:.3g}× the tolerance at step {k})",
        )
    return StepVerdict(True, worst, 0, "")


def _qp_steps(J, u, P, Jtu, k, lim, x, eps) -> np.ndarray:
    """Per step ‖x − x*‖∞ over its tolerance √n ε / μ for the step QP (see
    :func:`step_verdict`); ∞ where no trusted reference is found."""
    from scipy.optimize import lsq_linear

    n = J.shape[2]
    x_ref = np.linalg.solve(P, Jtu[..., None])[..., 0]  # the unconstrained optimum
    for i in np.flatnonzero((np.abs(x_ref) > lim).any(1)):  # a bound is active: bvls
        A = np.vstack([J[i], k * np.eye(n)])
        b = np.concatenate([u[i], np.zeros(n)])
        x_ref[i] = lsq_linear(A, b, bounds=(-lim, lim), method="bvls", tol=1e-13).x
    # the reference is a KKT point: its natural residual ‖x − clip(x − ∇f)‖ vanishes
    g = np.einsum("kij,kj->ki", P, x_ref) - Jtu
    nat = np.abs(x_ref - np.clip(x_ref - g, -lim, lim)).max(1)
    trusted = nat <= 1e-9 * (1.0 + np.abs(Jtu).max(1))
    mu = np.linalg.eigvalsh(P)[:, 0]
    ratio = np.abs(x - x_ref).max(1) / (math.sqrt(n) * eps / mu)
    return np.where(trusted, ratio, np.inf)


MEETS_TASK_DOC = (
    "the tool stays within tol_pos / tol_rot of the path at every sample (FK of the integrated "
    "q), no joint leaves its position range and no joint speed exceeds its limit, each by more "
    "than the instance's tol_limit, for every method alike"
)


def limit_excess(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """The largest excess of any sample of q (T, n) over [lo, hi] (0 inside; ≥ 0)."""
    if not q.size:
        return 0.0
    return float(np.maximum(np.maximum(q - hi, lo - q), 0.0).max())


def evaluate(ctx: Ctx, out: IkTrackingOutput) -> Outcome:
    """The suite's two verdicts on a closed-loop run (docs/verdicts.md).

    ``solved`` — the integrated state stayed finite and every step's q̇ solves the step
    problem the method poses (:func:`step_verdict`, at the preset's tolerance ε): J⁻¹ may
    solve J q̇ = u exactly and still ask for joint speeds no arm has.
    ``meets_task`` — the tool followed the path within ``tol_pos`` / ``tol_rot`` at every
    sample (FK of the integrated q), every sample of q is inside the joint range and no joint
    speed exceeded its limit (|q̇ᵢ| ≤ q̇_max,i), each within the instance's ``tol_limit`` —
    re-measured from the returned q and q̇ for every method, whatever the solver preset.
    """
    inst: IkTrackingInstance = ctx.instance
    r = inst.robot
    if not out.finite or len(out.q) == 0:
        Q = out.q[:-1] if len(out.q) > 1 else out.q
    else:
        Q = out.q
    a = errors_along(inst, Q, scales(inst, ctx.method_params).gain)
    ep, er, sig, pa = a.ep, a.er, a.sig, a.pa
    qd = out.qd[: len(Q)]
    absqd = np.abs(qd)
    qd_peak = float(absqd.max()) if qd.size else math.nan
    ratio = float((absqd / r.qd_max).max()) if qd.size else math.nan
    sv = step_verdict(ctx, a, qd, preset_tolerance(ctx.settings), out.qp_failures)
    tol_lim = float(ctx.params["tol_limit"])
    pos_v = limit_excess(Q, r.q_min, r.q_max)
    qd_v = limit_excess(qd, -r.qd_max, r.qd_max)
    metrics = {
        "steps": len(out.q),
        "track_err_max": float(ep.max()),
        "track_err_rms": float(np.sqrt(np.mean(ep**2))),
        "qd_peak": qd_peak,
        "qd_limit_ratio": ratio,
        "pos_limit_violation": pos_v,
        "sigma_min_min": float(sig.min()),
        "step_time_median_s": float(np.median(out.step_ns) * 1e-9),
        "step_residual_max": sv.worst,
        "steps_unsolved": sv.unsolved,
        "qp_solver_time_s": out.qp_solver_time_s,
        "qp_call_time_s": out.qp_call_time_s,
    }
    stride = max(1, len(Q) // 200)
    series = {
        "t": inst.t[: len(Q)],
        "ts/qd": qd,
        "ts/qd_norm": np.linalg.norm(qd, axis=1),
        "ts/sigma_min": sig,
        "ts/track_err": ep,
        "path3d/desired": inst.p.copy(),
        "path3d/actual": pa,
        "skeleton3d": np.array([r.link_positions(Q[k]) for k in range(0, len(Q), stride)]),
    }
    if not out.finite:
        return Outcome(
            status="failed",
            success=False,
            solver_status="diverged",
            message=f"joint state became non-finite after {len(out.q)} steps",
            metrics=metrics,
            series=series,
            solved=False,
            meets_task=False,
        )
    ok_err = ep.max() <= inst.tol_pos and er.max() <= inst.tol_rot
    ok_qd = qd_v <= tol_lim
    ok_pos = pos_v <= tol_lim
    msg = (
        ("" if sv.solved else f"not solved: {sv.why}; ")
        + f"max error {ep.max():.3g} m / {er.max():.3g} rad (tolerance {inst.tol_pos:g} / "
        f"{inst.tol_rot:g}); peak |q̇| {qd_peak:.3g} rad/s = {ratio:.3g}× the limit"
        + ("" if ok_pos else f"; position limit exceeded by {pos_v:.3g} rad")
    )
    st = "ok" if not out.qp_failures else f"{out.qp_failures} QP failures"
    meets = bool(ok_err and ok_qd and ok_pos)
    return Outcome(
        status="ok",
        success=sv.solved and meets,
        solver_status=st,
        iterations=len(out.q),
        objective=float(ep.max()),
        message=msg,
        metrics=metrics,
        series=series,
        solved=sv.solved,
        meets_task=meets,
    )
