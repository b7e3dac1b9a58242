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
#: line styles that keep coinciding curves visible (toppra, convex and Drake overlap)
LINESTYLES = ("-", "--", ":", "-.")


def _pct4(v) -> str:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "–"
    return "–" if not np.isfinite(v) else f"{v:+.4f} %"


def _ratio(v) -> str:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "–"
    return "–" if not np.isfinite(v) else f"{v:.2f}×"


def section(ctx) -> list:
    """Blocks of the quality section (``ctx`` is a report.section.SectionContext)."""
    df = ctx.df
    out = [
        ctx.metric_table(
            [
                "gridpoints",
                "duration_s",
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
            ],
            "Time-optimal motion along a path per case (medians over repeats): grid size, the "
            "duration found, its gap to the best verified duration (the closed-form optimum "
            "where one exists, else a high-resolution toppra solve that passes the checks) and "
            "to the method's own reference (path-domain methods: the same-grid problem at high "
            "accuracy; collocation: the continuous reference; ruckig: the closed form), the "
            "largest relative excess of velocity, acceleration, jerk and torque limits "
            "re-measured by sampling the output every 1 ms (T/1000 for motions under 1 s; jerk: "
            "forward differences of the re-sampled q̈, so the peak jerk of toppra/convex shows "
            "their unbounded jerk) and recomputing τ with the numeric RNEA, deviation from the "
            "path, endpoint error, and the time the solver itself reports beside the harness's "
            "solve time. solved = feasible and within the stated gap of the method's own "
            "reference; meets_task = feasible and within the instance's duration tolerance of "
            "the best verified duration. Methods that cannot honour a jerk limit are skipped "
            "on jerk-limited instances; an 'infeasible' answer where the suite holds a verified "
            "trajectory is a failed claim.",
        )
    ]
    out += _versus_toppra(ctx)
    out += _drake_beside_toppra(ctx)
    multi = ctx.multi_backend(df)
    out += _phase_plane(ctx, multi)
    tinsts = [
        i
        for i in ctx.instances(df, 50)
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


def _toppra_medians(ctx, col: str) -> dict:
    """instance -> median of ``col`` over toppra's default-settings runs (normalised, the
    default backend), where toppra ran successfully."""
    d = ctx.df
    t = d[(d["method"] == ctx.methods("toppra")[0]) & (d["settings"] == "default")]
    t = t[t["success"]]
    return t.groupby("instance")[col].median().to_dict()


def _versus_toppra(ctx) -> list:
    """Each method's median solve time divided by toppra's on the same instance."""
    d = ctx.df
    solve = _toppra_medians(ctx, "solve_time_s")
    d = d[d["instance"].isin(list(solve)) & (d["method"] != "toppra")]
    if not len(d):
        return []
    d = d.assign(
        _toppra_solve=d["instance"].map(solve),
        _vs_toppra=d["solve_time_s"] / d["instance"].map(solve),
    )
    return [
        ctx.metric_table(
            [
                "gridpoints",
                "duration_s",
                ("_toppra_solve", "toppra solve time", ctx.fmt_time),
                ("_vs_toppra", "solve time ÷ toppra's", _ratio),
                "solver_time_s",
            ],
            "Solve time beside toppra's (the median over repeats of the harness's "
            "perf_counter_ns around solve(), divided by toppra's median on the same instance "
            f"and settings; toppra's default wrapper, normalised). Timed regions — {TIMED}. "
            "The solver's own reported time (Clarabel solve_time, which counts its setup; ECOS "
            "runtime; Ipopt t_wall_total) is beside it.",
            df=d,
        )
    ]


def _drake_beside_toppra(ctx) -> list:
    """Drake's TOPP-RA and toppra on the instances both ran: durations and solve times."""
    d = ctx.df
    (drake,) = ctx.methods("drake_toppra")
    duration = ctx.metric("duration_s")
    d = d[d["method"].str.startswith(drake)]
    dur, solve = _toppra_medians(ctx, duration), _toppra_medians(ctx, "solve_time_s")
    setup = _toppra_medians(ctx, "setup_time_s")
    d = d[d["instance"].isin(list(dur)) & (d["status"] == "ok")]
    if not len(d):
        return []
    d = d.assign(
        _toppra_dur=d["instance"].map(dur),
        _rel=100.0 * (d[duration] / d["instance"].map(dur) - 1.0),
        _toppra_setup=d["instance"].map(setup),
        _setup=d["setup_time_s"],
        _toppra_solve=d["instance"].map(solve),
        _vs_toppra=d["solve_time_s"] / d["instance"].map(solve),
    )
    return [
        ctx.metric_table(
            [
                "gridpoints",
                "duration_s",
                ("_toppra_dur", "toppra duration", ctx.fmt_num),
                ("_rel", "Drake vs toppra", _pct4),
                ("_setup", "Drake setup", ctx.fmt_time),
                ("_toppra_setup", "toppra setup", ctx.fmt_time),
                ("_toppra_solve", "toppra solve time", ctx.fmt_time),
                ("_vs_toppra", "Drake solve ÷ toppra's", _ratio),
                "torque_violation",
            ],
            "Drake's TOPP-RA (peer) beside toppra on every instance both ran: durations, their "
            "relative difference, setup and solve times (medians over repeats). Drake's timed "
            "region is SolvePathParameterization alone; its setup holds the Toppra object and "
            "its limit calls (where it evaluates the constraints on the grid) and, on the "
            "first case of a robot in a worker, the plant's parse or build and Finalize. "
            "toppra's timed region is its reachability passes and ParametrizeConstAccel; its "
            "setup evaluates the constraints on the grid. Both impose the same Interpolation "
            "discretisation, except that Drake repeats the last interval's own constraint at "
            "the final grid point instead of imposing the final point's, which the re-sampled "
            "torque check can see there.",
            df=d,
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
        reps = ctx.representatives(df[df["instance"] == inst])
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
                st = dict(ctx.style(i), linestyle=LINESTYLES[i % len(LINESTYLES)])
                ax.plot(
                    ph[:, 0],
                    ph[:, 1],
                    lw=max(0.9, 3.6 - 0.55 * i),  # later curves thinner: nested, all visible
                    alpha=0.9,
                    label=ctx.label(r[0], r[1], multi),
                    **st,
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
    axes[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), ncol=1 + n // 25)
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
    k = 0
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
            st = dict(ctx.style(k), linestyle=LINESTYLES[k % len(LINESTYLES)])
            a1.plot(h["_grid"], h["_dur"], marker="o", lw=1.3, label=lab, **st)
            a2.plot(h["_grid"], h["_solve"], marker="o", lw=1.3, label=lab, **st)
            k += 1
    a1.set_xscale("log")
    a1.set_xlabel("grid points N")
    a1.set_ylabel("duration [s]")
    a2.set_xscale("log")
    a2.set_yscale("log")
    a2.set_xlabel("grid points N")
    a2.set_ylabel("solve time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    # the legend outside the axes: inside it covered the collocation curve
    a2.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), ncol=1 + k // 25)
    names = ", ".join("`" + "`, `".join(i for _, i in g) + "`" for g in sweeps)
    return [
        ctx.figure(
            fig,
            "grid",
            "Duration found (left) and solve time (right, perf_counter_ns, median over "
            "repeats) against the number of grid points N, per method and backend, over the "
            f"instances that differ in their grid only ({names}); unsuccessful runs are drawn "
            "too (see the table for their status).",
        )
    ]
