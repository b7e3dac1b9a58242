"""The ``ik_tracking`` family's report section: the per-case table, peak joint speed against the
distance ε of the path from the singularity (over each sweep of instances that differ in ε
only, read from run.json's recorded parameters), and q̇, σ_min over time.

Drawn with the report's kit (``ctx``: report/section.py); imports no solver and nothing of
the family's code.
"""

from __future__ import annotations

import math

METRICS = (
    "steps",
    "track_err_max",
    "track_err_rms",
    "qd_peak",
    "qd_limit_ratio",
    "sigma_min_min",
    "step_time_median_s",
    "step_residual_max",
    "steps_unsolved",
)


def section(ctx) -> list:
    """Blocks of the quality section (``ctx`` is a report.section.SectionContext)."""
    df = ctx.df
    qd_peak = ctx.metric("qd_peak")
    out = [
        ctx.metric_table(
            METRICS,
            "Closed-loop IK along a path per case (medians over repeats): position tracking "
            "error, the peak joint speed ‖q̇‖ [rad/s] and its ratio to the joint limit, the "
            "smallest singular value of J met, the median time per step (perf_counter_ns), and "
            "what `solved` rests on: the worst step's residual against the method's step "
            "problem (in units of the tolerance; ≤ 1 is solved) and the steps that fail it. "
            "`meets_task` = error within tolerance and joint speeds within limits.",
        )
    ]
    sweeps = [[(e, i) for e, i in g if e > 0] for g in ctx.sweep("eps", ctx.instances(df, 1000))]
    sweeps = [g for g in sweeps if len(g) >= 2]
    eps_of = {i: e for g in sweeps for e, i in g}
    d = df[df["instance"].isin(list(eps_of))]
    if len(d) and d[qd_peak].notna().any():
        d = d.assign(_eps=d["instance"].map(eps_of))
        fig, ax = ctx.plt.subplots(figsize=(6.4, 4.4), layout="constrained")
        multi = ctx.multi_backend(d)
        reps = set(ctx.representatives(d))
        k = 0
        for gi, g in enumerate(sweeps):
            cm = ctx.case_medians(d[d["instance"].isin([i for _, i in g])], [qd_peak, "_eps"])
            groups = list(cm.groupby(["method", "backend", "settings"], sort=True))
            if len(groups) > 8:  # one line per method, then the eight of lowest peak speed
                groups = [x for x in groups if x[0] in reps]
                groups = sorted(groups, key=lambda x: x[1][qd_peak].median())[:8]
            for (m, b, s), h in groups:
                h = h.sort_values("_eps")
                label = ctx.label(m, b, multi) + (f" · {s}" if s != "default" else "")
                st = ctx.style(k)
                colour = st.get("color")
                ax.plot(
                    h["_eps"],
                    h[qd_peak],
                    lw=ctx.width(k),
                    label=label + (f" · {g[0][1]}…" if len(sweeps) > 1 else ""),
                    **st,
                )
                meets = h["_meets"] >= 0.5
                ax.plot(h["_eps"][meets], h[qd_peak][meets], "o", color=colour, ms=6)
                ax.plot(
                    h["_eps"][~meets],
                    h[qd_peak][~meets],
                    "o",
                    mfc="white",
                    color=colour,
                    ms=6,
                )
                k += 1
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("ε: distance of the path from the singularity")
        ax.set_ylabel("peak ‖q̇‖ [rad/s]")
        ax.grid(alpha=0.3, which="both")
        ctx.legend(ax, k)
        out.append(
            ctx.figure(
                fig,
                "qd_peak_vs_eps",
                "Peak joint speed against the distance ε of the path from the "
                "singularity, log–log, per method (the pseudo-inverse grows like v/ε, "
                "damped least squares stays bounded), over the instances that differ in ε only "
                "(ε from the parameters run.json records); peak ‖q̇‖ is the `qd_peak` column "
                "(median over repeats); at most eight lines (one backend per method, then the "
                "lowest peaks). Filled marker: the case meets the task in most repeats; hollow: "
                "it does not.",
                verdict=ctx.verdict("meets_task"),
            )
        )
    # q̇ and sigma_min over time: the instance closest to the singularity, and one other
    insts = sorted(ctx.instances(df, 50), key=lambda i: (eps_of.get(i, math.inf), i))[:2]
    out += ctx.ts_figures(
        insts,
        [("ts/qd_norm", "‖q̇‖ [rad/s]", "none", True), ("ts/sigma_min", "σ_min(J)", "none", True)],
        "joint speed ‖q̇‖ and the smallest singular value of J over time",
    )
    return out
