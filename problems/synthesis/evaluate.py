"""Evaluation of the ``synthesis`` family: every design is judged by the same re-measurement —
link lengths (4.59), the structural error φ(ψ) − φ̄ at the task points by the output-angle
algorithm on the design's assembly branch (4.74), assembly over the whole input range, the
transmission angle and the Grashof class; the metric columns and the series."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bench.backends.qp import QP, QPResult
from bench.registry import QP_TIMES, Ctx, Metric, Outcome
from bench.verdicts import preset_tolerance, qp_solved
from problems.synthesis import fourbar as fb
from problems.synthesis.instance import SynthesisInstance, SynthesisOutput

METRICS = (
    Metric("m", "", "", "m"),
    Metric("k1", "", "", "k1"),
    Metric("k2", "", "", "k2"),
    Metric("k3", "", "", "k3"),
    Metric("a1", "", "", "a1"),
    Metric("a2", "", "", "a2"),
    Metric("a3", "", "", "a3"),
    Metric("a4", "", "", "a4"),
    Metric("design_error", "", "lower", "design error e_d0"),
    Metric("structural_error_max_deg", "deg", "lower", "struct. err max"),
    Metric("structural_error_rms_deg", "deg", "lower", "struct. err rms"),
    Metric("assembles", "bool", "higher", "assembles"),
    Metric("grashof", "", "", "Grashof class"),
    Metric("transmission_min_deg", "deg", "higher", "transmission min"),
    Metric("transmission_max_deg", "deg", "lower", "transmission max"),
    Metric("cond_T", "", "", "cond(T)"),
    # what the verdict ``solved`` rests on (solver accuracy, not design quality)
    Metric("residual", "", "", "residual"),
    Metric("ref_cost_error", "", "", "cost − exact optimum"),
    Metric("ref_k_gap", "", "", "max|k − k*|"),
    # NLP methods only (empty for the others): did the NLP improve on its start, and which
    # candidate is the design ("NLP", "LS start", "phase 1") — a kept start is not the NLP's
    Metric("improved", "bool", "higher", "NLP improved its start"),
    Metric("nlp_kept", "", "", "design returned"),
) + QP_TIMES


def _metrics(task: SynthesisInstance, k, d: SynthesisOutput) -> dict:
    out = {
        "m": task.m,
        "cond_T": task.cond,
        "qp_solver_time_s": d.qp_solver_time_s,
        "qp_call_time_s": d.qp_call_time_s,
    }
    if d.improved is not None:
        out.update(improved=bool(d.improved), nlp_kept=d.kept or "none")
    if k is None:
        return out
    a = fb.lengths_from_k(k)
    out.update(
        k1=float(k[0]),
        k2=float(k[1]),
        k3=float(k[2]),
        a1=1.0,
        a2=abs(a[1]),
        a3=abs(a[2]),
        a4=abs(a[3]),
        design_error=float(np.linalg.norm(task.T @ k - task.b) / math.sqrt(task.m)),
        grashof=fb.grashof_class(a),
    )
    return out


def _dead_zone(task: SynthesisInstance, k) -> str:
    bad = fb.assembly_margin(k, task.psi_check) <= 0
    deg = np.degrees(task.psi_check[bad])
    return f"{deg.min():.2f}°…{deg.max():.2f}° ({bad.sum()} of {bad.size} samples)"


@dataclass(frozen=True)
class Solved:
    """The verdict ``solved`` of one answer and the measures it rests on."""

    solved: bool
    why: str  # empty when solved
    residual: float = math.nan
    cost_error: float = math.nan
    k_gap: float = math.nan


def solved_verdict(
    task: SynthesisInstance, d: SynthesisOutput, k: np.ndarray, eps: float
) -> Solved:
    """Did the method solve the problem it poses (``d.problem``)? Re-measured by the suite.

    - ``ls`` (normal equations, QR, SVD): the stationarity residual ‖TᵀTk − Tᵀb‖∞ ≤ ε and the
      cost ½‖Tk − b‖² within :func:`bench.verdicts.qp_cost_tolerance` of the exact optimum;
    - ``box:<orientation>`` (qp_ls): the QP's primal/dual residuals and duality gap, from the
      backend's answer and multipliers, ≤ ε (as qpbenchmark) and its cost within the same
      bound of the exact bounded optimum (problems/synthesis/reference.py);
    - ``exact``: the residual of the defining system, ‖Tk − b‖∞ ≤ ε (‖T‖∞‖k‖∞ + ‖b‖∞);
    - ``nlp``: the returned design (whichever candidate the method kept: its NLP answer, the
      LS start or the phase-1 point) is feasible for the NLP within ε and stationary:
      ‖∇f + Σλ∇c‖∞ ≤ ε · max(1, ‖∇f‖∞) with λ ≥ 0 fitted on the constraints within √ε of
      their bounds (bench/verdicts.py ``nlp_kkt``) — a kept LS start that is no KKT point of
      the NLP is not solved.
    """
    refs = task.refs
    if d.problem == "exact":
        r = float(np.abs(task.T @ k - task.b).max())
        scale = float(np.abs(task.T).sum(1).max() * np.abs(k).max() + np.abs(task.b).max())
        gap = float(np.abs(k - refs.ls.k).max()) if refs and refs.ls else math.nan
        ok = r <= eps * scale
        why = "" if ok else f"residual ‖Tk − b‖∞ = {r:.2g} > {eps:g} × {scale:.3g}"
        return Solved(ok, why, r, math.nan, gap)
    if d.problem == "nlp":
        kkt = d.nlp.kkt(d.nlp.variables(task, k), math.sqrt(eps))
        why = (
            f"constraint violation {kkt.violation:.2g} > {eps:g}"
            if kkt.violation > eps
            else f"not stationary: KKT residual {kkt.stationarity:.2g} > {eps:g}"
            if kkt.stationarity > eps
            else ""
        )
        return Solved(not why, why, max(kkt.violation, kkt.stationarity))
    if d.problem.startswith("box:"):
        ref = refs.box.get(d.problem[4:]) if refs else None
        qp, raw = d.qp, d.qp_raw
    else:
        ref = refs.ls if refs else None
        qp = QP(task.T.T @ task.T, -(task.T.T @ task.b))
        raw = QPResult(k, True, "", None, math.nan, math.nan)
    if ref is None or qp is None or raw is None:
        return Solved(False, "no reference solution (T singular)")
    v = qp_solved(qp, raw, eps, ref.objective, ref.k, ref.z_box, ref.mu, ref.cost_error(k))
    res = max(v.primal_residual, v.dual_residual, v.duality_gap)
    return Solved(v.solved, v.reason, res, v.cost_error, float(np.abs(k - ref.k).max()))


def evaluate(ctx: Ctx, d: SynthesisOutput) -> Outcome:
    """The suite's two verdicts on a design (docs/verdicts.md).

    ``solved`` — the method solved the problem it poses (:func:`solved_verdict`: residuals at
    the preset's tolerance ε and agreement with the instance's exact least-squares reference;
    NLPs: feasibility and stationarity), whatever the design's quality.
    ``meets_task`` — the linkage assembles over the whole input range (every ψ sample of
    ``check_points``), every task point is reached, and the largest structural error at the
    task points is within ``tolerance_deg`` (seed 4.74 on the design's best assembly branch).
    Status ``failed`` only when the method returned no design.
    """
    task: SynthesisInstance = ctx.instance
    eps = preset_tolerance(ctx.settings)
    notes = list(d.notes)
    metrics = _metrics(task, d.k if d.k is not None and np.isfinite(d.k).all() else None, d)
    base = {"solver_status": d.solver_status, "iterations": d.iterations}
    if d.k is None or d.failed:
        msg = "; ".join([d.failed or "no design"] + [n for n in notes if n])
        return Outcome(
            "failed", False, message=msg, metrics=metrics, solved=False, meets_task=False, **base
        )
    k = np.asarray(d.k, float)
    if not np.isfinite(k).all():
        return Outcome(
            "failed",
            False,
            message="non-finite Freudenstein parameters",
            metrics=metrics,
            solved=False,
            meets_task=False,
            **base,
        )
    sv = solved_verdict(task, d, k, eps)
    metrics.update(residual=sv.residual, ref_cost_error=sv.cost_error, ref_k_gap=sv.k_gap)
    if d.problem.startswith("box:"):
        notes.append("active bounds: " + (", ".join(_active(d.qp, k)) or "none"))
    verdict = {"solved": sv.solved, "meets_task": False}
    head = "" if sv.solved else f"not solved: {sv.why}; "
    a = fb.lengths_from_k(k)
    if not np.isfinite(a).all() or (np.abs(a) < 1e-12).any():
        return Outcome(
            "ok",
            False,
            metrics=metrics,
            **base,
            **verdict,
            message=head
            + f"k = {np.round(k, 6).tolist()} gives no linkage: a3² ≤ 0 or an infinite link "
            "(cannot assemble)",
        )
    branch = fb.best_branch(k, task.psi, task.phi)
    e = np.degrees(fb.structural_error(k, task.psi, task.phi, branch))
    reached = np.isfinite(e)
    margin = fb.assembly_margin(k, task.psi_check)
    assembles = bool((margin > 0).all())
    cmu = fb.transmission_cos(k, task.psi_check)
    mu = np.degrees(np.arccos(np.clip(cmu[margin > 0], -1, 1)))
    metrics.update(
        structural_error_max_deg=float(np.abs(e[reached]).max()) if reached.any() else math.nan,
        structural_error_rms_deg=float(np.sqrt(np.mean(e[reached] ** 2)))
        if reached.any()
        else math.nan,
        assembles=assembles,
        transmission_min_deg=float(mu.min()) if mu.size else math.nan,
        transmission_max_deg=float(mu.max()) if mu.size else math.nan,
    )
    if k[1] < 0 or k[2] < 0:
        notes.append("k2<0: input link along ψ+180°" if k[1] < 0 else "")
        notes.append("k3<0: output link along φ+180°" if k[2] < 0 else "")
    notes.append(f"branch {branch:+d}")
    if not reached.all():
        notes.append(
            f"{(~reached).sum()} of {task.m} task points unreachable (errors over the reached ones)"
        )
    e_other = np.degrees(fb.structural_error(k, task.psi, task.phi, -branch))
    with np.errstate(invalid="ignore"):
        defect = int(np.sum(np.abs(e_other) + 1e-9 < np.abs(e)))
    if defect:
        notes.append(
            f"branch defect: {defect} of {task.m} task points lie closer to the other "
            "assembly branch"
        )
    series = _series(task, k, branch)
    msg_tail = "; ".join(n for n in notes if n)
    err_max = metrics["structural_error_max_deg"]
    if not assembles:
        lo, hi = np.degrees(task.psi_range)
        return Outcome(
            "ok",
            False,
            objective=err_max,
            message=head + f"does not assemble over ψ ∈ [{lo:.1f}°, {hi:.1f}°]: dead zone "
            f"{_dead_zone(task, k)}; " + msg_tail,
            metrics=metrics,
            series=series,
            **base,
            **verdict,
        )
    meets = bool(reached.all() and err_max <= task.tolerance_deg)
    verdict["meets_task"] = meets
    msg = (
        head
        + (
            ""
            if meets
            else f"max structural error {err_max:.4g}° > tolerance {task.tolerance_deg:g}°; "
        )
        + msg_tail
    )
    return Outcome(
        "ok",
        sv.solved and meets,
        objective=err_max,
        message=msg,
        metrics=metrics,
        series=series,
        **base,
        **verdict,
    )


def _active(qp: QP, k: np.ndarray) -> list[str]:
    """Bounds of the qp_ls box the answer sits on (within 1e-6 relative)."""
    names = ("k1", "k2", "k3")
    lb, ub = qp.lb, qp.ub
    tol = 1e-6 * (1 + np.abs(lb))
    act = [f"{names[i]}={lb[i]:g}" for i in range(3) if k[i] - lb[i] <= tol[i]]
    return act + [f"{names[i]}={ub[i]:g}" for i in range(3) if ub[i] - k[i] <= tol[i]]


def _series(task: SynthesisInstance, k, branch: int) -> dict:
    psi = np.linspace(task.psi_check[0], task.psi_check[-1], 181)
    phi = fb.output_angle(k, psi, branch)
    ok = np.isfinite(phi)
    s: dict[str, np.ndarray] = {}
    e_pts = np.degrees(fb.structural_error(k, task.psi, task.phi, branch))
    fin = np.isfinite(e_pts)
    s["curve2d/error_at_points"] = np.column_stack([np.degrees(task.psi[fin]), e_pts[fin]])
    if task.phi_target is not None:
        e = np.degrees(fb.wrap(phi - task.phi_target(psi)))
        s["curve2d/error_vs_psi"] = np.column_stack([np.degrees(psi[ok]), e[ok]])
    else:
        s["curve2d/error_vs_psi"] = s["curve2d/error_at_points"]
    if ok.any():
        J = fb.joints(k, psi[ok], branch)
        s["t"] = np.arange(int(ok.sum()), dtype=float)
        s["ts/psi_deg"] = np.degrees(psi[ok])
        s["ts/phi_deg"] = np.degrees(np.unwrap(phi[ok]))
        s["skeleton3d"] = J
        s["curve2d/coupler_midpoint"] = 0.5 * (J[:, 1, :2] + J[:, 2, :2])
    return s
