"""The kit a family's report section is drawn with: :class:`SectionContext`.

A family brings its own section as ``section(ctx) -> list[block]`` in the module its
``Family.report`` names (``problems/<family>/report.py``). That module imports nothing of the
report package and no solver: everything it needs comes in through ``ctx`` — the family's rows
of the run, its record from run.json (metric columns with unit, direction and caption; peers;
extra tables; every instance's resolved parameters), the saved series, and builders for tables,
figures and text (docs/architecture.md, "Adding a family").

Metric columns are named through :meth:`SectionContext.metric` / :meth:`metric_table`, which
refuse a metric the family does not declare; tests/test_report_entries.py checks every
family's report module for that without running it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from bench.results import FamilyRecord, load_series

from .aggregate import KEY, fmt_num, fmt_ratio, fmt_time, is_peer
from .comparisons import VERDICT_NOTE
from .doc import Figure, Para, Table
from .figures import boxplot, legend, plt, save, style, subplots, width
from .tables import case_medians, case_table, fmt_pct, fmt_share, metric_column

MAX_INSTANCES = 6
MAX_TS_INSTANCES = 3
REP_CAPTION = (
    "one line per method; where a method ran on several backends the one with the "
    "smallest median solve time among its `solved` runs is drawn (repeat 0's series)"
)
#: what a figure caption says when its section names no verdict
NO_VERDICT = "Verdict: none — every answer drawn is shown whatever its verdicts."


class UndeclaredMetric(KeyError):
    """A report section named a metric its family does not declare."""


def safe_name(s: str) -> str:
    """A string as a file-name part."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", s)[:80]


class SectionContext:
    """Everything a family's report section sees (one object per family per report)."""

    max_instances = MAX_INSTANCES
    max_ts_instances = MAX_TS_INSTANCES
    rep_caption = REP_CAPTION
    # the plotting kit (matplotlib, Agg backend, figures closed after saving)
    plt = plt
    style = staticmethod(style)
    width = staticmethod(width)
    boxplot = staticmethod(boxplot)
    subplots = staticmethod(subplots)
    legend = staticmethod(legend)
    # formatting
    fmt_time = staticmethod(fmt_time)
    fmt_num = staticmethod(fmt_num)
    fmt_pct = staticmethod(fmt_pct)
    fmt_share = staticmethod(fmt_share)
    fmt_ratio = staticmethod(fmt_ratio)  # a time ratio as "×4.4 slower" / "×2 faster"

    def __init__(
        self,
        record: FamilyRecord,
        df: pd.DataFrame,
        extra: dict[str, pd.DataFrame],
        run_dir: Path,
        outdir: Path,
    ) -> None:
        self.record = record
        self.family = record.name
        self.df = df
        self.extra = extra
        self.run_dir = Path(run_dir)
        self.outdir = Path(outdir)
        self.prefix = safe_name(record.name)
        self._series: dict | None = None

    # ------------------------------------------------------------ data
    @property
    def series(self) -> dict[tuple, dict]:
        """(instance, method, backend, settings) -> {key: array}, loaded on first use."""
        if self._series is None:
            try:
                self._series = {
                    tuple(k[c] for c in KEY[1:]): v
                    for k, v in load_series(self.run_dir, self.family)
                }
            except Exception:  # noqa: BLE001 - a torn or foreign file must not sink the report
                self._series = {}
        return self._series

    def metric(self, name: str) -> str:
        """The column of a declared metric (UndeclaredMetric otherwise): how a section names
        the metrics it draws."""
        if self.record.metric(name) is None:
            raise UndeclaredMetric(f"metric {name!r} is not declared by family {self.family}")
        return name

    def methods(self, *names: str) -> tuple[str, ...]:
        """The family's methods ``names`` (KeyError for one it does not register): how a
        section names the methods it treats apart."""
        for n in names:
            if self.record.methods and n not in self.record.methods:
                raise KeyError(f"method {n!r} is not a method of family {self.family}")
        return names

    def detail(self, table: str) -> pd.DataFrame | None:
        """A declared extra table of this run (``success`` as bool, the profile's time column
        numeric), or None when the run has none."""
        decl = self.record.tables.get(table)
        if decl is None:
            raise KeyError(f"table {table!r} is not declared by family {self.family}")
        d = self.extra.get(table)
        if d is None or not len(d):
            return None
        d = d.copy()
        if "success" in d and d["success"].dtype != bool:
            d["success"] = d["success"].astype(str).str.lower().isin(["true", "1", "1.0"])
        if decl.time and decl.time in d:
            d[decl.time] = pd.to_numeric(d[decl.time], errors="coerce")
        return d

    def params(self, instance: str) -> dict:
        """The instance's resolved parameters as run.json records them ({} if unrecorded)."""
        return dict(self.record.instances.get(instance, {}))

    def sweep(self, param: str, instances: Sequence[str]) -> list[list[tuple[float, str]]]:
        """Sweeps over ``param``: groups of the given instances whose recorded parameters
        differ in ``param`` only, each as [(value, instance)] sorted by value (one instance per
        value), keeping groups with at least two values."""
        groups: dict[str, dict[float, str]] = {}
        for inst in instances:
            p = self.params(inst)
            if param not in p or not isinstance(p[param], (int, float)):
                continue
            rest = repr(sorted((k, v) for k, v in p.items() if k != param))
            groups.setdefault(rest, {}).setdefault(float(p[param]), inst)
        return [sorted(g.items()) for g in groups.values() if len(g) >= 2]

    def is_peer(self, method: str) -> bool:
        return is_peer(method, self.record.peers)

    def label(self, method: str, backend: str, multi_backend: bool) -> str:
        """A legend label: the method, marked (peer), with the backend where several ran."""
        s = method + (" (peer)" if self.is_peer(method) else "")
        return f"{s} · {backend}" if multi_backend else s

    @staticmethod
    def multi_backend(df: pd.DataFrame) -> bool:
        """Did some method run on more than one backend?"""
        return bool(df.groupby("method")["backend"].nunique().max() > 1)

    @staticmethod
    def instances(df: pd.DataFrame, n: int) -> list[str]:
        """The first ``n`` instances in run order."""
        return list(dict.fromkeys(df["instance"]))[:n]

    @staticmethod
    def representatives(df: pd.DataFrame) -> list[tuple[str, str, str]]:
        """One (method, backend, settings) per method for the time-series figures: the backend
        with the smallest median solve time among its ``solved`` runs (else the first), default
        settings first."""
        out = []
        for m, g in df.groupby("method", sort=False):
            sets = sorted(g["settings"].unique(), key=lambda s: (s != "default", s))
            g = g[g["settings"] == sets[0]]
            ok = g[g["solved"]]
            src = ok if len(ok) else g
            med = src.groupby("backend")["solve_time_s"].median().sort_values()
            b = med.index[0] if len(med) and med.notna().any() else g["backend"].iloc[0]
            out.append((m, b, sets[0]))
        return out

    @staticmethod
    def case_medians(df: pd.DataFrame, cols: list[str]) -> pd.DataFrame:
        """One row per case: medians over repeats of numeric columns, the success share
        (``_success``), the status summary (``_status``) and median solve time (``_solve``)."""
        return case_medians(df, cols)

    # ------------------------------------------------------------ blocks
    def metric_table(
        self,
        columns: Sequence[str | tuple[str, str, Callable | None]],
        caption: str,
        df: pd.DataFrame | None = None,
    ) -> Table:
        """The per-case table (medians over repeats) of ``columns``, sorted by instance, method,
        backend: a name is a declared metric (heading and format from its caption and unit;
        left out when this run's record lacks it, i.e. the run predates the metric), a tuple
        (column starting with '_', heading, formatter) a column the section derived in
        ``df``."""
        cols = []
        for c in columns:
            if isinstance(c, str):
                if self.record.metric(c) is None and self.record.metrics:
                    continue  # a run folder made before the family declared this metric
                cols.append(metric_column(self.record.metric(self.metric(c))))
            elif not c[0].startswith("_"):
                raise ValueError(f"derived column {c[0]!r} must start with '_'")
            else:
                cols.append(c)
        return case_table(
            self.df if df is None else df,
            cols,
            caption,
            sort=["instance", "method", "backend"],
            peers=self.record.peers,
        )

    @staticmethod
    def para(text: str) -> Para:
        return Para(text)

    @staticmethod
    def table(headers: list[str], rows: list[list[str]], caption: str) -> Table:
        """A table the section composed itself (cells already formatted; first column left)."""
        return Table(headers, rows, caption, align=["l"] + ["r"] * (len(headers) - 1))

    @staticmethod
    def verdict(name: str) -> str:
        """The caption sentence naming a verdict: ``solved``, ``meets_task``, ``success`` or
        ``reached`` (per IK target)."""
        return VERDICT_NOTE[name]

    def figure(self, fig, what: str, caption: str, verdict: str = "") -> Figure:
        """Save ``fig`` as ``<family>_<what>.png`` in the report folder (and close it).
        ``verdict``: the sentence naming the verdict the figure uses (see
        :data:`VERDICT_NOTE`); without one, the caption says it uses none."""
        if "Verdict" not in caption:
            caption = caption.rstrip() + " " + (verdict or NO_VERDICT)
        return Figure(save(fig, self.outdir, f"{self.prefix}_{safe_name(what)}.png"), caption)

    def ts_panels(self, inst: str, panels: Sequence[tuple[str, str, str, bool]]):
        """A row of time-series panels of one instance, one line per representative method:
        panels are (series key, y label, reduce 'maxabs'|'none', log-y). None when no series."""
        reps = self.representatives(self.df[self.df["instance"] == inst])
        multi = self.multi_backend(self.df)
        avail = [n for n in panels if any(n[0] in self.series.get((inst, *r), {}) for r in reps)]
        if not avail:
            return None
        fig, axes = subplots(len(avail), ncols=len(avail), w=4.6, h=3.3, layout="constrained")
        for ax, (key, ylab, red, logy) in zip(axes, avail):
            k = 0
            for r in reps:
                s = self.series.get((inst, *r), {})
                if key not in s:
                    continue
                y = np.asarray(s[key], float)
                if y.ndim > 1:
                    y = np.nanmax(np.abs(y), axis=1) if red == "maxabs" else y[:, 0]
                t = np.asarray(s.get("t", np.arange(len(y))), float)
                if len(t) != len(y):
                    t = np.arange(len(y))
                ax.plot(t, y, lw=width(k), label=self.label(r[0], r[1], multi), **style(k))
                k += 1
            if logy:
                ax.set_yscale("log")
            ax.set_xlabel("t [s]")
            ax.set_ylabel(ylab)
            ax.grid(alpha=0.3)
        axes[0].set_title(inst, fontsize=10, loc="left")
        legend(axes[-1], len(reps))
        return fig

    def ts_figures(
        self, instances: Sequence[str], panels: Sequence[tuple[str, str, str, bool]], what: str
    ) -> list[Figure]:
        """One :meth:`ts_panels` figure per instance (``ts_<instance>.png``), captioned
        "`instance`: ``what``, <how the lines are chosen>"; instances without series skipped."""
        out = []
        for inst in instances:
            fig = self.ts_panels(inst, panels)
            if fig is not None:
                out.append(self.figure(fig, f"ts_{inst}", f"`{inst}`: {what}, {REP_CAPTION}."))
        return out

    def dist_figure(self, key: str, ylab: str, what: str, caption: str) -> list[Figure]:
        """Box plots of a ``dist/`` series per representative method, one panel per instance."""
        insts = [
            i
            for i in self.instances(self.df, MAX_INSTANCES)
            if any(k[0] == i and key in v for k, v in self.series.items())
        ]
        if not insts:
            return []
        fig, axes = subplots(len(insts), ncols=3, w=4.4, h=3.4)
        multi = self.multi_backend(self.df)
        for ax, inst in zip(axes, insts):
            data, labels = [], []
            for r in self.representatives(self.df[self.df["instance"] == inst]):
                v = self.series.get((inst, *r), {}).get(key)
                if v is not None and len(v):
                    v = np.asarray(v, float)
                    data.append(v[np.isfinite(v)])
                    labels.append(self.label(r[0], r[1], multi))
            if data:
                boxplot(ax, data, flierprops={"markersize": 2})
                ax.set_xticks(
                    range(1, len(labels) + 1), labels, rotation=40, ha="right", fontsize=8
                )
                ax.set_yscale("log")
            ax.set_ylabel(ylab)
            ax.set_title(inst, fontsize=10)
        return [self.figure(fig, what, caption + "; log scale.")]
