"""The ``synthesis`` family's report section: the per-case design table (with each design's
structural-error reduction against the best least-squares design of its task), the structural
error against ψ, and the synthesised linkages drawn at five input angles.

Drawn with the report's kit (``ctx``: report/section.py); imports no solver and nothing of
the family's code.
"""

from __future__ import annotations

import numpy as np


def section(ctx) -> list:
    """Blocks of the quality section (``ctx`` is a report.section.SectionContext)."""
    df = ctx.df
    ls_methods = ctx.methods("normal_equations", "qr", "svd")
    err = ctx.metric("structural_error_max_deg")
    ls = df[df["method"].isin(ls_methods)].groupby("instance")[err].min()
    df = df.assign(_vs_ls=100 * (1 - df[err] / df["instance"].map(ls)) if len(ls) else np.nan)
    out = [
        ctx.metric_table(
            [
                "m",
                "design_error",
                "structural_error_max_deg",
                "structural_error_rms_deg",
                ("_vs_ls", "max err reduction vs LS", ctx.fmt_pct),
                "assembles",
                "grashof",
                "transmission_min_deg",
                "transmission_max_deg",
                "cond_T",
                "improved",
                "nlp_kept",
            ],
            "Four-bar function-generator designs per case: m task points, the least-squares design "
            "error e_d0 = ‖e₀‖/√m, the structural error φ(ψ) − φ̄ over the task [deg] (maximum and "
            "RMS, by the output-angle algorithm on the design's assembly branch), its maximum's "
            "reduction against the best least-squares design (normal equations/QR/SVD) on the same "
            "task, whether the linkage assembles over the whole input range, its Grashof class, the "
            "transmission-angle range and the condition number of the synthesis matrix; for the "
            "NLPs, whether the NLP improved on its least-squares start and which design it "
            "returned (`LS start`: the least-squares design, not the NLP's — its errors are the "
            "start's).",
            df=df,
        )
    ]
    assembles = ctx.metric("assembles")
    bad = ctx.case_medians(df, [assembles])
    bad = bad[(bad[assembles] == 0) & bad["method"].isin(ls_methods + ctx.methods("exact"))]
    if len(bad):
        out.append(
            ctx.para(
                "Least-squares or exact designs that do **not** assemble over the "
                "whole input range: "
                + ", ".join(f"`{r.instance}` ({r.method})" for r in bad.itertuples())
                + "."
            )
        )
    insts = [
        i
        for i in ctx.instances(df, ctx.max_instances)
        if any(k[0] == i and "curve2d/error_vs_psi" in v for k, v in ctx.series.items())
    ]
    multi = ctx.multi_backend(df)
    if insts:
        fig, axes = ctx.subplots(len(insts), ncols=3, w=4.4, h=3.2)
        n = 0
        color: dict[str, int] = {}  # one style per method across the panels
        for ax, inst in zip(axes, insts):
            reps = _one_ls(ctx.representatives(df[df["instance"] == inst]), ls_methods)[:8]
            for r in reps:
                i = color.setdefault(r[0], len(color))
                c = ctx.series.get((inst, *r), {}).get("curve2d/error_vs_psi")
                if c is None or np.ndim(c) != 2 or len(c) == 0:
                    continue
                c = np.asarray(c, float)
                ax.plot(
                    c[:, 0],
                    c[:, 1],
                    marker="." if len(c) < 60 else None,
                    lw=ctx.width(i),
                    label=ctx.label(r[0], r[1], False),  # its backend may differ per task
                    **ctx.style(i),
                )
            n = len(color)
            ax.axhline(0, color="k", lw=0.6)
            ax.set_title(inst, fontsize=10)
            ax.set_xlabel("ψ [deg]")
            ax.set_ylabel("φ(ψ) − φ̄ [deg]")
            ax.grid(alpha=0.3)
        ctx.legend(axes[-1], n)
        out.append(
            ctx.figure(
                fig,
                "error_vs_psi",
                f"Structural error φ(ψ) − φ̄(ψ) against the input angle ψ, per task; "
                f"{ctx.rep_caption}; normal equations, QR and SVD give the same design, so "
                f"one of them is drawn (at most eight lines). Verdict: none for the curves "
                f"(every design is drawn whatever its verdicts; `meets_task` asks its largest "
                f"|error| at the task points to be within the tolerance).",
            )
        )
    out.extend(_linkages(ctx, multi, ls_methods))
    return out


def _linkages(ctx, multi: bool, ls_methods: tuple[str, ...]) -> list:
    df = ctx.df
    out = []
    insts = [
        i
        for i in ctx.instances(df, 50)
        if any(k[0] == i and "skeleton3d" in v for k, v in ctx.series.items())
    ][:2]
    pref = list(
        ctx.methods(
            "exact", "svd", "qr", "normal_equations", "qp_ls", "nlp_structural", "nlp_minimax"
        )
    )
    for inst in insts:
        reps = [
            r
            for r in ctx.representatives(df[df["instance"] == inst])
            if "skeleton3d" in ctx.series.get((inst, *r), {})
        ]
        reps.sort(key=lambda r: pref.index(r[0]) if r[0] in pref else len(pref))
        pick = _one_ls(reps, ls_methods)[:4]  # one least-squares method beside the others
        if not pick:
            continue
        fig, axes = ctx.subplots(len(pick), ncols=4, w=3.4, h=3.2)
        for ax, r in zip(axes, pick):
            s = ctx.series[(inst, *r)]
            sk = np.asarray(s["skeleton3d"], float)
            idx = np.unique(np.linspace(0, len(sk) - 1, 5).round().astype(int))
            for j, f in enumerate(idx):
                p = sk[f]
                if not np.all(np.isfinite(p)):
                    continue
                a = 0.35 + 0.65 * j / max(1, len(idx) - 1)
                lab = f"input angle {j + 1} of {len(idx)}"  # the same labels in every panel
                ax.plot(
                    p[:, 0],
                    p[:, 1],
                    "-o",
                    ms=3,
                    lw=1.6,
                    alpha=a,
                    color=ctx.plt.cm.viridis(j / max(1, len(idx) - 1)),
                    label=lab,
                )
                ax.plot([p[0, 0], p[-1, 0]], [p[0, 1], p[-1, 1]], "k--", lw=0.7, alpha=0.5)
            cm = s.get("curve2d/coupler_midpoint")
            if cm is not None and np.ndim(cm) == 2:
                ax.plot(cm[:, 0], cm[:, 1], color="0.6", lw=0.8, label="coupler midpoint path")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(ctx.label(r[0], r[1], multi), fontsize=9)
            ax.grid(alpha=0.3)
        ctx.legend(axes[-1], 6)
        out.append(
            ctx.figure(
                fig,
                f"linkage_{inst}",
                f"`{inst}`: the synthesised four-bar drawn at five input angles equally spaced "
                f"over the range where it assembles (light to dark: first to last; ground link "
                f"dashed, coupler midpoint path grey), "
                f"per method (one least-squares method shown), from the series' "
                f"`skeleton3d` joint positions. Verdict: none (drawn whatever its verdicts; "
                f"the panel title is the method).",
            )
        )
    return out


def _one_ls(reps: list, ls_methods: tuple[str, ...]) -> list:
    """The representatives with only the first least-squares method (normal equations, QR and
    SVD return the same design: their curves would coincide)."""
    seen, out = False, []
    for r in reps:
        if r[0] in ls_methods:
            if seen:
                continue
            seen = True
        out.append(r)
    return out
