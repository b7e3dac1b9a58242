"""The ``min_time`` family's report section: the per-case table (durations, gaps, the
re-measured limit excesses including jerk, the solver's own time), each method's solve time
beside toppra's on the same instance with what each timed region holds, Drake's TOPP-RA beside
toppra, the phase plane (s, ṡ) with the maximum-velocity curve, torque and speed over their
limits along the motion, and duration and solve time over each grid-refinement sweep
(instances that differ in ``gridpoints`` only, read from run.json's recorded parameters).

Drawn with the report's kit (``ctx``: report/section.py); imports no solver and nothing of
the family's code.
"""

from __future__ import annotations

import numpy as np

#: where each method's timed solve begins and ends (what it does outside is in its setup)
TIMED = (
    "toppra: compute_parameterization + ParametrizeConstAccel (its constraints are evaluated "
    "on the grid in setup, in the solver wrapper's constructor); drake_toppra: "
    "SolvePathParameterization only (the plant is parsed or built once per robot and "
    "process, and the Toppra object with its limit calls — where Drake evaluates the "
    "constraints on the grid — is built in setup); convex: the solver's construction and "
    "solve and the time law (the shared coefficients, normalised rows, pruning and CSC arrays "
    "in setup; with build=setup Clarabel's construction moves to setup too); collocation: "
    "Ipopt on the NLP built (and compiled) once per instance in setup, plus the toppra guess "
    "with warm_start=path; ruckig: Ruckig.calculate (its input filled in setup); "
    "poly345/cycloidal: the closed form and its torque bisection"
)
#: curves per panel a reader tells apart by their legend (the report kit's rule)
MAX_CURVES = 8


def _formatter(spec: str, suffix: str):
    """A cell formatter: ``format(v, spec) + suffix``, '–' for a missing or non-finite value."""

    def fmt(v) -> str:
        try:
            v = float(v)
        except (TypeError, ValueError):
            return "–"
        return "–" if not np.isfinite(v) else format(v, spec) + suffix

    return fmt


_pct4 = _formatter("+.4f", " %")


def section(ctx) -> list:
    """Blocks of the quality section (``ctx`` is a report.section.SectionContext)."""
    df = _with_toppra_columns(ctx)
    out = [
        ctx.metric_table(
            [
                "gridpoints",
                "duration_s",
                ("_vs_toppra_pct", "Δ vs toppra", _pct4),
                "gap_vs_best_pct",
                "gap_vs_ref_pct",
                "vel_violation",
                "acc_violation",
                "jerk_violation",
                "torque_violation",
                "path_deviation",
                "endpoint_error",
                "jerk_peak",
                "solver_time_s",
                "solver_fn_time_s",
                ("_solve_vs_toppra", "solve time against toppra's", ctx.fmt_ratio),
            ],
            "Time-optimal motion along a path per case (medians over repeats): grid size, the "
            "duration found, its difference to toppra's on the same instance, its gap to the "
            "best verified duration (the closed-form optimum where one exists, else a "
            "high-resolution toppra solve that passes the checks) and to the method's own "
            "reference (path-domain methods: the same-grid problem at high accuracy; "
            "collocation: the continuous reference; ruckig: the closed form), the largest "
            "relative excess of velocity, acceleration, jerk and torque limits re-measured by "
            "sampling the output every 1 ms (T/1000 for motions under 1 s; jerk: forward "
            "differences of the re-sampled q̈, so the peak jerk of toppra/convex shows their "
            "unbounded jerk) and recomputing τ with the numeric RNEA, deviation from the path, "
            "endpoint error, the time the solver itself reports (Clarabel solve_time, which "
            "counts its setup; ECOS runtime; Ipopt t_wall_total) and, for the NLPs, how much "
            "of it went to evaluating the NLP's functions and derivatives (casadi's "
            "t_wall_nlp_*; the rest is Ipopt's own linear algebra), and the median solve time "
            "divided by toppra's median on the same instance and settings. solved = feasible "
            "and within the stated gap of the method's own reference; meets_task = feasible "
            "and within the instance's duration tolerance of the best verified duration. "
            "Methods that cannot honour a jerk limit are skipped on jerk-limited instances; an "
            "'infeasible' answer where the suite holds a verified trajectory is a failed "
            f"claim. Timed regions — {TIMED}.",
            df=df,
        )
    ]
    out += _drake_summary(ctx, df)
    multi = ctx.multi_backend(ctx.df)
    out += _phase_plane(ctx, multi)
    tinsts = [
        i
        for i in ctx.instances(ctx.df, 50)
        if any(k[0] == i and "ts/tau_ratio" in v for k, v in ctx.series.items())
    ]
    out += ctx.ts_figures(
        tinsts[:2],
        [
            ("ts/tau_ratio", "max_j |τ_j| / τ_max", "maxabs", False),
            ("ts/qd_ratio", "max_j |q̇_j| / limit", "maxabs", False),
        ],
        "the largest joint torque and speed as a share of their limits over time (1.0 = at "
        "the limit)",
    )
    out += _grid_sweeps(ctx, multi)
    return out


def _with_toppra_columns(ctx):
    """The run's rows with toppra's median duration, solve and setup time on the same
    instance and settings (toppra, default parameters, where it ran and passed the checks)
    and the ratios to them."""
    d = ctx.df
    (toppra,) = ctx.methods("toppra")
    duration = ctx.metric("duration_s")
    t = d[(d["method"] == toppra) & (d["status"] == "ok")]
    key = ["instance", "settings"]
    med = t.groupby(key)[[duration, "solve_time_s", "setup_time_s"]].median()
    med.columns = ["_t_dur", "_t_solve", "_t_setup"]
    d = d.join(med, on=key)
    return d.assign(
        _vs_toppra_pct=100.0 * (d[duration] / d["_t_dur"] - 1.0),
        _solve_vs_toppra=d["solve_time_s"] / d["_t_solve"],
    )


def _drake_summary(ctx, df) -> list:
    """One paragraph: Drake's TOPP-RA beside toppra over the instances both ran."""
    (drake,) = ctx.methods("drake_toppra")
    d = df[(df["method"] == drake) & (df["status"] == "ok") & df["_t_dur"].notna()]
    if not len(d):
        return []
    g = d.groupby("instance").median(numeric_only=True)
    rel = g["_vs_toppra_pct"].abs()
    worst = rel.idxmax()
    ok = d.groupby("instance")["solved"].mean()
    return [
        ctx.para(
            f"Drake's TOPP-RA (peer, `{drake}`, Interpolation discretisation) beside toppra on "
            f"the {len(g)} instances both ran: durations agree within {rel.max():.4f} % "
            f"(largest on `{worst}`; target 0.1 %); Drake's median solve time is "
            f"{ctx.fmt_ratio(g['_solve_vs_toppra'].median(), 'than toppra')} (from "
            f"{ctx.fmt_ratio(g['_solve_vs_toppra'].min())} to "
            f"{ctx.fmt_ratio(g['_solve_vs_toppra'].max())}), its "
            f"median setup {ctx.fmt_time(g['setup_time_s'].median())} against toppra's "
            f"{ctx.fmt_time(g['_t_setup'].median())}. Drake's timed region is "
            "SolvePathParameterization alone; its setup holds the Toppra object and its limit "
            "calls (where it evaluates the constraints on the grid) and, on the first case of a "
            "robot in a worker, the plant's parse or build and Finalize; toppra's timed region "
            "is its reachability passes and ParametrizeConstAccel, its setup the constraint "
            "evaluation. Drake's answer passes the suite's checks on "
            f"{int((ok > 0.5).sum())} of them: it repeats the last interval's own constraint "
            "at the final grid point instead of imposing the final point's, so decelerating "
            "into the end the re-sampled torque can exceed the limit there."
        )
    ]


def _phase_plane(ctx, multi: bool) -> list:
    df = ctx.df
    insts = [
        i
        for i in ctx.instances(df, 50)
        if any(k[0] == i and "curve2d/phase" in v for k, v in ctx.series.items())
    ][: ctx.max_ts_instances]
    if not insts:
        return []
    fig, axes = ctx.subplots(len(insts), ncols=3, w=4.4, h=3.3)
    n = 0
    for ax, inst in zip(axes, insts):
        reps = ctx.representatives(df[df["instance"] == inst])[: MAX_CURVES - 1]  # + MVC
        mvc_done = False
        for i, r in enumerate(reps):
            s = ctx.series.get((inst, *r), {})
            mvc = s.get("curve2d/mvc")
            if mvc is not None and not mvc_done and np.ndim(mvc) == 2:
                mvc = np.asarray(mvc, float)
                ax.plot(mvc[:, 0], mvc[:, 1], color="k", lw=1.0, ls=":", label="MVC")
                mvc_done = True
            ph = s.get("curve2d/phase")
            if ph is not None and np.ndim(ph) == 2:
                ph = np.asarray(ph, float)
                ax.plot(
                    ph[:, 0],
                    ph[:, 1],
                    lw=ctx.width(i),  # later curves thinner: nested, all visible
                    alpha=0.9,
                    label=ctx.label(r[0], r[1], multi),
                    **ctx.style(i),
                )
        n = max(n, len(reps) + 1)
        ax.set_xlabel("s")
        ax.set_ylabel("ṡ")
        ax.set_title(inst, fontsize=10)
        ax.grid(alpha=0.3)
        top = np.nanmax(
            [
                np.nanmax(np.asarray(v["curve2d/phase"], float)[:, 1])
                for k, v in ctx.series.items()
                if k[0] == inst and "curve2d/phase" in v
            ]
            + [0]
        )
        if np.isfinite(top) and top > 0:
            ax.set_ylim(0, 1.6 * top)
    ctx.legend(axes[-1], n)
    return [
        ctx.figure(
            fig,
            "phase",
            f"Phase plane (s, ṡ) of each method's motion with the maximum-velocity curve "
            f"(MVC, dotted) where the method provides it; methods that solve the same "
            f"discrete problem (toppra, convex, Drake) coincide, so each is drawn in its own "
            f"line style and a width that decreases in drawing order (a thin line inside a "
            f"thick one is the same curve); {ctx.rep_caption}.",
        )
    ]


def _grid_sweeps(ctx, multi: bool) -> list:
    """Duration and solve time against the grid size, over each sweep of instances."""
    df = ctx.df
    duration = ctx.metric("duration_s")
    sweeps = ctx.sweep("gridpoints", ctx.instances(df, 1000))
    if not sweeps:
        return []
    fig, (a1, a2) = ctx.plt.subplots(1, 2, figsize=(11, 4))
    curves = []
    for g in sweeps:
        grid_of = {inst: n for n, inst in g}
        d = df[df["instance"].isin(list(grid_of))]
        d = d.assign(_grid=d["instance"].map(grid_of), _dur=d[duration])
        cm = ctx.case_medians(d, ["_grid", "_dur"])
        for (m, b, s), h in cm.groupby(["method", "backend", "settings"]):
            h = h.sort_values("_grid")
            lab = (
                ctx.label(m, b, multi)
                + (f" · {g[0][1]}…" if len(sweeps) > 1 else "")
                + (f" · {s}" if s != "default" else "")
            )
            curves.append((lab, h))
    # at most MAX_CURVES curves a reader tells apart: the fastest ones by median solve time
    curves.sort(key=lambda c: float(np.nanmedian(c[1]["_solve"])))
    left = curves[MAX_CURVES:]
    for k, (lab, h) in enumerate(curves[:MAX_CURVES]):
        a1.plot(h["_grid"], h["_dur"], marker="o", lw=ctx.width(k), label=lab, **ctx.style(k))
        a2.plot(h["_grid"], h["_solve"], marker="o", lw=ctx.width(k), label=lab, **ctx.style(k))
    a1.set_xscale("log")
    a1.set_xlabel("grid points N")
    a1.set_ylabel("duration [s]")
    a2.set_xscale("log")
    a2.set_yscale("log")
    a2.set_xlabel("grid points N")
    a2.set_ylabel("solve time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    ctx.legend(a2, min(len(curves), MAX_CURVES))  # outside the axes
    more = (
        f"; {len(left)} slower curves left out ({', '.join(c[0] for c in left)}: see the table)"
        if left
        else ""
    )
    names = ", ".join("`" + "`, `".join(i for _, i in g) + "`" for g in sweeps)
    return [
        ctx.figure(
            fig,
            "grid",
            "Duration found (left) and solve time (right, perf_counter_ns, median over "
            "repeats) against the number of grid points N, per method and backend, over the "
            f"instances that differ in their grid only ({names}); unsuccessful runs are drawn "
            f"too (see the table for their status){more}.",
        )
    ]
