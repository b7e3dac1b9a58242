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
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from bench.registry import PROVEN_INFEASIBLE
from bench.results import FamilyRecord

from .aggregate import (
    KEY,
    QPBENCH_SHIFT_S,
    fmt_num,
    fmt_ratio,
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
#: a timing verdict (a ranking by time, a "faster" pick) needs every compared case measured in
#: at least this many repeats; a table on fewer says so and ranks by quality alone (its time
#: is shown, not ranked): one repeat is one draw of a shared machine's noise (issue 28 §5)
MIN_TIMING_REPEATS = 3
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

    table: pd.DataFrame  # columns method, backend, settings, instance, problem, ok, t, n
    unit: str
    how: str
    verdict: str  # the VERDICT_NOTE key that applies
    item: str = "problem"  # what one problem is, in words: "instance", "target"

    def items(self, n: int) -> str:
        """``"100 targets"``, ``"1 instance"``: a count of problems with its unit."""
        return f"{n} {self.item}{'s' * (n != 1)}"

    @property
    def repeats(self) -> int:
        """The fewest repeats behind a problem's time (1 when the table does not say)."""
        if "n" not in self.table or not len(self.table):
            return 1
        return int(self.table["n"].min())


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
        tab = g.agg(ok=("_ok", "mean"), t=("_t", "median"), n=("_ok", "size")).reset_index()
        tab["ok"] = tab["ok"] >= 0.5
        how = (
            f"problem = instance × {decl.problem} (from `{decl.name}.csv`), time `{decl.time}` "
            f"per {decl.problem}, median over repeats"
        )
        return Problems(tab, f"instance × {decl.problem}", how, "reached", decl.problem)
    d = ran.assign(_ok=ran[verdict].astype(float), _t=pd.to_numeric(ran["solve_time_s"]))
    g = d.groupby(KEY, sort=False)
    tab = g.agg(ok=("_ok", "mean"), t=("_t", "median"), n=("_ok", "size")).reset_index()
    tab["ok"] = tab["ok"] >= 0.5
    tab["problem"] = tab["instance"]
    how = "problem = instance, `solve_time_s` median over repeats, the verdict in most repeats"
    return Problems(tab, "instance", how, verdict, "instance")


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
    repeats: int = 1  # the fewest repeats behind one of its problems' times
    rank: int = 0  # 1 = best; tied rows share a rank (a ranking by solved count alone)


@dataclass
class SolverGroup:
    """Backends of one method × settings that ran on the same problems, ranked on them."""

    method: str
    settings: str
    problems: list[str]
    rows: list[SolverRow]
    table: pd.DataFrame  # the Problems rows of these backends on these problems
    timed: bool = True  # every backend measured in MIN_TIMING_REPEATS repeats: ranked by time

    @property
    def repeats(self) -> int:
        return min((r.repeats for r in self.rows), default=1)


def solver_ranking(P: Problems, limit: float) -> dict[tuple[str, str], list[SolverGroup]]:
    """Per (method, settings) that ran on several backends: one group per set of backends that
    share their problems (:func:`shared_sets`), each ranked as qpbenchmark ranks (its sgm with
    every unsolved problem charged ``limit``: most problems solved first, then time) when
    every backend's times come from at least :data:`MIN_TIMING_REPEATS` repeats; from fewer,
    by the problems solved alone (equal counts tie, listed by their sgm)."""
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
                        int(h["n"].min()) if "n" in h else 1,
                    )
                )
            timed = all(r.repeats >= MIN_TIMING_REPEATS for r in rows)
            if timed:
                rows.sort(key=lambda r: (_nan_last(r.qpb), -r.solved, _nan_last(r.sgm), r.backend))
                for i, r in enumerate(rows):
                    r.rank = i + 1
            else:
                rows.sort(key=lambda r: (-r.solved, _nan_last(r.sgm), r.backend))
                for i, r in enumerate(rows):
                    r.rank = rows[i - 1].rank if i and r.solved == rows[i - 1].solved else i + 1
            groups.append(SolverGroup(m, s, probs, rows, sub, timed))
        if groups:  # backends that share no problem are not compared (no group to rank)
            out[(m, s)] = groups
    return out


def rank_text(rank: int, tied: bool) -> str:
    """``"2"``, ``"2="`` (tied with another row), ``"–"`` (unranked)."""
    return "–" if rank <= 0 else f"{rank}=" if tied else str(rank)


def timing_caveat(repeats: int, short: bool = False) -> str:
    """What a table or pick built on too few repeats says of its times ("" when enough)."""
    if repeats >= MIN_TIMING_REPEATS:
        return ""
    n = f"{repeats} repeat{'s' * (repeats != 1)}"
    if short:
        return f"{n}: time not ranked"
    return f"{n} per case, fewer than the {MIN_TIMING_REPEATS} a timing verdict needs: not ranked by time"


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
            ranks = Counter(r.rank for r in rows)
            body = [
                [
                    rank_text(r.rank, ranks[r.rank] > 1),
                    r.backend,
                    str(r.problems),
                    str(r.solved),
                    str(r.problems - r.solved),
                    fmt_time(r.sgm),
                    fmt_time(r.median),
                    (
                        "best"
                        if r.qpb == best_qpb
                        else fmt_ratio(r.qpb / best_qpb)
                        if np.isfinite(r.qpb) and best_qpb > 0
                        else "–"
                    ),
                ]
                for r in rows
            ]
            n = len(grp.problems)
            scope = (
                f"all {len(rows)} of its backends on the {P.items(n)} they share"
                if len(rows) == len(all_backends) or len(groups) == 1
                else f"the {len(rows)} backends that ran on the same {P.items(n)} "
                f"({', '.join(grp.problems[:6])}{', …' if n > 6 else ''})"
            )
            how_ranked = (
                "ranked as qpbenchmark ranks them: by its shifted geometric mean (sgm) of "
                f"solve time with shift {QPBENCH_SHIFT_S:g} s and every problem not solved "
                f"charged {limit_text} (last column, against the best: most problems solved "
                "first, then time)"
                if grp.timed
                else f"ranked by the problems solved alone ({timing_caveat(grp.repeats)}; "
                "equal counts share a rank, shown n=, listed by their sgm); the last column "
                "is qpbenchmark's sgm for information"
            )
            out.append(
                Table(
                    [
                        "rank",
                        "backend",
                        f"problems ({P.item}s)",
                        "solved",
                        "not solved",
                        f"sgm of solve time over solved, shift {fmt_time(shift)}",
                        "median over solved",
                        f"qpbenchmark sgm (shift {QPBENCH_SHIFT_S:g} s, unsolved = T) vs best",
                    ],
                    body,
                    f"Solvers of {what}: {scope} (one problem = {P.unit}), {how_ranked}. "
                    f"qpbenchmark charges the time limit to every problem a solver fails to "
                    f"solve — no success status, or a solution outside the tolerance; here a "
                    f"problem is charged when it is not `solved` (the residuals at the "
                    f"tolerance and the reference check, whatever the solver's flag). The "
                    f"shifted geometric mean beside the counts, sgm = exp(mean ln(t + sh)) − sh, "
                    f"runs over the problems each backend solved with shift sh = "
                    f"{fmt_time(shift)} (of the order of the typical time), nothing charged; "
                    f"{P.how}; repeats per case: {grp.repeats}. {VERDICT_NOTE[P.verdict]}",
                    align=["r", "l", "r", "r", "r", "r", "r", "r"],
                )
            )
            sub = Problems(grp.table, P.unit, P.how, P.verdict, P.item)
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
    """Sort key of a primary-metric value when a method's backends are compared: to three
    significant digits (as the tables show it; differences below that are a solver's
    accuracy, not the answer's quality), the better first."""
    if not np.isfinite(value):
        return math.inf
    v = float(f"{value:.3g}")
    return -v if direction == "higher" else v


def _quality_key(value: float, direction: str) -> float:
    """Sort key of a primary-metric value, the better first (unmeasured last)."""
    if not np.isfinite(value):
        return math.inf
    return -float(value) if direction == "higher" else float(value)


def _tied(a: float, b: float, tol: tuple[float, float]) -> bool:
    """Are two primary-metric values equal within the family's tolerance ``(rel, abs)``
    (``|a − b| ≤ abs + rel·|a|``, ``a`` the band's best: what compare lets a metric move)?
    Without a tolerance, equal to three significant digits, as the tables print them. Two
    unmeasured values tie with each other."""
    fa, fb = np.isfinite(a), np.isfinite(b)
    if not (fa and fb):
        return not (fa or fb)
    rel, ab = tol
    if rel == 0 and ab == 0:
        return float(f"{a:.3g}") == float(f"{b:.3g}")
    return abs(a - b) <= ab + rel * abs(a)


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


def miss_reason(messages: pd.Series, meets: pd.Series) -> str:
    """Why a case misses its task, in the table (issue 28 §4): the first clause of the message
    of its first repeat that misses (a "not solved: ..." clause, which is about the other
    verdict, skipped), at most 90 characters; "" when every repeat meets the task."""
    for msg, ok in zip(messages, meets):
        if ok:
            continue
        clauses = [c.strip() for c in str(msg if isinstance(msg, str) else "").split(";")]
        clauses = [c for c in clauses if c and not c.startswith("not solved")]
        proof = [c for c in clauses if c.startswith(PROVEN_INFEASIBLE)]
        if proof:  # the suite's own proof first, whole: the method's words are secondary
            return proof[0]
        if clauses:
            c = clauses[0].removeprefix("task not met: ")
            return c if len(c) <= 90 else c[:89] + "…"
        return "the answer misses the instance's tolerance"
    return ""


def primary_tolerance(record: FamilyRecord) -> tuple[float, float]:
    """The family's tolerance of its primary metric (rel, abs) as run.json records it (the
    one compare applies; (0, 0) when none is recorded)."""
    m = record.metric(record.primary) if record.primary else None
    return tuple(m.tolerance) if m is not None and m.tolerance else (0.0, 0.0)


def algorithm_ranking(df: pd.DataFrame, record: FamilyRecord) -> pd.DataFrame:
    """Per instance × method label, its best backend × settings on that instance — most
    repeats meeting the task, then most ``solved`` (a backend that did not solve the method's
    problem does not stand for it), then most answers of its own (``improved``), then the
    primary metric, then median solve time — and the rows ranked within the instance.

    One row per method *label*, so that two variants of one method (its default and a tuned
    point) rank side by side. The ranking: by the share of repeats that meet the task, then
    answers of the method's own first (a method that returned its start is not credited with
    the start's result), then the primary metric in bands of the family's tolerance
    (:func:`_tied` with the band's best): rows of one band are tied on quality and ranked by
    median solve time when every case of the instance ran :data:`MIN_TIMING_REPEATS` repeats
    or more; with fewer they share a rank. A row none of whose repeats meets the task gets no
    rank (0). Columns: instance, method, backend, settings, meets, solved, own, primary, t,
    n (repeats), why (the reason it misses the task), band, timed, rank, tied."""
    ran = df[df["status"] != "skipped"]
    prim = record.primary if record.primary in ran else ""
    direction = record.metric(prim).direction if prim else ""
    tol = primary_tolerance(record) if prim else (0.0, 0.0)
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
    msg = d["message"] if "message" in d else pd.Series("", index=d.index)
    why = {
        k: miss_reason(msg.loc[g.index], g["meets_task"] >= 0.5)
        for k, g in d.groupby(KEY, sort=False)
    }
    c["why"] = [why.get(tuple(r)) or "" for r in c[KEY].itertuples(index=False)]
    if not prim:
        c["primary"] = np.nan
    c["_pick"] = [
        (-mt, -sv, -ow, _primary_key(p, direction), _nan_last(t))
        for mt, sv, ow, p, t in zip(c["meets"], c["solved"], c["own"], c["primary"], c["t"])
    ]
    best = c.sort_values("_pick", kind="stable").groupby(["instance", "method"], sort=False).head(1)
    best = best.drop(columns="_pick")
    out = [_rank_instance(g, direction, tol) for _, g in best.groupby("instance", sort=False)]
    if not out:
        return best.assign(band=[], timed=[], rank=[], tied=[])
    return pd.concat(out, ignore_index=True)


def _rank_instance(g: pd.DataFrame, direction: str, tol: tuple[float, float]) -> pd.DataFrame:
    """One instance's rows of :func:`algorithm_ranking`, ordered and ranked (see there)."""
    g = g.assign(
        _tier=[(-mt, -(ow >= 0.5)) for mt, ow in zip(g["meets"], g["own"])],
        _q=[_quality_key(p, direction) for p in g["primary"]],
        _t=[_nan_last(t) for t in g["t"]],
    )
    g = g.sort_values(["_tier", "_q", "_t"], kind="stable")
    bands, band, leader, tier = [], -1, None, None
    for tr, p in zip(g["_tier"], g["primary"]):
        if tr != tier or leader is None or not _tied(leader, p, tol):
            band, leader, tier = band + 1, p, tr
        bands.append(band)
    timed = bool(len(g)) and int(g["n"].min()) >= MIN_TIMING_REPEATS
    g = g.assign(band=bands, timed=timed)
    # within a band by time (a ranking by it only when timed; else the rank is shared)
    g = g.sort_values(["band", "_t", "_q"], kind="stable")
    ranked = (g["meets"] > 0).to_numpy()
    ranks, seen = [], 0
    prev_band = None
    for ok, b in zip(ranked, g["band"]):
        if not ok:
            ranks.append(0)
            continue
        seen += 1
        ranks.append(ranks[-1] if (not timed and b == prev_band and ranks and ranks[-1]) else seen)
        prev_band = b
    g = g.assign(rank=ranks)
    members = g[g["rank"] > 0].groupby("band")["rank"].transform("size")
    g["tied"] = False
    g.loc[members.index, "tied"] = members > 1
    return g.drop(columns=["_tier", "_q", "_t"])


def crownable(r, prim) -> bool:
    """May this ranking row (algorithm_ranking) be named the best algorithm — in bold in the
    Algorithms table, in the overview? Only at rank 1, meeting the task in most repeats, with
    an answer of its own (not a start it failed to improve), and — where the family declares
    a primary metric — that metric measured."""
    rank = r["rank"] if isinstance(r, pd.Series) else r.rank  # Series.rank is a method
    if rank != 1 or r.meets < 0.5 or r.own < 0.5:
        return False
    return not prim or bool(np.isfinite(r.primary))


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
                rank_text(r.rank, r.tied and not r.timed),
                f"**{name}**" if crownable(r, prim) else name,
                r.backend + (f" · {r.settings}" if multi_settings else ""),
                f"{100 * r.meets:.0f} %",
                f"{100 * r.solved:.0f} %",
                fmt(r.primary) if prim else "–",
                fmt_time(r.t),
                str(int(r.n)),
                r.why or "–",
            ]
        )
    rel, ab = primary_tolerance(record)
    pdoc = (
        f"the family's primary quality metric `{prim.name}` ({prim.caption}, "
        f"{'higher' if prim.direction == 'higher' else 'lower'} is better) in tie bands of the "
        f"family's tolerance (two values within {fmt_num(ab)}"
        + (f" + {100 * rel:g} % of the band's best" if rel else "")
        + " of the band's best are tied on quality: the tolerance compare applies to it)"
        if prim
        else "no primary metric (the family declares none)"
    )
    untimed = sorted({i for i, t in zip(rank["instance"], rank["timed"]) if not t})
    timing = (
        "methods tied on quality are ranked by median solve time (every case of the instance "
        f"ran ≥ {MIN_TIMING_REPEATS} repeats)"
        if not untimed
        else (
            f"methods tied on quality are ranked by median solve time where every case of the "
            f"instance ran ≥ {MIN_TIMING_REPEATS} repeats; on "
            + (
                "every instance of this table"
                if len(untimed) == rank["instance"].nunique()
                else ", ".join(untimed)
            )
            + " fewer ran (column repeats), so they are ranked by quality only and tied "
            "methods share a rank (shown n=) — their times are shown, not ranked"
        )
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
                "repeats",
                "why it misses the task",
            ],
            body,
            f"Algorithms per instance: each method (each label, so a method's variants rank "
            f"apart) on its best backend × settings on that instance (most repeats meeting the "
            f"task, then most `solved`, then the primary metric, then time), ranked by the share "
            f"of repeats that meet the task, then {pdoc}; {timing}. A method no repeat of which "
            f"meets the task gets no rank (–); rank 1 is in bold only when it meets the task in "
            f"most repeats with an answer of its own. Its verdict `solved` is beside, for "
            f"information; the last column gives the reason from the run's message where a "
            f"repeat misses the task. A method that returned its start's answer unimproved in "
            f"most repeats (column `{IMPROVED}` false: its start is another method's result, "
            f"e.g. the least-squares design of synthesis' NLPs) is marked so and ranked after "
            f"the methods whose answer is their own. {VERDICT_NOTE['meets_task']}",
            align=["l", "r", "l", "l", "r", "r", "r", "r", "r", "l"],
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
    sub = Problems(tab, P.unit, P.how, P.verdict, P.item)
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
    verdict: str  # e.g. "21/21 instances solved"
    value: str = "–"  # the primary metric (algorithms) or the sgm over solved (solvers)
    time: str = "–"
    runner_up: str = "–"
    runner_verdict: str = "–"
    ratio: str = "–"  # the runner-up against the best: "×40 slower", "tied on quality; ..."
    rank_one: bool = False  # the best is a row at rank 1 that meets its verdict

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
    """The best backend per method × settings and its runner-up (qpbenchmark's ranking, or
    the problems solved alone when the repeats are too few to rank by time), in the group
    that compares the most backends on shared problems."""
    out = []
    for (m, s), groups in solver_ranking(P, limit).items():
        grp = max(groups, key=lambda g: (len(g.rows), len(g.problems)))
        a, b = grp.rows[0], grp.rows[1]
        sub = Problems(grp.table, P.unit, P.how, P.verdict, P.item)
        ratio, n = ratio_on_shared(sub, a, b)
        what = m + ("" if s == "default" else f" · {s}")
        if a.solved == 0:  # never crown a backend that did not solve its problem
            out.append(
                Pick(
                    family,
                    what,
                    f"none: no backend solved any of its {P.items(a.problems)}",
                    f"0/{P.items(a.problems)} solved",
                )
            )
            continue
        tie = b.rank == a.rank
        note = timing_caveat(grp.repeats, short=True)
        rat = f"{fmt_ratio(ratio)} on the {P.items(n)} both solved" if np.isfinite(ratio) else "–"
        if tie:
            rat = f"tied on problems solved; {rat}"
        out.append(
            Pick(
                family,
                what,
                a.backend + (f" (tied with {b.backend})" if tie else ""),
                f"{a.solved}/{P.items(a.problems)} solved",
                fmt_time(a.sgm),
                fmt_time(a.median),
                b.backend,
                f"{b.solved}/{P.items(b.problems)} solved",
                rat + (f" ({note})" if note else ""),
                rank_one=True,
            )
        )
    return out


def algorithm_picks(family: str, df: pd.DataFrame, record: FamilyRecord) -> list[Pick]:
    """The best method per instance and its runner-up (meets_task, the primary metric in the
    family's tolerance bands, then time where the repeats allow a timing verdict)."""
    rank = algorithm_ranking(df, record)
    prim = record.metric(record.primary) if record.primary else None
    fmt = (metric_column(prim)[2] or fmt_num) if prim else fmt_num
    out = []

    def verdict(r) -> str:
        own = "" if r.own >= 0.5 else ", returned its start"
        why = f" ({r.why})" if r.why and r.meets < 1 else ""
        return f"meets task {100 * r.meets:.0f} %{own}{why}"

    def val(r) -> str:
        return f"{prim.caption or prim.name} {fmt(r.primary)}" if prim else "–"

    for inst, g in rank.groupby("instance", sort=False):
        rows = [g.iloc[i] for i in range(len(g))]
        a = next((r for r in rows if crownable(r, prim)), None)
        proven = [r for r in rows if r.why.startswith(PROVEN_INFEASIBLE)]
        if a is None and len(proven) == len(rows):  # "infeasible" is every method's answer
            out.append(
                Pick(
                    family,
                    inst,
                    "none: the instance is infeasible (proven by the suite: "
                    + proven[0].why.removeprefix(PROVEN_INFEASIBLE)
                    + ")",
                    f"all {len(rows)} methods answer infeasible: correct",
                )
            )
            continue
        if a is None:  # never crown a method that fails its verdict
            c = rows[0]
            out.append(
                Pick(
                    family,
                    inst,
                    "none: no method meets the task",
                    "–",
                    "–",
                    "–",
                    f"closest: {method_label(c.method, record.peers)} · {c.backend}",
                    verdict(c) + (f"; {val(c)}" if prim else ""),
                    "–",
                )
            )
            continue
        rest = [r for r in rows if r is not a]
        b = rest[0] if rest else None
        label = f"{method_label(a.method, record.peers)} · {a.backend}"
        if b is None:
            out.append(
                Pick(family, inst, label, verdict(a), val(a), fmt_time(a.t), "–", "–", "–", True)
            )
            continue
        same_band = b.band == a.band
        note = "" if a.timed else timing_caveat(int(min(a.n, b.n)), short=True)
        ratio = fmt_ratio(b.t / a.t) if a.t > 0 and np.isfinite(b.t) else "–"
        text = ("tied on quality; " if same_band else "") + ratio + f"; {val(b)}"
        if same_band and not a.timed:
            label += f" (tied with {b.method})"
        out.append(
            Pick(
                family,
                inst,
                label,
                verdict(a),
                val(a),
                fmt_time(a.t),
                f"{method_label(b.method, record.peers)} · {b.backend}",
                verdict(b),
                text + (f" ({note})" if note else ""),
                True,
            )
        )
    return out
