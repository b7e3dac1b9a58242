"""Evaluation of the ``ik_targets`` family: success of a target is judged here, not by the
solver — FK of the returned q within ``tolerance`` (position in m, orientation angle in rad),
q inside the joint limits, and the answer within the time budget (the target's time, from its
start to the answer, ≤ ``time_budget``: TRAC-IK's timeout, applied to every method); the metric
columns, the per-target detail table, the series."""

from __future__ import annotations

import math

import numpy as np

from bench.registry import QP_TIMES, Ctx, ExtraTable, Metric, Outcome
from problems.ik.targets.instance import IkTargetsInstance, IkTargetsOutput
from problems.kinematics import error_norms

METRICS = (
    Metric("targets", "", "", "targets"),
    Metric(
        "success_rate",
        "fraction",
        "higher",
        "targets reached within the time budget",
        trials="targets",
    ),
    Metric("time_median_s", "s", "", "time/pose median"),
    Metric("time_mean_s", "s", "", "mean"),
    Metric("time_p95_s", "s", "", "p95"),
    Metric("time_per_attempt_s", "s", "", "time/attempt"),
    Metric("over_budget", "", "lower", "targets over the time budget", trials="targets"),
    # a diagnostic, not a success: answers that came after the budget (rtb's C++ restart loop
    # cannot be stopped; a timeout overshot)
    Metric("reached_late", "", "", "reached after the budget (not counted)"),
    Metric("iterations_mean", "", "", "iterations mean"),
    Metric("restarts_mean", "", "", "restarts mean"),
    # a diagnostic, not gated: the median over all targets moves with the set of targets
    # reached within the time budget, which the gated shares above already judge
    Metric("err_median", "m or rad", "", "error median"),
    Metric("limit_violations", "", "lower", "limit violations", trials="targets"),
    Metric("false_claims", "", "lower", "claimed, not reached", trials="targets"),
    Metric("build_time_s", "s", "", "code generation + compilation (setup)"),
) + QP_TIMES
DETAIL = ExtraTable(
    name="ik_targets_detail",
    columns=("target", "success", "late", "time_s", "iterations", "restarts", "error"),
    caption="one row per target: the suite's verdict (reached within the time budget), "
    "reached only after the budget (not a success), time per pose (s), iterations and "
    "restarts used, final error max(position m, orientation rad)",
    problem="target",
    time="time_s",
)


def target_checks(
    inst: IkTargetsInstance, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per target: (reached, error = max(position m, orientation rad), inside limits);
    reached = FK within tolerance and q inside the limits, whenever the answer came (the time
    budget is judged by :func:`evaluate`)."""
    N = inst.n_targets
    r = inst.robot
    err = np.full(N, np.inf)
    inside = np.zeros(N, dtype=bool)
    ok = np.zeros(N, dtype=bool)
    for i in range(N):
        qi = q[i]
        if not np.isfinite(qi).all():
            continue
        Td = inst.targets[i]
        ep, er = error_norms(r.fk(qi), Td[:3, 3], Td[:3, :3], inst.planar)
        err[i] = max(ep, er)
        inside[i] = r.within_limits(qi)
        ok[i] = ep <= inst.tol_pos and er <= inst.tol_rot and inside[i]
    return ok, err, inside


def evaluate(ctx: Ctx, out: IkTargetsOutput) -> Outcome:
    """The suite's two verdicts (docs/verdicts.md), both from FK of the returned q
    (:func:`target_checks`) and the target's time, never from the method's own flag.

    A target is a success when it is reached (FK within ``tolerance``, q inside the joint
    limits) by an answer that came within the time budget: ``out.time_s[i]`` (from the start
    of target i to its answer) ≤ ``time_budget``, as TRAC-IK's timeout means it, for every
    method alike. Our methods start no iteration after the budget; rtb's C++ restart loop
    (``restarts = cpp``) cannot be stopped, so it may answer later: such a target counts in
    ``reached_late`` (a diagnostic) and not in ``success_rate``.
    ``solved`` — every target the method claims (``out.claimed``) is reached, whenever it
    answered; a method that claims nothing it did not reach has solved its problem however
    few targets it reached in time.
    ``meets_task`` — the share of successes (``success_rate``) is ≥ ``pass_rate``.
    ``over_budget`` counts the targets whose time exceeded the budget, reached or not.
    """
    inst: IkTargetsInstance = ctx.instance
    reached, err, inside = target_checks(inst, out.q)
    t = out.time_s
    in_budget = t <= inst.time_budget
    ok = reached & in_budget
    late = reached & ~in_budget
    N = inst.n_targets
    rate = float(ok.mean()) if N else math.nan
    known = out.counts_known
    attempts = float(np.sum(out.restarts + 1)) if known else math.nan
    metrics = {
        "targets": N,
        "success_rate": rate,
        "time_median_s": float(np.median(t)),
        "time_mean_s": float(np.mean(t)),
        "time_p95_s": float(np.percentile(t, 95)),
        "time_per_attempt_s": float(np.sum(t)) / attempts if known else math.nan,
        "over_budget": int((~in_budget).sum()),
        "reached_late": int(late.sum()),
        "iterations_mean": float(np.mean(out.iterations)) if known else math.nan,
        "restarts_mean": float(np.mean(out.restarts)) if known else math.nan,
        "err_median": float(np.median(err)),
        "limit_violations": int((~inside & np.isfinite(out.q).all(axis=1)).sum()),
        "false_claims": int((np.asarray(out.claimed, bool) & ~reached).sum()),
        "build_time_s": out.build_time_s,
        "qp_solver_time_s": out.qp_solver_time_s,
        "qp_call_time_s": out.qp_call_time_s,
    }
    detail = [
        {
            "target": i,
            "success": bool(ok[i]),
            "late": bool(late[i]),
            "time_s": float(t[i]),
            "iterations": int(out.iterations[i]) if known else None,
            "restarts": int(out.restarts[i]) if known else None,
            "error": float(err[i]),
        }
        for i in range(N)
    ]
    claimed = np.asarray(out.claimed, bool)
    false_claims = int((claimed & ~reached).sum())
    solved = false_claims == 0
    meets = bool(rate >= inst.pass_rate)
    msg = (
        f"{int(ok.sum())}/{N} targets reached within the {inst.time_budget:g} s budget "
        f"(method claims {int(claimed.sum())})"
    )
    if (~in_budget).any():
        msg += (
            f"; {int((~in_budget).sum())} over the budget ({int(late.sum())} of them reached "
            "after it, not counted)"
        )
    if not solved:
        i = int(np.flatnonzero(claimed & ~reached)[0])
        why = "outside the joint limits" if not inside[i] else f"error {err[i]:.3g}"
        msg = f"not solved: {false_claims} claimed targets not reached (target {i}: {why}); " + msg
    return Outcome(
        status="ok",
        success=solved and meets,
        solved=solved,
        meets_task=meets,
        solver_status=out.solver_status or "ok",
        iterations=metrics["iterations_mean"],
        objective=float(np.median(err)),
        message=msg,
        metrics=metrics,
        series={
            "dist/time_s": t.astype(float),
            "dist/iterations": out.iterations.astype(float) if known else np.full(N, np.nan),
        },
        tables={DETAIL.name: detail},
    )
