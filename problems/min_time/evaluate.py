"""Evaluation of the ``min_time`` family: every method returns a rest-to-rest motion q(t) on
the path; the suite re-samples q(t) (problems/min_time/checks.py: 1 ms, or T/1000 below 1 s),
differentiates it itself (central differences, the motion at rest outside [0, T]) for q̇, q̈
and the jerk, recomputes τ with the numeric RNEA (pinocchio) and judges it — limit excesses,
distance from the path and the end points — then gives its two verdicts:

* **solved** — feasible after re-sampling and within a stated gap of the reference optimum of
  the same discretisation: path-domain methods (toppra, convex, drake_toppra) within
  ``GRID_GAP_PCT`` of the path-domain problem on the instance's own grid solved by a trusted
  solver at high accuracy (the Verscheure SOCP on Clarabel, high_accuracy preset, for the
  Interpolation discretisation; toppra for the Collocation one); ``collocation`` (its own time
  grid, no path-grid reference) within ``COLLOC_GAP_PCT`` of the continuous reference (closed
  form, else the verified high-resolution toppra solve; on a jerk-limited curve, which has
  neither, no longer than the verified baselines and no shorter than the second-order
  optimum, a lower bound); ``ruckig`` within ``GRID_GAP_PCT`` of the closed-form optimum;
  the baselines (poly345, cycloidal): their T is the minimal T of their shape, re-checked —
  the suite's check passes at T and fails at (1 − ``SHAPE_EPS``) T.
* **meets_task** — feasible at the instance's ``limit_tolerance`` (relative excess, whatever
  the preset: the preset's own tolerance ``VIOLATION_TOL`` is part of ``solved``), and the
  duration gap to the best verified duration (the closed-form optimum where one exists, else
  the high-resolution toppra solve if it passes the checks, else the best baseline that passes
  them) ≤ the instance's ``duration_tolerance`` (%).

Every method is judged on its q(t) alone: q̇, q̈ and the jerk are the suite's central
differences of the re-sampled q (problems/min_time/checks.py, with their error bound), never
the derivatives a method (ruckig included) reports of itself.

An ``infeasible`` answer on an instance for which the suite holds a verified feasible
trajectory (a scaled baseline passing the checks) is a failed claim: status ``failed``.
(``solve_time_s`` is the harness's common column: a metric of that name would overwrite it,
so the duration found is ``duration_s``.)"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bench.registry import Ctx, Metric, Outcome
from bench.settings import solver_options
from problems.min_time import socp
from problems.min_time.checks import VIOLATION_TOL, check_trajectory
from problems.min_time.instance import MinTimeInstance, MinTimeOutput, on_path, toppra_problem
from problems.min_time.path_domain import convex_rows
from problems.min_time.scaled import scaled_duration
from problems.min_time.trajectory import ConstAccelTimeLaw, ScaledTimeLaw

METRICS = (
    Metric("gridpoints", "", "", "grid N"),
    Metric("duration_s", "s", "lower", "duration"),
    Metric("gap_vs_best_pct", "%", "lower", "gap vs best"),
    Metric("gap_vs_ref_pct", "%", "lower", "gap vs own ref."),
    Metric("vel_violation", "", "lower", "vel. viol."),
    Metric("acc_violation", "", "lower", "acc. viol."),
    Metric("torque_violation", "", "lower", "torque viol."),
    Metric("path_deviation", "rad", "lower", "path deviation"),
    Metric("endpoint_error", "rad", "lower", "endpoint error"),
    Metric("jerk_violation", "", "lower", "jerk viol."),
    Metric("jerk_peak", "rad/s³", "", "peak jerk"),
    Metric("solver_time_s", "s", "", "solver's own time"),
    Metric("solver_fn_time_s", "s", "", "of which NLP functions"),
)

PRIMARY = "gap_vs_best_pct"
GRID_GAP_PCT = 0.1  # path-domain methods and ruckig vs the reference of the same problem
COLLOC_GAP_PCT = 1.0  # collocation (its own discretisation) vs the continuous reference
#: a case that meets the task with a larger gap to the best verified duration says why
#: (issue 24: "within 0.5 % of the best verified duration, or its miss is labelled")
LABEL_GAP_PCT = 0.5
#: the start of that label in the message (report/CSV readers find it by this)
GAP_LABEL = "gap above"
SHAPE_EPS = 5e-3  # baselines: (1 − SHAPE_EPS) T must fail the check
PATH_DOMAIN = ("toppra", "convex", "drake_toppra")
BASELINES = ("poly345", "cycloidal")
CLAIM_FAILED = "claimed infeasible, but a verified feasible trajectory exists"

SOLVED_DOC = (
    "feasible after re-sampling and within a stated gap of the reference optimum of the same "
    f"discretisation: path-domain methods within {GRID_GAP_PCT:g} % of the same-grid problem "
    "solved at high accuracy (Verscheure SOCP on Clarabel; toppra for the Collocation "
    f"discretisation), collocation within {COLLOC_GAP_PCT:g} % of the continuous reference, "
    f"ruckig within {GRID_GAP_PCT:g} % of the closed form, baselines at the minimal T of their "
    f"shape (the check fails at {1 - SHAPE_EPS:g} T)"
)
MEETS_TASK_DOC = (
    "feasible after re-sampling (q̇, q̈, jerk differentiated by the suite from q(t), for every "
    "method alike) at the instance's limit_tolerance whatever the preset, and the duration "
    "gap to the best verified duration (the closed-form optimum where one exists, else a "
    "verified high-resolution toppra solve) "
    "within the instance's duration_tolerance (%); never met where the only verified duration "
    "is a scaled baseline's (an upper bound: the jerk-limited curve)"
)


# ---------------------------------------------------------------- references (cached per instance)


def _cached(inst: MinTimeInstance, key, make):
    cache = inst.__dict__.setdefault("_eval_cache", {})
    if key not in cache:
        cache[key] = make()
    return cache[key]


def verified_baselines(inst: MinTimeInstance) -> dict[str, float]:
    """form -> T of the scaled baselines whose trajectory passes the suite's checks."""

    def make():
        out = {}
        if inst.rest_infeasible:
            return out
        for form in BASELINES:
            st, T, _, _ = scaled_duration(inst, form)
            if st != "ok" or not (math.isfinite(T) and T > 0):
                continue
            if not check_trajectory(inst, T, on_path(inst, ScaledTimeLaw(form, T))).fails:
                out[form] = T
        return out

    return _cached(inst, "baselines", make)


#: the end of best_verified's source when it is a scaled baseline (an upper bound only)
BASELINE_SOURCE = ", verified baseline (upper bound)"


def best_verified(inst: MinTimeInstance) -> tuple[float, str]:
    """(T, what it is) of the best verified duration of the instance."""
    if math.isfinite(inst.known_optimum):
        return inst.known_optimum, inst.known_source
    if inst.qddd_max is None and inst.ref_verified and math.isfinite(inst.ref_duration):
        return inst.ref_duration, f"toppra at {inst.ref_gridpoints} points, verified"
    vb = verified_baselines(inst)
    if vb:
        form = min(vb, key=vb.get)
        return vb[form], f"{form}{BASELINE_SOURCE}"
    return math.nan, ""


def grid_reference(inst: MinTimeInstance, discretisation: str = "interpolation", N: int = 0):
    """(T, source) of the path-domain problem on a uniform grid of ``N`` points (0: the
    instance's grid), solved by a trusted solver at high accuracy: the Verscheure SOCP on
    Clarabel (high_accuracy preset) for the Interpolation discretisation (toppra normalised if
    Clarabel fails), toppra for the Collocation one; (nan, why) if neither solves it."""
    s = inst.grid if not N or N == len(inst.grid) else np.linspace(0.0, 1.0, N)

    def make():
        if discretisation == "interpolation":
            opts = solver_options("clarabel", "high_accuracy")
            for loose in (True, False):
                _, B, tp = convex_rows(inst, s, loose=loose)
                d = socp.assemble(tp, s, B)
                r = socp.solve_clarabel(d, opts)
                if not r.ok:
                    break
                if loose and tp.loose_violated(r.x[: d.nb]):
                    continue
                T = ConstAccelTimeLaw(s, d.sd(r.x)).duration
                return T, "Clarabel SOCP, high accuracy, same grid"
        p = toppra_problem(inst, s, "toppra:seidel", discretisation=discretisation)
        r = p.solve()
        if r.ok:
            return r.duration, f"toppra, {discretisation}, same grid"
        return math.nan, f"no reference: toppra {r.return_code}"

    return _cached(inst, ("grid", discretisation, len(s)), make)


def method_gridpoints(ctx: Ctx) -> int:
    """The grid size a case's method used (a method parameter ``gridpoints`` > 0 overrides
    the instance's)."""
    return int(ctx.method_params.get("gridpoints") or len(ctx.instance.grid))


def _minimal_for_shape(inst: MinTimeInstance, form: str, T: float) -> bool:
    """Does the suite's check fail (any excess > 0) at (1 − SHAPE_EPS) T?"""
    Ts = (1.0 - SHAPE_EPS) * T
    chk = check_trajectory(inst, Ts, on_path(inst, ScaledTimeLaw(form, Ts)), tol=0.0)
    return any("violation" in f for f in chk.fails)


def _pct(T: float, ref: float) -> float:
    return 100.0 * (T / ref - 1.0) if math.isfinite(ref) and ref > 0 else math.nan


def _solved(ctx: Ctx, inst: MinTimeInstance, T: float) -> tuple[bool, float, str]:
    """(solved, gap to the method's own reference (%), why not) for a feasible answer."""
    name = ctx.method.name
    if name in PATH_DOMAIN:
        disc = ctx.method_params.get("discretisation", "interpolation")
        ref, src = grid_reference(inst, disc, method_gridpoints(ctx))
        gap = _pct(T, ref)
        ok = math.isfinite(gap) and abs(gap) <= GRID_GAP_PCT
        return ok, gap, "" if ok else f"gap {gap:.3g} % to the {src} (allowed ±{GRID_GAP_PCT:g} %)"
    if name == "ruckig":
        gap = _pct(T, inst.known_optimum)
        ok = math.isfinite(gap) and abs(gap) <= GRID_GAP_PCT
        return ok, gap, "" if ok else f"gap {gap:.3g} % to the closed form (±{GRID_GAP_PCT:g} %)"
    if name in BASELINES:
        ok = _minimal_for_shape(inst, name, T)
        return ok, math.nan, "" if ok else f"{1 - SHAPE_EPS:g} T also passes: T is not minimal"
    # collocation (and any other time-domain method): the continuous reference
    ref = inst.reference
    if math.isfinite(ref):
        gap = _pct(T, ref)
        ok = abs(gap) <= COLLOC_GAP_PCT
        return ok, gap, "" if ok else f"gap {gap:.3g} % to the reference (±{COLLOC_GAP_PCT:g} %)"
    vb = verified_baselines(inst)
    lower = inst.ref_duration  # second-order optimum: a lower bound under a jerk limit
    hi = min(vb.values()) if vb else math.inf
    ok = T <= hi * (1 + 1e-9) and not (math.isfinite(lower) and T < lower * (1 - 1e-3))
    why = "" if ok else f"T {T:.6g} s outside [second-order bound {lower:.6g}, baseline {hi:.6g}]"
    return ok, math.nan, why


def _gap_label(ctx: Ctx, inst: MinTimeInstance, gap: float, own: float) -> str:
    """Why a case that meets the task is more than LABEL_GAP_PCT from the best verified
    duration: its own discretisation, when it is within its tolerance of the optimum of that
    discretisation (the path grid's, or collocation's continuous reference) — else unknown."""
    N = method_gridpoints(ctx)
    head = f"{GAP_LABEL} {LABEL_GAP_PCT:g} %: {gap:.3g} %"
    if ctx.method.name in PATH_DOMAIN:
        ref, _ = grid_reference(inst, ctx.method_params.get("discretisation", "interpolation"), N)
        if math.isfinite(own) and abs(own) <= GRID_GAP_PCT:
            above = _pct(ref, best_verified(inst)[0])
            return (
                f"{head}, its grid resolution (N = {N}: that grid's optimum is {above:.3g} % above)"
            )
    elif ctx.method.name == "collocation" and math.isfinite(own):
        return f"{head}, its time nodes (K = {N}; {own:.3g} % from the continuous reference)"
    return f"{head} (reason unknown: {own:.3g} % from the method's own reference)"


# ---------------------------------------------------------------- evaluate


def evaluate(ctx: Ctx, out: MinTimeOutput) -> Outcome:
    """The suite's checks and its two verdicts, ``solved`` and ``meets_task`` (module
    docstring); a case without a trajectory (skipped, failed, infeasible) has neither."""
    inst: MinTimeInstance = ctx.instance
    metrics: dict[str, Any] = {
        "gridpoints": method_gridpoints(ctx),
        "solver_time_s": out.solver_time,
        # where an NLP solver's time goes (collocation): its function and derivative
        # evaluations (casadi's t_wall_nlp_*), the rest being Ipopt's own iterations
        "solver_fn_time_s": (
            sum(v for k, v in out.timings.items() if k.startswith("nlp_"))
            if out.timings
            else math.nan
        ),
    }
    if out.status != "ok":
        status = out.status
        msg = out.message
        if status == "skipped":
            pass
        elif inst.rest_infeasible:
            status = "infeasible"
            msg = (msg + "; " if msg else "") + "instance infeasible: " + inst.rest_infeasible
        elif status == "infeasible" and verified_baselines(inst):
            form, T = min(verified_baselines(inst).items(), key=lambda kv: kv[1])
            status = "failed"  # a false claim: the suite holds a verified trajectory
            msg = f"{CLAIM_FAILED} ({form}, T = {T:.6g} s, passes the suite's checks)" + (
                f"; {msg}" if msg else ""
            )
        elif status == "infeasible":
            msg = msg or "the solver reports the instance infeasible"
        return Outcome(
            status,
            False,
            out.solver_status,
            out.iterations,
            None,
            msg,
            metrics,
            solved=False,
            meets_task=False,
        )
    # solved: feasible at the preset's tolerance (the accuracy the solver was asked for);
    # meets_task: at the instance's own limit_tolerance, whatever the preset
    chk = check_trajectory(inst, out.duration, out.sample, VIOLATION_TOL.get(ctx.settings, 1e-3))
    task_tol = float(ctx.params["limit_tolerance"])
    task_fails = chk.fails_at(task_tol)
    metrics.update(chk.metrics)
    T = out.duration
    best, best_src = best_verified(inst)
    metrics["gap_vs_best_pct"] = _pct(T, best)
    feasible = not chk.fails
    notes = list(chk.fails)
    notes += [f"task: {f}" for f in task_fails if f not in chk.fails]
    meets = False
    near, metrics["gap_vs_ref_pct"], why = _solved(ctx, inst, T)
    solved = feasible and near
    if feasible and why:
        notes.append("not solved: " + why)
    if not task_fails:
        gap = metrics["gap_vs_best_pct"]
        meets = math.isfinite(gap) and gap <= inst.duration_tolerance
        if meets and best_src.endswith(BASELINE_SOURCE):
            # a scaled baseline bounds the optimum from above only: being near it says
            # nothing of the gap to the optimum (panda_spline_jerk: collocation is 32 % below)
            meets = False
            notes.append(
                f"task not judged: the only verified duration is a baseline's ({best_src}, an "
                "upper bound on the optimum), no optimum-grade reference"
            )
        elif meets and gap > LABEL_GAP_PCT:
            notes.append(_gap_label(ctx, inst, gap, metrics["gap_vs_ref_pct"]))
        elif not meets:
            notes.append(
                f"task not met: gap {gap:.3g} % to the best verified duration ({best_src}) > "
                f"{inst.duration_tolerance:g} %"
                if math.isfinite(gap)
                else "task not met: no verified duration to compare with"
            )
    t, q, qd, tau = chk.t, chk.q, chk.qd, chk.tau
    series = {}
    step = max(1, len(t) // 1500)
    sl = slice(None, None, step)
    series["t"] = t[sl]
    series["ts/q"] = q[sl]
    series["ts/qd_ratio"] = (qd / inst.qd_max)[sl] if inst.qd_max is not None else qd[sl]
    if tau is not None:
        series["ts/tau_ratio"] = (tau / inst.tau_max)[sl]
    if out.phase is not None:
        series["curve2d/phase"] = np.asarray(out.phase, float)
    if len(inst.mvc):
        series["curve2d/mvc"] = inst.mvc
    fr = np.unique(np.linspace(0, len(t) - 1, min(200, len(t))).astype(int))
    series["skeleton3d"] = np.array([inst.robot.link_positions(q[i]) for i in fr])
    return Outcome(
        "ok",
        solved and meets,
        out.solver_status,
        out.iterations,
        out.objective,
        "; ".join([m for m in [out.message] if m] + notes),
        metrics,
        series,
        solved=solved,
        meets_task=meets,
    )
