"""``trajbench nightly``: run the nightly suite, compare with the last nightly here, confirm
what looks slower, record the history, report — a job a team can leave in cron.

1. The baseline is ``--baseline RUN_DIR`` or the latest earlier complete nightly under
   ``--out`` of the same selection on the same machine fingerprint (bench/gate/history.py): a smoke
   run (``--family``/``--repeat``/... given) only ever compares with smoke runs of the same
   selection, and a full nightly never with a smoke run.
2. The suite runs through the same code path as ``trajbench run`` (:func:`bench.run.start_run`).
3. ``bench.gate.compare`` compares the two, each case's noise taken from the history store, and its
   base time the median of its last :data:`bench.gate.history.LEVEL_RUNS` nightlies up to the
   baseline (drift-corrected) once the store holds the three earlier nightlies that also give
   the case its own noise: one slow or fast baseline
   night no longer decides a case. A case's window starts again at the last nightly that
   flagged its timing, so a slowdown is reported once.
4. **Groups first**: the comparison fits the effects of whole groups of cases (a backend, a
   method, a family, a backend × family, an instance; bench/gate/groups.py) before it
   judges cases one by one, each group's noise also taken from its own history
   (``group_noise_for``); a group found slower is one regression with its cases listed.
5. **Confirmation** (bench/gate/confirm.py): what the first pass flagged — slower cases,
   slower groups, worse clock-dependent counts — is re-run in fresh worker processes
   interleaved with control cases, and stands only when the re-run confirms it; the rest is
   "not confirmed".
6. **Steps**: a slowdown too small for one night that has persisted over two nightlies is
   reported once, when its step is established (bench/gate/noise.py ``established_steps``),
   for a case and for a whole group (``group_steps_for``).
7. The run's rows are appended to the history store; ``changes.md``, ``compare.json``, trend
   plots with the steps marked and the report are written; ``--keep N`` prunes the recordings
   and series of older nightly folders (never the history).

Output: one summary line on stdout (the verdict, counts and where the report is), everything
else on stderr. Exit code: 0 no regression (or no baseline yet), 1 regression, 2 bad input or
unwritable output.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..registry import InputError
from ..run import RunOptions, start_run, summary_lines
from ..suites import Filters
from . import noise
from .confirm import (
    CONFIRM_ALPHA,
    CONFIRM_BUDGET_S,
    CONFIRM_REPEATS,
    Confirmation,
    apply_confirmation,
    confirm,
)

TREND_RUNS = 10  # earlier runs shown in the trend plots (plus this one)


def log(*parts) -> None:
    print(*parts, file=sys.stderr, flush=True)


def add_arguments(n, add_filters) -> None:
    """The ``nightly`` subcommand's options (``add_filters``: the CLI's selection filters)."""
    import argparse

    n.add_argument("--out", default="results", help="parent folder of the nightly runs")
    n.add_argument("--baseline", help="run folder to compare with (default: latest nightly)")
    n.add_argument("--executor", default="process", choices=["serial", "process", "dask"])
    n.add_argument("--workers", type=int, help="worker processes (default: the core count)")
    n.add_argument("--scheduler", help="Dask scheduler tcp://HOST:PORT or tls://HOST:PORT")
    n.add_argument("--suite", default=None, help=argparse.SUPPRESS)
    n.add_argument("--run-id", help=argparse.SUPPRESS)
    n.add_argument("--resume", action="store_true", help="complete an interrupted nightly run")
    n.add_argument("--no-rerun", action="store_true", help="do not write .rrd recordings")
    n.add_argument(
        "--keep",
        type=int,
        help="keep recordings and series of the newest N nightly folders only (history "
        "rows are never pruned)",
    )
    n.add_argument(
        "--confirm-budget",
        type=float,
        default=CONFIRM_BUDGET_S,
        help=f"seconds for re-running the cases flagged slower (default {CONFIRM_BUDGET_S:g}; "
        "0: no confirmation, nothing flagged for timing stands)",
    )
    n.add_argument(
        "--confirm-repeats",
        type=int,
        default=CONFIRM_REPEATS,
        help=f"repeats of each re-run case (default {CONFIRM_REPEATS})",
    )
    add_filters(n)


def _selection(a) -> Filters:
    return Filters.from_args(a)  # specs split outside their parentheses, sweeps expanded


def _resume_id(out: str, run_id: str | None, suite: str, here: dict) -> str:
    from .history import nightly_runs

    if run_id:
        return run_id
    runs = [
        r
        for r in nightly_runs(out, suite, here, status=None)
        if r.status in ("running", "interrupted")
    ]
    if not runs:
        raise InputError(f"--resume: no interrupted nightly run under '{out}' on this machine")
    return runs[-1].dir.name


def add_steps(cmp, steps: list) -> list:
    """Established steps not reported before become changes (slower: a regression); a step
    of a case already flagged tonight, or of a group whose change tonight is already listed,
    is not added twice."""
    from .compare import Change

    flagged = {c.key for c in cmp.changes if c.kind in ("timing", "group")}
    added = []
    for st in steps:
        if st.reported_before or st.key in flagged:
            continue
        up = st.step.factor > 1
        g = st.group
        what = (
            f"persistent {'slowdown' if up else 'speed-up'} of {g.factor} {g.label} "
            f"({len(g.cases)} cases)"
            if g is not None
            else f"persistent {'slowdown' if up else 'speed-up'} ({st.figure} time)"
        )
        c = Change(
            "step",
            "regression" if up else "improvement",
            st.key,
            what,
            "",
            f"× {st.step.factor:.2f}",
            f"a step of × {st.step.factor:.2f} since run {st.run_id} (commit "
            f"{st.commit[:12]}), over {st.step.n_after} nightlies against the level of the "
            f"{st.step.n_before} before (z {st.step.z:.1f}, BH-adjusted p {st.step.p_adj:.2g})",
            cases=[list(k) for k in g.cases] if g is not None else [],
        )
        cmp.changes.append(c)
        added.append(c)
    return added


# ---------------------------------------------------------------- the nightly


@dataclass
class NightlyOptions:
    """What a nightly runs (``run``: suite, filters, executor, output) and how it judges it."""

    run: RunOptions = field(default_factory=RunOptions)
    baseline: str | None = None  # a run folder; None: the latest earlier nightly here
    keep: int | None = None  # keep recordings and series of the newest N nightly folders
    confirm_budget: float = CONFIRM_BUDGET_S
    confirm_repeats: int = CONFIRM_REPEATS

    @classmethod
    def from_args(cls, a) -> NightlyOptions:
        """From parsed ``nightly`` arguments (argparse attribute names)."""
        return cls(
            run=RunOptions.from_args(a, _selection(a)),
            baseline=a.baseline,
            keep=a.keep,
            confirm_budget=a.confirm_budget,
            confirm_repeats=a.confirm_repeats,
        )


@dataclass
class NightlyResult:
    """A finished nightly: its folder, baseline, comparison (None without a baseline), the
    confirmation pass and the one-line summary."""

    run_dir: Path
    baseline: Path | None
    regression: bool
    summary: str
    comparison: object | None = None  # bench.gate.compare.Comparison
    confirmation: Confirmation | None = None

    @property
    def exit_code(self) -> int:
        return 1 if self.regression else 0

    @property
    def line(self) -> str:
        """The line cron mails: run id, verdict and counts, where the report is."""
        return (
            f"trajbench nightly {self.run_dir.name}: {self.summary}; report "
            f"{self.run_dir / 'report' / 'index.html'}"
        )


def cmd_nightly(a, argv: list[str]) -> int:
    """The ``nightly`` subcommand: :func:`run_nightly`, then its one line on stdout."""
    res = run_nightly(NightlyOptions.from_args(a), argv)
    print(res.line)
    sys.stdout.flush()
    return res.exit_code


def run_nightly(o: NightlyOptions, argv: list[str]) -> NightlyResult:
    """Run one nightly (module docstring); InputError on bad input before anything runs."""
    from ..metadata import describe_machine, machine
    from ..results import OutputError, write_json
    from ..suites import load_suite
    from .compare import compare_runs, load_run
    from .history import (
        append_history,
        folder_bytes,
        group_noise_for,
        group_steps_for,
        latest_before,
        levels_for,
        nightly_runs,
        noise_for,
        prune,
        read_history,
        steps_for,
        trend_frame,
        trend_plots,
    )

    ro = o.run
    if o.keep is not None and o.keep < 1:
        raise InputError(f"--keep must be a positive integer, got {o.keep}")
    if o.confirm_budget < 0 or not math.isfinite(o.confirm_budget):
        raise InputError(f"--confirm-budget must be seconds >= 0, got {o.confirm_budget}")
    if o.confirm_repeats < 3:
        raise InputError(f"--confirm-repeats must be at least 3, got {o.confirm_repeats}")
    here = machine()
    filters = ro.filters
    suite = load_suite(ro.suite or "nightly").name  # history matches run.json "suite"
    if ro.resume:
        run_id = _resume_id(ro.out, ro.run_id, suite, here)
    else:
        run_id = ro.run_id or "nightly-" + _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = Path(ro.out) / run_id
    selection = {k: v for k, v in filters.__dict__.items() if v is not None}
    if ro.resume and (run_dir / "run.json").is_file():
        given = json.loads(json.dumps(selection))  # tuples as JSON lists, as recorded
        selection = json.loads((run_dir / "run.json").read_text()).get("selection", {})
        if given and given != selection:
            raise InputError(
                f"--resume completes nightly {run_id} with its own selection "
                f"{json.dumps(selection) if selection else '(the whole suite)'}, not "
                f"{json.dumps(given)}: drop the filters, or start a new nightly"
            )
    if o.baseline:
        load_run(o.baseline)  # bad input exits 2 before anything runs
        baseline = Path(o.baseline)
    else:
        date = None
        if ro.resume and (run_dir / "run.json").is_file():
            date = json.loads((run_dir / "run.json").read_text()).get("date")
        earlier = nightly_runs(ro.out, suite, here, selection=selection)
        b = latest_before(earlier, run_dir, date)
        baseline = b.dir if b else None
    smoke = bool(selection)
    log(
        f"nightly {run_id}{' (smoke run: ' + json.dumps(selection) + ')' if smoke else ''}: "
        "baseline "
        + (str(baseline) if baseline else "none (first nightly of this selection on this machine)")
    )
    opts = replace(
        ro,
        filters=Filters() if ro.resume else filters,
        suite=None if ro.resume else (ro.suite or "nightly"),
        run_id=run_id,
    )
    start_run(opts, argv)
    for line in summary_lines(run_dir):
        log(line)

    new = load_run(run_dir)
    regression = False
    conf = Confirmation(o.confirm_budget, o.confirm_repeats)
    cmp = None
    step_changes: list = []
    if baseline is not None:
        base = load_run(baseline)
        hist = noise_for(ro.out, base, new)
        levels = levels_for(ro.out, base, new)
        m = max((lv[1] for v in levels.values() for lv in v.values()), default=1)
        gnoise = group_noise_for(ro.out, new, base_runs=m)
        cmp = compare_runs(base, new, hist, fdr=noise.SCREEN_FDR, levels=levels, group_noise=gnoise)
        conf = confirm(cmp, run_dir, run_id, o.confirm_budget, o.confirm_repeats)
        apply_confirmation(cmp, conf)
        steps = steps_for(ro.out, new) + group_steps_for(ro.out, new)
        step_changes = add_steps(cmp, steps)
        regression = cmp.regression
        if conf.flagged or conf.groups_flagged:
            cmp.notes.append(
                f"confirmation: {len(conf.flagged)} cases and {len(conf.groups_flagged)} "
                f"groups flagged slower, re-run with {len(conf.controls)} controls in "
                f"{conf.processes} fresh worker processes in {conf.elapsed_s:.0f} s (budget "
                f"{conf.budget_s:g} s): {len(conf.confirmed)} cases and "
                f"{len(conf.groups_confirmed)} groups confirmed, {len(conf.not_confirmed)} "
                f"cases and {len(conf.groups_not_confirmed)} groups not confirmed"
            )
        if conf.counts_flagged:
            cmp.notes.append(
                f"confirmation of clock-dependent counts: {len(conf.counts_flagged)} worse, "
                f"their cases re-run: {len(conf.counts_confirmed)} confirmed, "
                f"{len(conf.counts_not_confirmed)} not confirmed (Fisher exact test against the "
                f"base again, Benjamini–Hochberg at {CONFIRM_ALPHA:g})"
            )
        cmp.notes.append(
            f"history: {len(hist)} cases and {len(gnoise)} groups with a noise estimate from "
            "earlier nightlies; "
            f"{len(steps)} steps established at the end of their series, "
            f"{len(step_changes)} reported now (a step is reported once)"
        )
        changes_md = cmp.to_markdown(heading="###")
        try:
            (run_dir / "changes.md").write_text(changes_md + "\n")
        except OSError as e:
            raise OutputError(f"cannot write '{run_dir / 'changes.md'}': {e.strerror}") from None
        write_json(run_dir / "compare.json", cmp.to_dict())
        log(changes_md)
    else:
        changes_md = (
            "No baseline: this is the first complete nightly of this selection on this machine "
            f"under `{ro.out}` (or give `--baseline RUN_DIR`)."
        )
        log(changes_md)
    flags = {}
    if cmp is not None:
        for c in cmp.changes:  # a group's cases carry its flag (its confirmed regression
            if c.kind == "group" and c.severity == "regression":  # starts their window)
                for k in c.cases:
                    flags[tuple(k)] = ("group regression", math.nan)
            elif c.kind == "step" and c.cases:
                for k in c.cases:
                    flags[tuple(k)] = ("step", math.nan)
        for c in cmp.changes:
            if c.kind == "timing":
                flags[c.key] = (c.severity, cmp.timing[c.key][1].ratio)
            elif c.kind == "step" and not c.cases:
                flags[c.key] = ("step", math.nan)
    hist_file = append_history(ro.out, new, flags)

    # trends from the history store (one query), with the steps marked
    df = read_history(ro.out, suite=suite, fingerprint=here.get("fingerprint"))
    if not df.empty:
        df = df[df["selection"] == json.dumps(selection, sort_keys=True)]
        runs = list(dict.fromkeys(df["run_id"]))[-(TREND_RUNS + 1) :]
        df = df[df["run_id"].isin(runs)]
    all_steps = steps_for(ro.out, new) if baseline is not None else []
    pngs = trend_plots(trend_frame(df), run_dir / "trends", all_steps)
    meta = json.loads((run_dir / "run.json").read_text())
    sections = [
        ("Trends", _trend_md(df, all_steps, new), [str(p) for p in pngs]),
        ("Machine and timing", _machine_md(meta, describe_machine), []),
    ]
    size_before = folder_bytes(run_dir)
    pruned = prune(ro.out, suite, o.keep, current=run_dir) if o.keep else []
    meta["nightly"] = {
        "baseline": str(baseline) if baseline else "",
        "smoke": smoke,
        "selection": selection,
        "regression": regression,
        "summary": cmp.summary() if cmp is not None else "no baseline",
        "confirmation": conf.record(),
        "steps_reported": [" · ".join(c.key) + f" {c.new}" for c in step_changes],
        "history": str(hist_file),
        "trend_runs": list(dict.fromkeys(df["run_id"])) if not df.empty else [],
        "keep": o.keep,
        "pruned": [str(p) for p in pruned],
        "folder_mb": round(size_before / 2**20, 2),
    }
    write_json(run_dir / "run.json", meta)
    _report(run_dir, baseline, changes_md, sections)
    summary = cmp.summary() if cmp is not None else "no baseline yet (first nightly)"
    return NightlyResult(run_dir, baseline, regression, summary, cmp, conf)


def _trend_md(df, steps: list, new) -> str:
    n_runs = len(set(df["run_id"])) if not df.empty else 0
    lines = [
        f"Median solve time (median over each method × backend's cases of their median, `ok` "
        f"repeats, wall time per call) and success rate over the last {n_runs} nightly runs "
        "on this machine, from the history store; a dotted line marks an established step of "
        "one of its cases (commit beside)."
    ]
    if steps:
        lines += [
            "",
            "Steps established in each case's timing series (change points with ruptures' "
            "PELT, then a test of their size against the case's noise):",
            "",
            "| family | instance | method | backend | settings | step | since run | commit |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for st in steps:
            lines.append(
                "| " + " | ".join(st.key) + f" | × {st.step.factor:.2f} | {st.run_id} | "
                f"`{st.commit[:12]}` |"
            )
    if not df.empty:
        undirected = {f: set(t) for f, t in new.trials.items()}  # judged by compare's test
        qs = quality_steps(
            df,
            new.tolerances,
            {
                f: {m: d for m, d in ds.items() if m not in undirected.get(f, ())}
                for f, ds in new.directions.items()
            },
        )
        if qs:
            lines += [
                "",
                "Quality steps (a directed metric's median moved beyond its tolerance from one "
                "nightly to the next):",
                "",
                "| family | instance | method | backend | settings | metric | run | commit | "
                "before | after |",
                "|---|---|---|---|---|---|---|---|---|---|",
            ]
            for q in qs[:50]:
                lines.append(
                    "| " + " | ".join(q["key"]) + f" | {q['metric']} | {q['run_id']} | "
                    f"`{str(q['commit'])[:12]}` | {q['before']:.4g} | {q['after']:.4g} |"
                )
    return "\n".join(lines)


def quality_steps(df, tolerances: dict, directions: dict, last: int = 10) -> list[dict]:
    """Where a directed metric's median moved beyond its tolerance from one nightly to the
    next, within the last ``last`` runs: [{key, metric, run_id, commit, before, after}]."""
    from .compare import tolerance

    KEY = ("family", "instance", "method", "backend", "settings")
    runs = list(dict.fromkeys(df["run_id"]))[-last:]
    sub = df[df["run_id"].isin(runs)]
    out = []
    for k, g in sub.groupby(list(KEY), sort=False):
        dirs = directions.get(k[0], {})
        prev = None
        for _, row in g.iterrows():
            mets = dict(row["metrics"]) if row["metrics"] is not None else {}
            if prev is not None:
                for m in dirs:
                    a, b = prev[1].get(m, math.nan), mets.get(m, math.nan)
                    if not (math.isfinite(a) and math.isfinite(b)):
                        continue
                    tol = tolerances.get(k[0], {}).get(m) or tolerance(m)
                    if abs(b - a) > tol.abs + tol.rel * abs(a):
                        out.append(
                            {
                                "key": k,
                                "metric": m,
                                "run_id": row["run_id"],
                                "commit": row["commit"],
                                "before": a,
                                "after": b,
                            }
                        )
            prev = (row["run_id"], mets)
    return out


def _machine_md(meta: dict, describe) -> str:
    t = meta.get("timing", {}) or {}
    return "\n".join(
        [
            f"- machine: {describe(meta.get('machine', {}) or {})}",
            "- the baseline is the latest earlier nightly of the same selection with the same "
            "fingerprint (CPU model, id and count, memory, kernel, Python, BLAS, host)",
            f"- `solve_time_s`: {t.get('solve_time_s', 'wall time per call')}",
            f"- `solve_cpu_s`: {t.get('solve_cpu_s', '–')}",
            f"- `solve_proc_cpu_s`: {t.get('solve_proc_cpu_s', '–')}; the nightly's timing gate "
            "uses it (or `solve_cpu_s` when a run lacks it) where the solve keeps the CPU busy, "
            "else the wall time",
            f"- `peak_rss_mb`: {t.get('peak_rss_mb', '–')}",
        ]
    )


def _report(run_dir: Path, baseline, changes_md: str, sections: list) -> None:
    """The report with the changes and trend sections; a plain index.md if the builder fails."""
    try:
        from report.build import build_report
    except ImportError as e:
        err = f"report builder not available ({e})"
    else:
        try:
            build_report(run_dir, baseline=baseline, changes_md=changes_md, extra_sections=sections)
            return
        except InputError:
            raise
        except Exception as e:  # noqa: BLE001 - the comparison stands even if a figure fails
            err = f"report builder failed: {type(e).__name__}: {' '.join(str(e).split())[:200]}"
    log(f"trajbench: warning: {err}; wrote a plain report/index.md")
    rep = run_dir / "report"
    rep.mkdir(exist_ok=True)
    parts = [
        f"# trajbench nightly — run `{run_dir.name}`",
        "",
        "## Changes since baseline",
        "",
        changes_md,
        "",
    ]
    for title, md, pngs in sections:
        parts += [f"## {title}", "", md, ""]
        for p in pngs:
            parts.append(f"![{Path(p).stem}](../trends/{Path(p).name})")
        parts.append("")
    (rep / "index.md").write_text("\n".join(parts))
