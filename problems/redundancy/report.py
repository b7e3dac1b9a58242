"""The ``redundancy`` family's report section: the best admissible run of each method per
instance (w gain, its share of the pinv → nlp_path gap, its step time and the ratio to pink's,
with what each side's timed region holds), the quality–cost front of every instance (w gain
against step time, admissible runs filled, the others hollow and grey), the per-case table
and, for the first instances, manipulability, joint speed and tracking error over time.

Drawn with the report's kit (``ctx``: report/section.py); imports no solver and nothing of
the family's code — the run folder's data and run.json's record are all it reads.
"""

from __future__ import annotations

import copy

import numpy as np
import pandas as pd

METRICS = (
    "steps",
    "track_err_max",
    "track_err_rms",
    "w_min",
    "w_mean",
    "w_gain_vs_pinv_pct",
    "qd_max_ratio",
    "pos_limit_violation",
    "vel_limit_violation",
    "step_time_median_s",
    "step_time_p95_s",
    "step_time_max_s",
    "qp_solver_time_s",
    "step_kin_median_s",
    "step_build_median_s",
    "step_qp_median_s",
    "codegen_time_s",
    "residual_max",
)
TIMED = (
    "What each side's timed step holds: pink — `set_target` + `solve_ik` (its Python task and "
    "limit matrices, qpsolvers, the QP solver) + `integrate`; `qp_tube` — the compiled "
    "kinematics and QP assembly (one C call), the QP solve (a `daqp.Model` updated in place "
    "on direct:daqp, qpsolvers on qpsolvers:daqp), clip and integration, and its Python step "
    "loop. Outside the timed step: pink's task, limit and target objects; `qp_tube`'s code "
    "generation and C compile (cached per machine; in setup, column codegen), buffers and "
    "the target array."
)


def section(ctx) -> list:
    """Blocks of the quality section (``ctx`` is a report.section.SectionContext)."""
    df = ctx.df
    gain, step = ctx.metric("w_gain_vs_pinv_pct"), ctx.metric("step_time_median_s")
    cases = _cases(ctx, df, gain, step)
    out = _best_table(ctx, df, cases)
    out += _fronts(ctx, cases)
    out.append(
        ctx.metric_table(
            METRICS,
            "Redundancy resolution per case (medians over repeats): position tracking error, "
            "manipulability w = √det(J Jᵀ) along the path and its mean gain over `pinv` on "
            "the same instance, the largest joint speed as a share of its limit, position and "
            "velocity limit violations re-measured by the suite, the time of one control step "
            "(perf_counter_ns; QP solver time is the solver's own share; qp_tube's split into "
            "kinematics, QP build and QP solve), the code generation time (setup) and the "
            "largest subproblem residual the `solved` verdict is judged on. Success = solved "
            "(every step's subproblem) and meets the task (tracking within tolerance on the "
            "control grid, no limit violated, w no worse than pinv's). pink is a peer.",
        )
    )
    if df["method"].str.startswith("pink").any():
        out.append(
            ctx.para(
                "Published (other hardware, not measured here): a comparable "
                "manipulability-maximising QP controller raised mean manipulability on "
                "Panda by +35.9 % over resolved-rate control (Haviland & Corke 2020)."
            )
        )
    # the time series of each method at its default parameters (the fronts' other points
    # would make the panels unreadable)
    ts = copy.copy(ctx)
    ts.df = df[~df["method"].str.contains("(", regex=False)]
    out += ts.ts_figures(
        ctx.instances(ts.df, ctx.max_ts_instances),
        [
            ("ts/w", "manipulability w", "none", False),
            ("ts/qd_ratio", "max_j |q̇_j| / limit", "maxabs", False),
            ("ts/track_err", "tracking error [m]", "none", True),
        ],
        "manipulability w(t), the largest joint speed over its limit, and the position "
        "tracking error along the path, each method at its default parameters",
    )
    return out


def _cases(ctx, df: pd.DataFrame, gain: str, step: str) -> pd.DataFrame:
    """One row per case: medians over repeats, admissible = every repeat successful; the
    method's name (``_name``) and the interface group the best-of table keeps apart."""
    cm = ctx.case_medians(df, [gain, step])
    cm["_name"] = cm["method"].str.split("(").str[0]
    cm["_qpsolvers"] = cm["backend"] == "qpsolvers:daqp"  # pink's interface and solver
    cm["_admissible"] = cm["_success"] >= 1.0
    return cm


#: w gains within this many percentage points of the best count as a tie (the faster wins):
#: below the table's resolution, e.g. the same QP answered by solvers of different accuracy
TIE_PCT = 0.005


def _best(cases: pd.DataFrame, gain: str, step: str) -> pd.DataFrame:
    """Per (instance, method name, interface): the admissible case of highest w gain (gains
    within TIE_PCT of it: the fastest), with the number of points run and admissible."""
    rows = []
    for _, g in cases.groupby(["instance", "_name", "_qpsolvers"], sort=False):
        ok = g[g["_admissible"] & g[gain].notna()]
        if not len(ok):
            continue
        top = ok[ok[gain] >= ok[gain].max() - TIE_PCT]
        b = top.sort_values([step, gain], ascending=[True, False], na_position="last").iloc[0]
        n = len(g)
        rows.append({**b.to_dict(), "_points": f"{len(ok)} of {n} case{'s' * (n != 1)}"})
    return pd.DataFrame(rows)


def _best_table(ctx, df: pd.DataFrame, cases: pd.DataFrame) -> list:
    gain, step = ctx.metric("w_gain_vs_pinv_pct"), ctx.metric("step_time_median_s")
    split = [ctx.metric(m) for m in ("step_kin_median_s", "step_build_median_s")]
    split.append(ctx.metric("step_qp_median_s"))
    codegen = ctx.metric("codegen_time_s")
    best = _best(cases, gain, step)
    if not len(best):
        return []
    (pink,) = ctx.methods("pink")
    (nlp,) = ctx.methods("nlp_path")
    key = ["instance", "method", "backend", "settings"]
    med = ctx.case_medians(df, [*split, codegen]).set_index(key)
    worst = df.groupby(["instance", "method"])[codegen].max()  # its first case in a worker
    rows = []
    for inst in ctx.instances(best, 50):
        on = best[best["instance"] == inst].sort_values(gain, ascending=False)
        yard = on.loc[on["_name"] == nlp, gain]
        peer = on.loc[(on["_name"] == pink) & on["_qpsolvers"], step]  # on qpsolvers:daqp
        for _, b in on.iterrows():
            share = 100.0 * b[gain] / yard.iloc[0] if len(yard) and yard.iloc[0] > 0 else np.nan
            ratio = b[step] / peer.min() if len(peer) and peer.min() > 0 else np.nan
            m = med.loc[(b["instance"], b["method"], b["backend"], b["settings"])]
            parts = [m[c] for c in split]
            rows.append(
                [
                    inst,
                    b["method"] + (" *(peer)*" if ctx.is_peer(b["method"]) else ""),
                    f"{b['backend']} · {b['settings']}",
                    _signed(b[gain]),
                    _pct(share),
                    ctx.fmt_time(b[step]),
                    ctx.fmt_ratio(ratio, "than pink"),
                    " / ".join(ctx.fmt_time(x) for x in parts) if np.isfinite(parts).any() else "–",
                    _codegen(ctx, m[codegen], worst.get((inst, b["method"]), np.nan)),
                    b["_points"],
                ]
            )
    caption = (
        "Best admissible run of each method per instance (admissible = every repeat solved "
        "and meeting the task: tracking within tolerance on the control grid, no limit "
        "violated, w no worse than pinv's), over every sweep point, backend and preset the "
        "run holds; a method's runs on qpsolvers:daqp are kept apart as the like-for-like "
        "interface and solver of pink; admissible cases = the method's cases (sweep points × "
        "backends × presets) of the interface group that are admissible, of those it ran. Gap "
        "share = w gain / nlp_path's best admissible gain (0 % = pinv, 100 % = nlp_path's "
        "whole-path plan under the same limits and tolerance, at the knots it ran with). "
        "nlp_path is a yardstick, not a bound: its plan is optimal over its knots only (and "
        "within its solver's tolerance), so a per-step method that keeps w higher between "
        "the knots can exceed it — a share above 100 % is such a case, shown as measured. "
        "Step time against pink's = median step time / pink's at its best admissible point on "
        "qpsolvers:daqp, same instance (×N slower or faster than pink); split = "
        "kinematics / QP build / QP solve of qp_tube's step; codegen = its code generation "
        "and C compile in setup: this case's median (a lookup when the worker process has "
        "the library loaded, ~0.1–0.2 s from the disk cache, seconds on a cache miss) and "
        "the largest over the method's cases of the instance in this run. Gains within "
        f"{TIE_PCT:g} points of a method's best count as ties (the faster is shown). "
        + TIMED
        + " "
        + ctx.verdict("success")
    )
    headers = [
        "instance",
        "method (best point)",
        "backend · preset",
        "w gain vs pinv",
        "share of pinv→nlp_path gap",
        "step time",
        "step time against pink's",
        "split kin / build / QP",
        "codegen (setup)",
        "admissible cases",
    ]
    return [ctx.table(headers, rows, caption)]


def _fmt(v, pattern: str) -> str:
    """``pattern`` (a format string) of a finite number, else "–"."""
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "–"
    return pattern.format(v) if np.isfinite(v) else "–"


def _signed(v) -> str:
    return _fmt(v, "{:+.2f} %")


def _pct(v) -> str:
    return _fmt(v, "{:.1f} %")


def _codegen(ctx, this: float, most: float) -> str:
    if not np.isfinite(this):
        return "–"
    return f"{ctx.fmt_time(this)} (max {ctx.fmt_time(most)})"


def _fronts(ctx, cases: pd.DataFrame) -> list:
    """One figure per instance: w gain against median step time of every case (log x);
    admissible cases filled in their method's colour and joined along the method's front
    (best gain at no more step time), the others hollow and grey; nlp_path (no step) and
    pinv as horizontal lines."""
    gain, step = ctx.metric("w_gain_vs_pinv_pct"), ctx.metric("step_time_median_s")
    (nlp,) = ctx.methods("nlp_path")
    out = []
    names = list(dict.fromkeys(cases["_name"]))
    colour = {m: ctx.style(i).get("color") for i, m in enumerate(names)}
    for inst in ctx.instances(cases, 50):
        c = cases[cases["instance"] == inst]
        if not c[step].notna().any():
            continue
        fig, (ax,) = ctx.subplots(1, ncols=1, w=7.6, h=4.4)
        for name in names:
            g = c[c["_name"] == name]
            if not len(g):
                continue
            lab = name + (" (peer)" if ctx.is_peer(name) else "")
            if name == nlp:
                ok = g[g["_admissible"]]
                if len(ok):
                    ax.axhline(ok[gain].max(), color=colour[name], ls="--", lw=1.2, label=lab)
                continue
            g = g[g[step].notna()]
            ok, bad = g[g["_admissible"]], g[~g["_admissible"]]
            if len(bad):
                ax.scatter(bad[step], bad[gain], s=26, facecolors="none", edgecolors="0.6", lw=0.9)
            if len(ok):
                ax.scatter(ok[step], ok[gain], s=30, color=colour[name], label=lab, zorder=3)
                f = ok.sort_values(step)
                front = f[f[gain] >= f[gain].cummax()]
                ax.step(
                    front[step], front[gain], where="post", color=colour[name], lw=1.0, label=lab
                )
            elif len(bad):
                ax.scatter(
                    [],
                    [],
                    s=26,
                    facecolors="none",
                    edgecolors="0.6",
                    label=lab + ": none admissible",
                )
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xscale("log")
        ax.set_xlabel("median step time [s] (log)")
        ax.set_ylabel("mean w gain over pinv [%]")
        ax.set_title(inst, fontsize=10, loc="left")
        ax.grid(alpha=0.3, which="both")
        ctx.legend(ax)
        out.append(
            ctx.figure(
                fig,
                f"front_{inst}",
                f"`{inst}`: quality–cost front, mean w gain over pinv against the median "
                "time of one control step, one point per case (sweep point × backend × "
                "preset, medians over repeats). Filled: admissible (every repeat solved and "
                "meeting the task), joined along each method's front; hollow grey: not "
                "admissible. Dashed: nlp_path's best admissible gain (a whole-path plan, no "
                "step time); 0 = pinv.",
                verdict=ctx.verdict("success"),
            )
        )
    return out
