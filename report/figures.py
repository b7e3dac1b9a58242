"""Matplotlib helpers (Agg backend, dpi 100, every figure closed after saving).

Legibility rules every figure of the report follows (issue 19 §7): distinct line styles (colour,
dash and a width that shrinks with the index, so that coinciding curves stay visible as nested
stripes), legends outside the data (right of the axes), constrained layout (no overlapping
labels), and at most :data:`MAX_LINES` curves a reader tells apart by their legend: a
performance profile with more draws the best few and a band for the rest. :func:`save` records
what each saved figure holds (:func:`figure_stats`); the report writes it to figures.json.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.collections import PolyCollection
from matplotlib.lines import Line2D

from .aggregate import profile_curve

DPI = 100
MAX_LINES = 8  # curves a reader can tell apart by colour and dash
_DASHES = ["-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)), (0, (1, 1)), (0, (8, 2))]
#: what every saved figure held, by file name (filled by :func:`save`, read by the report)
STATS: dict[str, dict] = {}


def style(i: int) -> dict:
    """Colour and dash of the i-th line: tab10 colours and eight dash patterns, so that two
    curves that coincide still show both (a dashed one over a solid one)."""
    cmap = plt.get_cmap("tab10" if i < 10 else "tab20")
    return {"color": cmap(i % 10 if i < 10 else i % 20), "linestyle": _DASHES[i % len(_DASHES)]}


def width(i: int) -> float:
    """Line width of the i-th line, 2.8 down to 1.2: a later line drawn over an earlier
    identical one leaves the earlier one visible as a wider stripe."""
    return max(1.2, 2.8 - 0.25 * (i % 8))


def boxplot(ax, data, **kw):
    """``ax.boxplot`` whose artists are marked as categorical (labelled by the x ticks, not
    counted as curves by :func:`figure_stats`)."""
    out = ax.boxplot(data, **kw)
    for artists in out.values():
        for a in artists:
            a.set_gid("boxplot")
    return out


def figure_stats(fig) -> dict:
    """Per visible axes: ``curves`` (drawn lines of ≥ 3 points; box plots, whose boxes are
    labelled by the ticks, are not curves), ``unlabelled`` (curves whose label is in no
    legend of the figure), ``legend`` (entries of its legend) and ``bands`` (filled areas)."""
    axes = []
    labels = set()
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is not None:
            labels |= {t.get_text() for t in leg.get_texts()}
    for leg in fig.legends:
        labels |= {t.get_text() for t in leg.get_texts()}
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        leg = ax.get_legend()
        entries = [t.get_text() for t in leg.get_texts()] if leg is not None else []
        curves = [
            ln
            for ln in ax.get_lines()
            if isinstance(ln, Line2D)
            and ln.get_visible()
            and ln.get_gid() != "boxplot"
            and ln.get_linestyle() not in ("None", "none", "", " ")
            and len(np.atleast_1d(ln.get_xdata())) >= 3
        ]
        unlabelled = [ln for ln in curves if ln.get_label() not in labels]
        bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
        axes.append(
            {
                "curves": len(curves),
                "unlabelled": len(unlabelled),
                "legend": len(entries),
                "bands": len(bands),
            }
        )
    return {
        "axes": axes,
        "max_curves": max((a["curves"] for a in axes), default=0),
        "max_unlabelled": max((a["unlabelled"] for a in axes), default=0),
        "max_legend": max((a["legend"] for a in axes), default=0),
    }


def save(fig, outdir: Path, name: str) -> str:
    STATS[name] = figure_stats(fig)
    fig.savefig(Path(outdir) / name, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return name


def subplots(n: int, ncols: int = 3, w: float = 4.2, h: float = 3.2, **kw):
    ncols = max(1, min(ncols, n))
    nrows = int(np.ceil(n / ncols))
    kw.setdefault("layout", "constrained")
    fig, axes = plt.subplots(nrows, ncols, figsize=(w * ncols, h * nrows), squeeze=False, **kw)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def legend(ax, n: int = 0) -> None:
    """The legend outside the data, right of ``ax``, naming every labelled line of the
    figure's panels once (two columns beyond 25 entries). A label drawn in several panels is
    given the style of its first line everywhere, so that one legend is true of every panel."""
    handles, labels = [], []
    for a in ax.figure.axes:
        for h, lab in zip(*a.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
            elif isinstance(h, Line2D):
                first = handles[labels.index(lab)]
                if isinstance(first, Line2D):
                    h.set(
                        color=first.get_color(),
                        linestyle=first.get_linestyle(),
                        linewidth=first.get_linewidth(),
                        marker=first.get_marker(),
                        markerfacecolor=first.get_markerfacecolor(),
                        markeredgecolor=first.get_markeredgecolor(),
                    )
    if not handles:
        return
    ax.legend(
        handles,
        labels,
        fontsize=7 if len(labels) > 8 else 8,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0.0,
        ncol=1 + len(labels) // 25,
    )


def _auc(x: np.ndarray, rho: np.ndarray) -> float:
    f = getattr(np, "trapezoid", None) or np.trapz
    return float(f(rho, x))


def performance_profile(
    ratios: pd.DataFrame,
    outdir: Path,
    name: str,
    title: str,
    max_lines: int = MAX_LINES,
    order: list | None = None,
) -> tuple[str, list[str], list[str]]:
    """ratios: problems × solvers (r_ps, inf on failure). Step plot of ρ_s against log₂ τ,
    legend in ``order`` (best first; default: by area under the curve). With more than
    ``max_lines`` solvers the first ``max_lines − 1`` are drawn as lines and the others as one
    grey band (the range of their ρ). Returns (file name, solvers drawn as lines, solvers in
    the band)."""
    fig, ax = plt.subplots(figsize=(8.2, 4.4), layout="constrained")
    fin = ratios.to_numpy(float)
    fin = fin[np.isfinite(fin)]
    xmax = max(1.0, float(np.log2(fin.max())) * 1.08) if len(fin) else 1.0
    curves, scores = {}, {}
    for s in ratios.columns:
        taus, rho = profile_curve(ratios[s])
        x = np.append(np.log2(taus), xmax)
        rho = np.append(rho, rho[-1])
        curves[s] = (x, rho)
        scores[s] = _auc(x, rho)
    if order is None:
        order = sorted(curves, key=lambda s: (-scores[s], str(s)))
    else:
        order = [s for s in order if s in curves] + [s for s in curves if s not in order]
    lines, band = (
        (order, [])
        if len(order) <= max_lines
        else (
            order[: max_lines - 1],
            order[max_lines - 1 :],
        )
    )
    if band:
        grid = np.unique(np.concatenate([curves[s][0] for s in band]))
        vals = np.array([_step_at(*curves[s], grid) for s in band])
        ax.fill_between(
            grid,
            vals.min(0),
            vals.max(0),
            step="post",
            color="0.6",
            alpha=0.35,
            lw=0,
            label=f"{len(band)} others (range of their ρ)",
        )
    for i, s in enumerate(lines):
        x, rho = curves[s]
        ax.step(x, rho, where="post", label=str(s), lw=width(i), **style(i))
    ax.set_xlim(-0.02 * xmax, xmax)
    ax.set_ylim(-0.02, 1.04)
    ax.set_xlabel("log₂ τ  (time ratio to the fastest on each problem)")
    ax.set_ylabel("ρ(τ): share of problems within τ × best")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    legend(ax, len(lines) + bool(band))
    return save(fig, outdir, name), [str(s) for s in lines], [str(s) for s in band]


def _step_at(x: np.ndarray, rho: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """A post-step curve (x, rho) evaluated on ``grid``."""
    idx = np.searchsorted(x, grid, side="right") - 1
    return np.where(idx >= 0, rho[np.clip(idx, 0, len(rho) - 1)], 0.0)
