"""The ``ik_targets`` family's report section: the per-case table (with each method's median
time per pose over the peer's on the same targets), and from the per-target detail table the
share of targets solved within a given time and the distribution of the time per pose.

Drawn with the report's kit (``ctx``: report/section.py); imports no solver and nothing of
the family's code.
"""

from __future__ import annotations

import numpy as np


def section(ctx) -> list:
    """Blocks of the quality section (``ctx`` is a report.section.SectionContext)."""
    df = ctx.df
    t_med = ctx.metric("time_median_s")
    cm = ctx.case_medians(df, [t_med])
    peer = cm[cm["method"].map(ctx.is_peer)].groupby("instance")[t_med].min()
    df = df.assign(
        _vs_peer=df[t_med] / df["instance"].map(peer)
        if df[t_med].notna().any() and len(peer)
        else np.nan
    )
    out = [
        ctx.metric_table(
            [
                "targets",
                "success_rate",
                "time_median_s",
                "time_mean_s",
                "time_p95_s",
                ("_vs_peer", "median ÷ peer's", ctx.fmt_num),
                "iterations_mean",
                "restarts_mean",
                "err_median",
                "limit_violations",
                "false_claims",
            ],
            "IK on seeded random reachable poses per case (medians over repeats): share of targets "
            "solved (FK of the answer within tolerance and inside the joint limits, judged by the "
            "suite), time per pose (perf_counter_ns per target, failures included), its ratio to "
            "the peer's median on the same targets in this run, iterations and restarts, the "
            "median final error, and the targets the method claimed but did not reach (any makes "
            "the case not `solved`). `rtb_ik_lm` (roboticstoolbox C++ `ik_LM`) is a peer.",
            df=df,
        ),
        ctx.para(
            "Published (other hardware, not measured here): TRAC-IK solves 99.49 % of "
            "random Panda poses at 0.50 ms mean, KDL 61.52 % at 2.17 ms "
            "(Beeson & Ames 2015, tolerance 1e-5, 5 ms timeout)."
        ),
    ]
    det = ctx.detail("ik_targets_detail")
    if det is None or "time_s" not in det or "success" not in det:
        out.extend(
            ctx.dist_figure(
                "dist/time_s",
                "time per pose [s]",
                "time_dist",
                "Distribution of the time per pose per method (the series' "
                "`dist/time_s`, repeat 0)",
            )
        )
        return out
    det = det[det["repeat"] == det["repeat"].min()] if "repeat" in det else det
    insts = ctx.instances(det, ctx.max_instances)
    solvers = list(det.groupby(["method", "backend", "settings"], sort=True).groups)
    reps = set(ctx.representatives(df))
    if len(solvers) > 8:  # one backend per method, at most eight lines
        solvers = [s for s in solvers if s in reps][:8]
    multi = ctx.multi_backend(det)
    fig, axes = ctx.subplots(len(insts), ncols=3, w=4.4, h=3.3)
    fig2, axes2 = ctx.subplots(len(insts), ncols=3, w=4.4, h=3.4)
    for ax, ax2, inst in zip(axes, axes2, insts):
        g = det[det["instance"] == inst]
        data, labels = [], []
        for i, (m, b, s) in enumerate(solvers):
            h = g[(g["method"] == m) & (g["backend"] == b) & (g["settings"] == s)]
            if not len(h):
                continue
            t = np.sort(h.loc[h["success"], "time_s"].dropna().to_numpy(float))
            n = len(h)
            lab = ctx.label(m, b, multi)
            if len(t):
                ax.step(
                    np.concatenate([[t[0]], t]),
                    np.arange(len(t) + 1) / n,
                    where="post",
                    lw=ctx.width(i),
                    label=lab,
                    **ctx.style(i),
                )
            tt = h["time_s"].dropna().to_numpy(float)
            if len(tt):
                data.append(tt[tt > 0] if (tt > 0).any() else tt)
                labels.append(lab)
        ax.set_xscale("log")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("time per pose [s]")
        ax.set_ylabel("share of targets solved")
        ax.set_title(inst, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        if data:
            ctx.boxplot(ax2, data, showfliers=True, flierprops={"markersize": 2})
            ax2.set_xticks(range(1, len(labels) + 1), labels, rotation=40, ha="right", fontsize=8)
            ax2.set_yscale("log")
        ax2.set_ylabel("time per pose [s]")
        ax2.set_title(inst, fontsize=10)
        ax2.grid(alpha=0.3, axis="y")
    if not insts:
        ctx.plt.close(fig)
        ctx.plt.close(fig2)
        return out
    ctx.legend(axes[-1], len(solvers))
    out.append(
        ctx.figure(
            fig,
            "success_vs_time",
            "Share of targets solved within a given time per pose, per method "
            "and robot (from the per-target detail table, repeat 0; a curve "
            "that ends below 1 leaves targets unsolved). Peers marked (peer).",
            verdict=ctx.verdict("reached"),
        )
    )
    out.append(
        ctx.figure(
            fig2,
            "time_dist",
            "Distribution of the time per pose (solved and unsolved targets) "
            "per method and robot: box = quartiles, whiskers 1.5 IQR, points "
            "beyond; log scale.",
            verdict="Verdict: none (every target's time, reached or not).",
        )
    )
    return out
