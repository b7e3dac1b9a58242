"""The report's two kinds of comparison (issue 18 §2) and the overview's picks (§3, issue 19 §5).

*Solvers* — one method on several backends, the qpbenchmark question: per method × settings,
a table over its backends on the verdict ``solved`` and solve time (shifted geometric mean over
the problems solved, failure counts beside it, and qpbenchmark's own sgm — unsolved problems
charged the run's time limit, shift 10 s — as a ratio to the best), and a performance profile.

*Algorithms* — different methods on the same instance, the question of the course notes: per
instance, each method on its best backend × settings, ranked by the verdict ``meets_task``,
then the family's primary quality metric (``Family.primary``), then time; and a performance
profile of the methods on ``meets_task`` and time.

A profile is drawn only over problems every plotted solver ran on — one profile per set of
solvers that share their problems (issue 13 §6) — and only with three problems or more (a
table says it all below that); beyond eight curves the best seven are drawn and a band holds
the rest (report/figures.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from bench.results import FamilyRecord

from .aggregate import (
    KEY,
    QPBENCH_SHIFT_S,
    fmt_num,
    fmt_time,
    is_peer,
    method_label,
    nice_shift,
    profile_ratios,
    sgm,
    sgm_charged,
)
from .doc import Figure, Para, Table
from .figures import performance_profile
from .tables import metric_column

MIN_PROBLEMS = 3  # fewer problems: a table, never a profile
MAX_PROFILES = 3  # profiles per comparison (the largest shared problem sets)

#: how every caption names the verdict it uses
VERDICT_NOTE = {
    "solved": "Verdict: `solved` (the method solved the problem it poses, re-measured by the "
    "suite; the family's definition is in its introduction).",
    "meets_task": "Verdict: `meets_task` (the answer meets the instance's engineering "
    "tolerance; the family's definition is in its introduction).",
    "success": "Verdict: `success` = `solved` ∧ `meets_task` ∧ status ok.",
    "reached": "Verdict: per target, reached (FK within tolerance and inside the joint limits, "
    "the per-target form of both `solved` and `meets_task`).",
}


@dataclass
class Problems:
    """Per (method, backend, settings, problem): ``ok`` (the verdict held in most repeats) and
    ``t`` (median solve time over repeats, s); ``unit`` and ``how`` for captions."""

    table: pd.DataFrame  # columns method, backend, settings, instance, problem, ok, t
    unit: str
    how: str
    verdict: str  # the VERDICT_NOTE key that applies


def item_table(record: FamilyRecord, extra: dict[str, pd.DataFrame]):
    """The family's per-item table with a problem and a time column (ik_targets' per-target
    detail), or None."""
    for t in record.tables.values():
        d = extra.get(t.name)
        if (
            t.problem
            and t.time
            and d is not None
            and len(d)
            and {t.problem, t.time, "success"} <= set(d.columns)
        ):
            return t, d
    return None


def problems(
    df: pd.DataFrame, record: FamilyRecord, extra: dict[str, pd.DataFrame], verdict: str
) -> Problems:
    """The problems of a comparison: one per instance, judged by ``verdict`` (a CSV column),
    or one per item of the family's per-item table (judged by its ``success``: reached)."""
    ran = df[df["status"] != "skipped"]
    it = item_table(record, extra)
    if it is not None:
        decl, d = it
        d = d.assign(
            _ok=d["success"].astype(str).str.lower().isin(["true", "1", "1.0"]).astype(float),
            _t=pd.to_numeric(d[decl.time], errors="coerce"),
            problem=d["instance"].astype(str) + "#" + d[decl.problem].astype(str),
        )
        g = d.groupby(["method", "backend", "settings", "instance", "problem"], sort=False)
        tab = g.agg(ok=("_ok", "mean"), t=("_t", "median")).reset_index()
        tab["ok"] = tab["ok"] >= 0.5
        how = (
            f"problem = instance × {decl.problem} (from `{decl.name}.csv`), time `{decl.time}` "
            f"per {decl.problem}, median over repeats"
        )
        return Problems(tab, f"instance × {decl.problem}", how, "reached")
    d = ran.assign(_ok=ran[verdict].astype(float), _t=pd.to_numeric(ran["solve_time_s"]))
    g = d.groupby(KEY, sort=False)
    tab = g.agg(ok=("_ok", "mean"), t=("_t", "median")).reset_index()
    tab["ok"] = tab["ok"] >= 0.5
    tab["problem"] = tab["instance"]
    how = "problem = instance, `solve_time_s` median over repeats, the verdict in most repeats"
    return Problems(tab, "instance", how, verdict)


def shared_sets(ran: dict[str, set], max_sets: int = MAX_PROFILES) -> list[tuple[list, list]]:
    """(solvers, problems) groups to draw: for each distinct problem set S of some solver,
    largest first, the solvers that ran on all of S, over S; groups of one solver, or with
    the same solvers as a larger group, are left out."""
    out: list[tuple[list, list]] = []
    seen: list[set] = []
    for S in sorted({frozenset(v) for v in ran.values()}, key=lambda s: (-len(s), sorted(s))):
        members = [k for k, v in ran.items() if S <= v]
        if len(members) < 2 or any(set(members) <= m for m in seen):
            continue
        seen.append(set(members))
        out.append((members, sorted(S)))
        if len(out) >= max_sets:
            break
    return out


def profile_figures(
    P: Problems,
    label: Callable[[tuple], str],
    outdir: Path,
    stem: str,
    title: str,
    what: str,
    order: list[str] | None = None,
) -> tuple[list, list[str]]:
    """Performance profiles of the solvers in ``P`` (keys (method, backend, settings)), one per
    shared problem set with ≥ MIN_PROBLEMS problems, the legend in ``order`` (labels, best
    first; default: by area under the curve); returns (figures, notes on the sets without a
    profile)."""
    tab = P.table
    keys = list(dict.fromkeys(zip(tab["method"], tab["backend"], tab["settings"])))
    ran = {k: set() for k in keys}
    for k, p in zip(zip(tab["method"], tab["backend"], tab["settings"]), tab["problem"]):
        ran[k].add(p)
    t = tab.assign(_t=tab["t"].where(tab["ok"], np.inf))
    t["_k"] = list(zip(t["method"], t["backend"], t["settings"]))
    piv = t.pivot_table(index="problem", columns="_k", values="_t", aggfunc="min")
    figs, notes = [], []
    groups = shared_sets(ran)
    for j, (members, probs) in enumerate(groups):
        sub = piv.loc[probs, members]
        r = profile_ratios(sub.fillna(np.inf))
        names = [label(k) for k in members]
        if len(r) < MIN_PROBLEMS:
            notes.append(
                f"{', '.join(names)} share {len(probs)} problem(s) ({len(r)} solved by one of "
                f"them at least): fewer than {MIN_PROBLEMS}, so the table above says it all and "
                "no profile is drawn"
            )
            continue
        r.columns = names
        full = len(members) == len(keys)
        name, lines, band = performance_profile(
            r,
            outdir,
            f"{stem}{'' if j == 0 else f'_{j + 1}'}.png",
            f"{title} ({len(r)} problems)",
            order=order,
        )
        over = (
            f"over the {len(probs)} problems every plotted solver ran on"
            if not full
            else f"over the {len(probs)} problems they all ran on"
        )
        drop = len(probs) - len(r)
        caption = (
            f"Dolan–Moré performance profile of {what}, {over}"
            + (f" ({drop} that none of them solved left out)" if drop else "")
            + f": r = t / (fastest time on the problem), ρ(τ) = share of problems with r ≤ τ, "
            f"against log₂ τ; {P.how}; a problem a solver did not solve counts as r = ∞. Higher "
            "and further left is better; the right end is the share solved. Legend ordered "
            + ("as the table ranks" if order else "by area under the curve")
            + (
                f"; the best {len(lines)} drawn as lines, the other {len(band)} as a grey band "
                f"(the range of their ρ): {', '.join(band)}"
                if band
                else ""
            )
            + f". {VERDICT_NOTE[P.verdict]}"
        )
        figs.append(Figure(name, caption))
    return figs, notes


# ---------------------------------------------------------------- solvers


@dataclass
class SolverRow:
    method: str
    backend: str
    settings: str
    problems: int
    solved: int
    sgm: float  # over the solved problems (shift ``shift``)
    qpb: float  # qpbenchmark's sgm (unsolved charged the time limit, shift 10 s)
    median: float  # median time over the solved problems


@dataclass
class SolverGroup:
    """Backends of one method × settings that ran on the same problems, ranked on them."""

    method: str
    settings: str
    problems: list[str]
    rows: list[SolverRow]
    table: pd.DataFrame  # the Problems rows of these backends on these problems


def solver_ranking(P: Problems, limit: float) -> dict[tuple[str, str], list[SolverGroup]]:
    """Per (method, settings) that ran on several backends: one group per set of backends that
    share their problems (:func:`shared_sets`), each ranked as qpbenchmark ranks (its sgm with
    every unsolved problem charged ``limit``: most problems solved first, then time)."""
    tab = P.table
    shift = nice_shift(tab.loc[tab["ok"], "t"])
    out: dict[tuple[str, str], list[SolverGroup]] = {}
    for (m, s), g in tab.groupby(["method", "settings"], sort=False):
        if g["backend"].nunique() < 2:
            continue
        ran = {b: set(h["problem"]) for b, h in g.groupby("backend", sort=False)}
        groups = []
        for members, probs in shared_sets(ran):
            sub = g[g["backend"].isin(members) & g["problem"].isin(probs)]
            rows = []
            for b, h in sub.groupby("backend", sort=False):
                ok = h["ok"].to_numpy(bool)
                tt = h["t"].to_numpy(float)
                rows.append(
                    SolverRow(
                        m,
                        b,
                        s,
                        len(h),
                        int(ok.sum()),
                        sgm(tt[ok], shift),
                        sgm_charged(tt, ok, limit),
                        float(np.median(tt[ok])) if ok.any() else math.nan,
                    )
                )
            rows.sort(key=lambda r: (_nan_last(r.qpb), -r.solved, _nan_last(r.sgm), r.backend))
            groups.append(SolverGroup(m, s, probs, rows, sub))
        out[(m, s)] = groups
    return out


def _nan_last(v: float) -> float:
    return v if np.isfinite(v) else math.inf


def ratio_on_shared(P: Problems, a: SolverRow, b: SolverRow) -> tuple[float, int]:
    """sgm of b's times over a's on the problems both solved (shift of the comparison), and
    how many problems that is."""
    tab = P.table
    ka = tab[
        (tab["method"] == a.method)
        & (tab["backend"] == a.backend)
        & (tab["settings"] == a.settings)
    ]
    kb = tab[
        (tab["method"] == b.method)
        & (tab["backend"] == b.backend)
        & (tab["settings"] == b.settings)
    ]
    j = (
        ka[ka["ok"]]
        .set_index("problem")["t"]
        .to_frame("a")
        .join(kb[kb["ok"]].set_index("problem")["t"].to_frame("b"), how="inner")
    )
    if not len(j):
        return math.nan, 0
    shift = nice_shift(tab.loc[tab["ok"], "t"])
    return sgm(j["b"], shift) / sgm(j["a"], shift), len(j)


def solver_blocks(
    P: Problems,
    record: FamilyRecord,
    limit: float,
    limit_text: str,
    outdir: Path,
    prefix: str,
) -> list:
    """The *Solvers* comparison of a family: per method × settings on several backends, per
    set of backends that share their problems, the ranking table and its profile."""
    ranking = solver_ranking(P, limit)
    if not ranking:
        return [Para("No method of this family ran on several backends in this run.")]
    shift = nice_shift(P.table.loc[P.table["ok"], "t"])
    out: list = []
    multi_settings = P.table["settings"].nunique() > 1
    for (m, s), groups in ranking.items():
        what = f"`{method_label(m, record.peers)}`" + (
            f", settings `{s}`" if multi_settings or s != "default" else ""
        )
        all_backends = {b for g in groups for b in (r.backend for r in g.rows)}
        for j, grp in enumerate(groups):
            rows = grp.rows
            best_qpb = min((r.qpb for r in rows if np.isfinite(r.qpb)), default=math.nan)
            body = [
                [
                    r.backend,
                    str(r.problems),
                    str(r.solved),
                    str(r.problems - r.solved),
                    fmt_time(r.sgm),
                    fmt_time(r.median),
                    f"{r.qpb / best_qpb:.3g}" if np.isfinite(r.qpb) and best_qpb > 0 else "–",
                ]
                for r in rows
            ]
            scope = (
                f"all {len(rows)} of its backends on the {len(grp.problems)} problems they share"
                if len(rows) == len(all_backends) or len(groups) == 1
                else f"the {len(rows)} backends that ran on the same {len(grp.problems)} "
                f"problems ({', '.join(grp.problems[:6])}{', …' if len(grp.problems) > 6 else ''})"
            )
            out.append(
                Table(
                    [
                        "backend",
                        "problems",
                        "solved",
                        "not solved",
                        f"sgm solve time, solved (sh {fmt_time(shift)})",
                        "median, solved",
                        "qpbenchmark sgm ×best",
                    ],
                    body,
                    f"Solvers of {what}: {scope} ({P.unit}), ranked as qpbenchmark ranks "
                    f"them — by its shifted geometric mean of solve time with shift "
                    f"{QPBENCH_SHIFT_S:g} s and every problem not solved charged {limit_text} "
                    f"(last column, ÷ the best: most problems solved first, then time). "
                    f"qpbenchmark charges the time limit to every problem a solver fails to "
                    f"solve — no success status, or a solution outside the tolerance; here a "
                    f"problem is charged when it is not `solved` (the residuals at the "
                    f"tolerance and the reference check, whatever the solver's flag). The "
                    f"sgm beside the counts runs over the problems each backend solved, "
                    f"sh = {fmt_time(shift)}, nothing charged; {P.how}. "
                    f"{VERDICT_NOTE[P.verdict]}",
                    align=["l", "r", "r", "r", "r", "r", "r"],
                )
            )
            sub = Problems(grp.table, P.unit, P.how, P.verdict)
            figs, notes = profile_figures(
                sub,
                lambda k: k[1],
                outdir,
                f"{prefix}_solvers_{_safe(m)}_{_safe(s)}" + ("" if j == 0 else f"_{j + 1}"),
                f"{record.name}: {m} on its backends, {s} settings",
                f"solve time of {what} over its backends",
                order=[r.backend for r in rows],  # qpbenchmark's ranking, as the table
            )
            out.extend(figs)
            out.extend(Para(f"{what}: {n}.") for n in notes)
    return out


def _safe(s: str) -> str:
    return "".join(c if c.isalnum() or c in "-." else "_" for c in s)[:60]


# ---------------------------------------------------------------- algorithms


def _primary_key(value: float, direction: str) -> float:
    """Sort key of a primary-metric value: to three significant digits (as the tables show
    it; differences below that are a solver's accuracy, not the answer's quality), the
    better first."""
    if not np.isfinite(value):
        return math.inf
    v = float(f"{value:.3g}")
    return -v if direction == "higher" else v


#: a metric column a family may write for methods that start from another method's answer and
#: return that start when they do not improve on it (synthesis' NLPs): false = the answer is the
#: start's, not the method's own (docs/verdicts.md)
IMPROVED = "improved"


def _own_share(col: pd.Series) -> pd.Series:
    """1 where the answer is the method's own, 0 where it returned its start (``improved``
    false); a row without the column's value (a method with no start) counts as its own."""
    v = col.map(
        lambda x: (
            np.nan
            if x is None or (isinstance(x, float) and math.isnan(x))
            else float(str(x).strip().lower() in ("true", "1", "1.0"))
        )
    )
    return v.fillna(1.0)


def algorithm_ranking(df: pd.DataFrame, record: FamilyRecord) -> pd.DataFrame:
    """Per instance × method, its best backend × settings on that instance — most repeats
    meeting the task, then most ``solved`` (a backend that did not solve the method's problem
    does not stand for it), then most answers of its own (``improved``), then the primary
    metric, then median solve time — and the methods ranked within the instance by
    ``meets_task`` (share of repeats), then the share of answers that are the method's own (a
    method that returned its start is not credited with the start's result), then the primary
    metric (its direction, to three significant digits), then median solve time. Columns:
    instance, method, backend, settings, meets, solved, own, primary, t, rank."""
    ran = df[df["status"] != "skipped"]
    prim = record.primary if record.primary in ran else ""
    direction = record.metric(prim).direction if prim else ""
    agg = {
        "meets": ("meets_task", "mean"),
        "solved": ("solved", "mean"),
        "own": ("_own", "mean"),
        "t": ("solve_time_s", "median"),
        "n": ("solve_time_s", "size"),
    }
    d = ran.assign(
        meets_task=ran["meets_task"].astype(float),
        solved=ran["solved"].astype(float),
        _own=_own_share(ran[IMPROVED]) if IMPROVED in ran else 1.0,
    )
    if prim:
        d = d.assign(_p=pd.to_numeric(d[prim], errors="coerce"))
        agg["primary"] = ("_p", "median")
    c = d.groupby(KEY, sort=False).agg(**agg).reset_index()
    if not prim:
        c["primary"] = np.nan
    c["_pick"] = [
        (-mt, -sv, -ow, _primary_key(p, direction), _nan_last(t))
        for mt, sv, ow, p, t in zip(c["meets"], c["solved"], c["own"], c["primary"], c["t"])
    ]
    c["_key"] = [
        (-mt, -(ow >= 0.5), _primary_key(p, direction), _nan_last(t))
        for mt, ow, p, t in zip(c["meets"], c["own"], c["primary"], c["t"])
    ]
    best = c.sort_values("_pick", kind="stable").groupby(["instance", "method"], sort=False).head(1)
    best = best.sort_values(["instance", "_key"], kind="stable").drop(columns="_pick")
    best["rank"] = best.groupby("instance").cumcount() + 1
    return best.drop(columns="_key").reset_index(drop=True)


def algorithm_blocks(
    df: pd.DataFrame,
    record: FamilyRecord,
    extra: dict[str, pd.DataFrame],
    outdir: Path,
    prefix: str,
) -> list:
    """The *Algorithms* comparison: the per-instance ranking table and the profile(s)."""
    rank = algorithm_ranking(df, record)
    if not len(rank):
        return []
    prim = record.metric(record.primary) if record.primary else None
    pcol = metric_column(prim) if prim else None
    head = pcol[1] if pcol else "primary metric"
    fmt = (pcol[2] or fmt_num) if pcol else fmt_num
    multi_settings = df["settings"].nunique() > 1
    body = []
    for r in rank.itertuples():
        name = method_label(r.method, record.peers) + (
            " (returned its start: not improved)" if r.own < 0.5 else ""
        )
        body.append(
            [
                r.instance,
                str(r.rank),
                f"**{name}**" if r.rank == 1 else name,
                r.backend + (f" · {r.settings}" if multi_settings else ""),
                f"{100 * r.meets:.0f} %",
                f"{100 * r.solved:.0f} %",
                fmt(r.primary) if prim else "–",
                fmt_time(r.t),
            ]
        )
    pdoc = (
        f"the family's primary quality metric `{prim.name}` ({prim.caption}, "
        f"{'higher' if prim.direction == 'higher' else 'lower'} is better)"
        if prim
        else "no primary metric (the family declares none)"
    )
    out: list = [
        Table(
            [
                "instance",
                "rank",
                "method",
                "its best backend",
                "meets task",
                "solved",
                head,
                "median solve time",
            ],
            body,
            f"Algorithms per instance: each method on its best backend × settings on that "
            f"instance (most repeats meeting the task, then most `solved`, then the primary "
            f"metric, then time), ranked by the share of repeats that meet the task, then "
            f"{pdoc} (to three significant digits), then median solve time; the best in bold "
            f"(its verdict `solved` beside, for information). A method that returned its "
            f"start's answer unimproved in most repeats (column `{IMPROVED}` false: its start "
            f"is another method's result, e.g. the least-squares design of synthesis' NLPs) is "
            f"marked so and ranked after the methods whose answer is their own. "
            f"{VERDICT_NOTE['meets_task']}",
            align=["l", "r", "l", "l", "r", "r", "r", "r"],
        )
    ]
    # the profile: methods on their best backend per instance, on meets_task and time
    P = problems(df, record, extra, "meets_task")
    keep = set(zip(rank["instance"], rank["method"], rank["backend"], rank["settings"]))
    tab = P.table
    mask = [
        (i, m, b, s) in keep
        for i, m, b, s in zip(tab["instance"], tab["method"], tab["backend"], tab["settings"])
    ]
    tab = tab[mask].assign(backend="best", settings="best")
    sub = Problems(tab, P.unit, P.how, P.verdict)
    figs, notes = profile_figures(
        sub,
        lambda k: k[0] + (" (peer)" if is_peer(k[0], record.peers) else ""),
        outdir,
        f"{prefix}_algorithms",
        f"{record.name}: methods on their best backend",
        "solve time across the methods, each on its best backend × settings per instance",
    )
    out.extend(figs)
    out.extend(Para(f"Algorithms: {n}.") for n in notes)
    return out


# ---------------------------------------------------------------- the overview's picks


@dataclass
class Pick:
    """One line of the overview: the best of a comparison and its runner-up."""

    family: str
    what: str  # the method (solvers) or the instance (algorithms)
    best: str
    verdict: str  # e.g. "solved 21/21"
    value: str  # the primary metric (algorithms) or the sgm over solved (solvers)
    time: str
    runner_up: str
    runner_verdict: str
    ratio: str  # runner-up ÷ best

    def row(self) -> list[str]:
        """The overview's table row."""
        return [
            self.family,
            self.what,
            self.best,
            self.verdict,
            self.value,
            self.time,
            self.runner_up,
            self.runner_verdict,
            self.ratio,
        ]


def solver_picks(family: str, P: Problems, limit: float) -> list[Pick]:
    """The best backend per method × settings and its runner-up (qpbenchmark's ranking), in
    the group that compares the most backends on shared problems."""
    out = []
    for (m, s), groups in solver_ranking(P, limit).items():
        grp = max(groups, key=lambda g: (len(g.rows), len(g.problems)))
        a, b = grp.rows[0], grp.rows[1]
        sub = Problems(grp.table, P.unit, P.how, P.verdict)
        ratio, n = ratio_on_shared(sub, a, b)
        if a.solved == 0:  # never crown a backend that did not solve its problem
            out.append(
                Pick(
                    family,
                    m + ("" if s == "default" else f" · {s}"),
                    f"none: no backend solved any of its {a.problems} problems",
                    "0 solved",
                    "–",
                    "–",
                    "–",
                    "–",
                    "–",
                )
            )
            continue
        out.append(
            Pick(
                family,
                m + ("" if s == "default" else f" · {s}"),
                a.backend,
                f"{a.solved}/{a.problems} solved",
                fmt_time(a.sgm),
                fmt_time(a.median),
                b.backend,
                f"{b.solved}/{b.problems} solved",
                f"×{ratio:.3g} on {n} solved by both" if np.isfinite(ratio) else "–",
            )
        )
    return out


def crownable(r, prim) -> bool:
    """May the overview name this ranking row (algorithm_ranking) the best algorithm? Only if
    it meets the task in most repeats, its answer is its own (not a start it failed to
    improve), and — where the family declares a primary metric — that metric was measured."""
    if r.meets < 0.5 or r.own < 0.5:
        return False
    return not prim or bool(np.isfinite(r.primary))


def algorithm_picks(family: str, df: pd.DataFrame, record: FamilyRecord) -> list[Pick]:
    """The best method per instance and its runner-up (meets_task, primary metric, time)."""
    rank = algorithm_ranking(df, record)
    prim = record.metric(record.primary) if record.primary else None
    fmt = (metric_column(prim)[2] or fmt_num) if prim else fmt_num
    out = []

    def verdict(r) -> str:
        own = "" if r.own >= 0.5 else ", returned its start"
        return f"meets task {100 * r.meets:.0f} %{own}"

    def val(r) -> str:
        return f"{prim.caption or prim.name} {fmt(r.primary)}" if prim else "–"

    for inst, g in rank.groupby("instance", sort=False):
        ok = [i for i in range(len(g)) if crownable(g.iloc[i], prim)]
        a = g.iloc[ok[0] if ok else 0]
        rest = [i for i in range(len(g)) if i != (ok[0] if ok else 0)]
        b = g.iloc[rest[0]] if rest else None
        if not ok:  # never crown a method that fails its verdict
            out.append(
                Pick(
                    family,
                    inst,
                    "none: no method meets the task",
                    "–",
                    "–",
                    "–",
                    f"closest: {method_label(a.method, record.peers)} · {a.backend}",
                    verdict(a) + (f"; {val(a)}" if prim else ""),
                    "–",
                )
            )
            continue

        ratio = (
            f"time ×{b.t / a.t:.3g}; {val(b)}"
            if b is not None and a.t > 0 and np.isfinite(b.t)
            else "–"
        )
        out.append(
            Pick(
                family,
                inst,
                f"{method_label(a.method, record.peers)} · {a.backend}",
                verdict(a),
                val(a),
                fmt_time(a.t),
                "–" if b is None else f"{method_label(b.method, record.peers)} · {b.backend}",
                "–" if b is None else verdict(b),
                ratio,
            )
        )
    return out
