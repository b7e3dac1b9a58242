"""The ``ik_targets`` family's report section: the per-case table (with each method's median
time per pose over the peer's on the same targets), and from the per-target detail table the
share of targets solved within a given time and the distribution of the time per pose.

Drawn with the report's kit (``ctx``: report/section.py); imports no solver and nothing of
the family's code.
"""

from __future__ import annotations

import numpy as np

#: the peers whose median time per pose each method's is divided by: (method, column title)
PEERS = (("tracik", "median against tracik's"), ("rtb_ik_lm", "median against rtb_ik_lm's"))
TIMED_REGIONS = (
    "What each side's timed region (the time per pose) contains, and what it does outside it. "
    "Every method: its own initial guess per target is the instance's, and the FK check that "
    "decides success runs after, untimed. `newton_pinv`, `dls`, `lm` · numpy, `qp`, `nlp`: the "
    "Python loop of attempts per target (FK, Jacobian, step, 2π wrap); prepare builds the FK "
    "function (and the QP backend / casadi NLP). `lm` · casadi:codegen: one ctypes call per "
    "target running all attempts in C; prepare generates the C code with casadi and compiles "
    "it (or loads the cached .so): `build_time_s`, also inside `setup_time_s`. `rtb_ik_lm`: "
    "one `ik_LM` call per target with rtb's restarts inside C++ (`slimit`; its first search "
    "checks exactly our iterates, each later one a check more; the time budget cannot stop "
    "it), or one call per attempt from the suite's restart configurations "
    "(`restarts=python`); prepare builds the ETS. `tracik`: one `pytracik.ik` call per target "
    "(two threads started per call, random restarts until its timeout = the time budget) and "
    "the 2π wrap into the limits; prepare parses the URDF, builds the solver, checks its FK "
    "against ours and converts each target to a quaternion. No side's timed region includes "
    "work the other does in prepare beyond these conversions (µs per target)."
)


def section(ctx) -> list:
    """Blocks of the quality section (``ctx`` is a report.section.SectionContext)."""
    df = ctx.df
    t_med = ctx.metric("time_median_s")
    cm = ctx.case_medians(df, [t_med])
    ratios = []
    for peer, title in PEERS:
        med = cm[cm["method"] == peer].groupby("instance")[t_med].min()
        if len(med) and df[t_med].notna().any():
            col = f"_vs_{peer}"
            df = df.assign(**{col: df[t_med] / df["instance"].map(med)})
            ratios.append((col, title, ctx.fmt_ratio))
    out = [
        ctx.metric_table(
            [
                "targets",
                "success_rate",
                "time_median_s",
                "time_mean_s",
                "time_p95_s",
                *ratios,
                "time_per_attempt_s",
                "iterations_mean",
                "restarts_mean",
                "over_budget",
                "reached_late",
                "err_median",
                "limit_violations",
                "false_claims",
                "build_time_s",
            ],
            "IK on seeded random reachable poses per case (medians over repeats): share of targets "
            "reached within the time budget per pose (FK of the answer within tolerance and inside "
            "the joint limits, judged by the suite, and the time from the start of the target to "
            "the answer ≤ `time_budget`, default 5 ms, TRAC-IK's timeout, for every method; "
            "`over_budget` counts the targets whose time exceeded it, `reached_late` those "
            "reached only after it — rtb's C++ restart loop cannot be stopped — which are not "
            "successes), time per pose (perf_counter_ns per "
            "target, failures included), its ratio to each peer's median on the same targets in "
            "this run (timed regions below), time per attempt (total time ÷ attempts), "
            "iterations and restarts, the median final error, the targets the method claimed but "
            "did not reach (any makes the case not `solved`), and `build_time_s`: code generation "
            "+ compilation done in prepare (casadi:codegen). `rtb_ik_lm` (roboticstoolbox C++ "
            "`ik_LM`) and `tracik` (TRAC-IK through pytracik) are peers.",
            df=df,
        ),
        ctx.para(TIMED_REGIONS),
        ctx.para(
            "Published (other hardware, not measured here; TRAC-IK's README, 10,000 random "
            "poses, eps 1e-5, 5 ms timeout, times include failures): its v1.4.6 tables give "
            "Panda 99.49 % at 0.50 ms (KDL 61.52 % at 2.17 ms), UR5 99.64 % at 0.36 ms, "
            "iiwa14 99.84 % at 0.35 ms; the current README Panda 99.88 % at 0.37 ms, UR5 "
            "99.17 % at 0.37 ms, iiwa14 99.92 % at 0.28 ms (Beeson & Ames 2015 describe the "
            "method)."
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
    n_all = len(solvers)
    if n_all > 8:  # one backend per method, at most eight lines: the best, each peer's best
        solvers = _eight_lines(ctx, df, [s for s in solvers if s in set(ctx.representatives(df))])
    shown = (
        ""
        if len(solvers) == n_all
        else f" Shown: {len(solvers)} of {n_all} method × backend pairs (one backend per "
        "method; the most targets reached, then the fastest median, and the best variant of "
        "each peer; all are in the table)."
    )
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
            "and robot (from the per-target detail table, repeat 0: a success is reached "
            "within the time budget, so every curve ends at the budget; a curve "
            "that ends below 1 leaves targets unsolved). Peers marked (peer)." + shown,
            verdict=ctx.verdict("reached"),
        )
    )
    out.append(
        ctx.figure(
            fig2,
            "time_dist",
            "Distribution of the time per pose (solved and unsolved targets) "
            "per method and robot: box = quartiles, whiskers 1.5 IQR, points "
            "beyond; log scale." + shown,
            verdict="Verdict: none (every target's time, reached or not).",
        )
    )
    return out


def _eight_lines(ctx, df, reps: list[tuple[str, str, str]]) -> list[tuple[str, str, str]]:
    """At most eight (method, backend, settings): ranked by the share of targets reached
    (mean over the run's rows), then the median time per pose; the best variant of each peer
    (by method name before its parameters) kept, so a peer row is never cut."""

    rc, tc = ctx.metric("success_rate"), ctx.metric("time_median_s")

    def score(key):
        m, b, s = key
        g = df[(df["method"] == m) & (df["backend"] == b) & (df["settings"] == s)]
        rate = g[rc].astype(float).mean() if rc in g else 0.0
        t = g[tc].astype(float).median() if tc in g else np.inf
        return (-(rate if np.isfinite(rate) else 0.0), t if np.isfinite(t) else np.inf)

    ranked = sorted(reps, key=score)
    peers: dict[str, tuple] = {}
    for key in ranked:
        if ctx.is_peer(key[0]):
            peers.setdefault(key[0].split("(")[0], key)
    keep = list(peers.values())[:8]
    for key in ranked:
        if len(keep) >= 8:
            break
        if key not in keep:
            keep.append(key)
    return [k for k in ranked if k in keep]
