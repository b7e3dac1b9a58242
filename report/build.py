"""`trajbench report RUN_DIR`: a run folder -> report/index.md, report/index.html and PNG figures.

The report only reads what the harness wrote (run.json, <family>.csv, extra tables such as
ik_targets_detail.csv, series/<family>/*.npz). What it knows of a family comes from run.json's
record (metric units, directions and captions, peers, extra tables, instance parameters); a
family's own section is the ``section(ctx)`` of the report entry the *installation* registers
for the family's name (bench/registry.py ``report_entry``: problems/<family>/report.py, which
imports no solver), imported lazily here — never a module the run folder names, and nothing
else of problems/. A family the installation does not know, one without a section, or one
whose module fails to import, gets the generic quality table.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from bench.registry import report_entry

from . import figures
from .aggregate import Run, fmt_time, load_run
from .comparisons import (
    MIN_TIMING_REPEATS,
    VERDICT_NOTE,
    Pick,
    algorithm_blocks,
    algorithm_picks,
    problems,
    solver_blocks,
    solver_picks,
)
from .doc import Doc, Figure, Para, Raw, Section, Table, render_html, render_md
from .exports import family_counts, write_summary, write_tables
from .section import SectionContext
from .tables import failures, generic_quality, status_counts, summary
from .tuning import annotate_algorithms, annotate_picks, tuning_blocks

ExtraSection = tuple  # (title, markdown, [png paths])
#: the report's words and abbreviations, spelled out once at the top of the overview
GLOSSARY = (
    "**Words and abbreviations.** A *case* is an instance × method × backend × settings; a "
    "*run* is one repeat of a case; a *problem* is what a comparison counts — an instance, or "
    "one IK target where a family times each target. sgm = shifted geometric mean, "
    "exp(mean ln(t + sh)) − sh with shift sh; T = the run's time limit per run; RSS = "
    "resident set size (memory); QP = quadratic program; NLP = nonlinear program; SOCP = "
    "second-order cone program; LS = least squares; DLS = damped least squares; IK = inverse "
    "kinematics; FK = forward kinematics; KKT = the Karush–Kuhn–Tucker optimality conditions; "
    "RMS = root mean square; ×N slower / faster = a time ratio to the row compared with."
)


def _gib(b) -> str:
    try:
        return f"{float(b) / 2**30:.1f} GiB"
    except (TypeError, ValueError):
        return "–"


def header(run: Run) -> Section:
    m = run.meta
    mach = m.get("machine", {}) or {}
    commit = str(m.get("commit", "") or "unknown")
    dirty = m.get("dirty")
    limit, given = run.timeout_s
    rows = [
        [
            "run",
            (
                f"`{m.get('run_id', run.dir.name)}` ({m.get('status', 'status unknown')}; "
                f"{m.get('cases', '?')} cases, {m.get('jobs', '?')} case × repeat jobs)"
            ),
        ],
        ["date", f"{m.get('date', '–')} → finished {m.get('finished', '–')}"],
        [
            "commit",
            f"`{commit[:12]}`"
            + (
                " with uncommitted changes (dirty)"
                if dirty
                else " (clean)"
                if dirty is False
                else ""
            ),
        ],
        [
            "machine",
            (
                f"{mach.get('cpu', '–')}, {mach.get('cores', '–')} cores, "
                f"{_gib(mach.get('ram_bytes'))} RAM, {mach.get('os', '–')}, host "
                f"`{mach.get('hostname', '–')}`"
            ),
        ],
        ["Python", f"{mach.get('python', '–')} {mach.get('python_implementation', '')}".strip()],
        [
            "machine fingerprint",
            (
                f"`{mach.get('fingerprint') or 'none'}` (CPU {mach.get('cpu_id') or '–'}; kernel "
                f"{mach.get('kernel', '–')}; BLAS {mach.get('blas') or '–'}): the nightly "
                "compares timings only with runs of the same fingerprint"
            ),
        ],
        [
            "executor",
            f"{m.get('executor', '–')}, {m.get('workers', '–')} worker(s)"
            + (f", scheduler {m.get('scheduler')}" if m.get("scheduler") else ""),
        ],
        [
            "threads",
            ", ".join(f"{k}={v}" for k, v in (m.get("threads") or {}).items() if k != "note")
            or "–",
        ],
        ["suite", f"`{m.get('suite', '–')}`, seed: {m.get('seed', '–')}"],
        [
            "time limit",
            f"{fmt_time(limit)} per case × repeat"
            + ("" if given else " (the default; not on the command line)"),
        ],
        ["reproduce", f"`{m.get('command', '–')}`"],
    ]
    vers = m.get("versions") or {}
    s = Section("Run", level=2)
    s.add(
        Table(
            ["", ""],
            rows,
            "How and where this run was made (from run.json). Timings are "
            "comparable only within a run: one solver thread per worker; "
            "`--executor serial` gives the quietest numbers. Verdict: none (run metadata).",
        )
    )
    if vers:
        s.add(Para("**Versions:** " + ", ".join(f"{k} {v}" for k, v in vers.items()) + "."))
    return s


def _limit(run: Run) -> tuple[float, str]:
    """The run's time limit and how captions name it (qpbenchmark charges it to failures)."""
    limit, given = run.timeout_s
    return limit, f"the run's time limit T = {fmt_time(limit)}" + (
        "" if given else " (the default)"
    )


def overview(run: Run, picks: dict[str, tuple[list[Pick], list[Pick]]]) -> Section:
    """Per family: the best solver per method and the best algorithm per instance, each with
    its verdict and its runner-up (issue 18 §3, issue 19 §5)."""
    sec = Section("Overview", level=2)
    if not picks:
        return sec.add(Para("This run has no result rows yet."))
    sec.add(Para(GLOSSARY))
    rows_s = [p.row() for s, _ in picks.values() for p in s]
    rows_a = [p.row() for _, a in picks.values() for p in a]
    counts = [
        [fam, *(str(c[k]) for k in ("cases", "runs", "solved", "meets_task", "success",
                                    "skipped")), c["primary"] or "–"]
        for fam, c in family_counts(run).items()
    ]  # fmt: skip
    sec.add(
        Table(
            [
                "family",
                "cases",
                "runs",
                "runs solved",
                "runs meeting the task",
                "runs successful",
                "runs skipped",
                "primary metric",
            ],
            counts,
            "Per family: cases (instance × method × backend × settings), runs (case × "
            "repeat), and how many runs the suite judged `solved` (the method solved the "
            "problem it poses), `meets_task` (the answer meets the instance's tolerance) and "
            "`success` (both) — every count here counts runs; the primary quality metric each "
            "family ranks its algorithms by. Verdicts: `solved`, `meets_task`, `success`.",
            align=["l", "r", "r", "r", "r", "r", "r", "l"],
        )
    )
    if rows_s:
        sec.add(
            Table(
                [
                    "family",
                    "method",
                    "best backend",
                    "problems solved",
                    "sgm of solve time over solved",
                    "median over solved",
                    "runner-up",
                    "problems solved",
                    "runner-up against the best",
                ],
                rows_s,
                "Best solver per method (the qpbenchmark question: one method, several "
                "backends): the backend qpbenchmark's ranking puts first — most problems "
                "solved, then its shifted geometric mean (sgm) of solve time — with the "
                "problems it solved, counted in the family's problems (instances, or IK "
                "targets where the family times each target; failures counted, never charged "
                "into the time shown), the sgm and median over those, and the runner-up with "
                "its time on the problems both solved (×N slower or faster; details in each "
                "family's *Solvers* section). Where a case ran fewer than "
                f"{MIN_TIMING_REPEATS} repeats the backends are ranked by the problems solved "
                'alone and a tie is said ("tied with"); the time is then shown, not ranked. '
                'A method none of whose backends solved any problem gets no best backend ("none"). '
                + VERDICT_NOTE["solved"],
                align=["l", "l", "l", "r", "r", "r", "l", "r", "r"],
            )
        )
    if rows_a:
        sec.add(
            Table(
                [
                    "family",
                    "instance",
                    "best method · backend",
                    "its verdict",
                    "primary metric",
                    "median solve time",
                    "runner-up",
                    "its verdict",
                    "runner-up against the best",
                ],
                rows_a,
                "Best algorithm per instance (the question of the course notes: different "
                "methods, one instance): each method on its best backend, ranked by the share "
                "of repeats that meet the task, then the family's primary quality metric in "
                "bands of the family's tolerance (two methods within it are tied on quality), "
                f"then — within a band, where every case ran ≥ {MIN_TIMING_REPEATS} repeats — "
                "median solve time; the runner-up with its time (×N slower or faster) and "
                "primary metric (details in each family's *Algorithms* section). Tied methods "
                'on fewer repeats share the first place ("tied with"), their times shown, '
                "not ranked. Only a method at rank 1 that meets the task in most repeats, with "
                "an answer of its own (not a start it returned unimproved) and its primary "
                'metric measured, is named best; otherwise the row says "none" and names the '
                "closest with the reason it misses the task (from its message); on an instance "
                "the suite proves infeasible, an infeasible answer is the correct one. "
                + VERDICT_NOTE["meets_task"],
                align=["l", "l", "l", "r", "r", "r", "l", "r", "l"],
            )
        )
    return sec


def section_entry(family: str) -> tuple[Callable | None, str]:
    """(the family's ``section`` function or None, why none): the report entry that *this
    installation* registers for the family named ``family`` (bench/registry.py
    ``report_entry``), never a module a run folder names — a run folder is data, and its
    record's ``report`` field is not read. A family the installation does not know gets the
    generic table."""
    entry = report_entry(family)
    if entry is None:
        return None, "this installation has no family of that name"
    if not entry:
        return None, ""
    mod, _, attr = entry.partition(":")
    try:
        fn = getattr(importlib.import_module(mod), attr or "section")
    except Exception as e:  # noqa: BLE001 - a broken entry falls back to the generic table
        return None, f"its report entry `{entry}` does not import ({type(e).__name__}: {e})"
    return fn, ""


def family_section(run: Run, fam: str, df: pd.DataFrame, outdir: Path):
    """The family's section — Solvers, Algorithms, Runs, Quality — and its overview picks."""
    rec = run.record(fam)
    ctx = SectionContext(rec, df, run.extra, run.dir, outdir)
    sec = Section(f"Family `{fam}`", level=2)
    ran = df[df["status"] != "skipped"]
    n_cases = df[["instance", "method", "backend", "settings"]].drop_duplicates().shape[0]
    sec.add(
        Para(
            f"{len(df)} case × repeat runs over {n_cases} cases: "
            f"{df['instance'].nunique()} instance(s), methods "
            + ", ".join(
                f"`{m}`" + (" (peer)" if ctx.is_peer(m) else "")
                for m in dict.fromkeys(df["method"])
            )
            + f"; {df['backend'].nunique()} backend(s); {int(ran['solved'].sum())} solved, "
            f"{int(ran['meets_task'].sum())} meet the task, {int(ran['success'].sum())} "
            f"successful (both)."
        )
    )
    verdicts = rec.verdicts or {}
    if verdicts.get("solved") or verdicts.get("meets_task"):
        sec.add(
            Para(
                f"**Verdicts of `{fam}`.** `solved`: {verdicts.get('solved') or '–'}. "
                f"`meets_task`: {verdicts.get('meets_task') or '–'}. `success` = both."
            )
        )
    else:
        sec.add(
            Para(
                f"**Verdicts of `{fam}`.** The family does not define `solved` and "
                "`meets_task` apart yet: both equal its `success`."
            )
        )
    limit, limit_text = _limit(run)
    picks: tuple[list, list] = ([], [])
    solvers = Section("Solvers: one method on several backends", level=3)
    try:
        P = problems(df, rec, run.extra, "solved")
        solvers.add(*solver_blocks(P, rec, limit, limit_text, outdir, ctx.prefix))
        picks = (solver_picks(fam, P, limit), picks[1])
    except Exception as e:  # noqa: BLE001 - shown in the report, never hidden
        solvers.add(_broken("solver comparison", e))
    sec.add(solvers)
    algos = Section("Algorithms: methods on their best backend", level=3)
    try:
        blocks = algorithm_blocks(df, rec, run.extra, outdir, ctx.prefix)
        algos.add(*annotate_algorithms(blocks, run.meta, fam, df))  # tuned rows named
        picks = (picks[0], annotate_picks(algorithm_picks(fam, df, rec), run.meta, fam, df))
    except Exception as e:  # noqa: BLE001
        algos.add(_broken("algorithm comparison", e))
    sec.add(algos)
    tuned = tuning_blocks(ctx, run.meta, fam, df)
    if tuned:  # a tune's study folder or a run of its tuned.toml (report/tuning.py)
        sec.add(Section("Tuning: every method with the same budget", level=3).add(*tuned))
    runs = Section("Runs: verdicts and times", level=3)
    runs.add(summary(df, peers=rec.peers), status_counts(df, rec.peers), failures(df, rec.peers))
    sec.add(runs)
    qual = Section("Quality", level=3)
    # a family's own section reads its run.json record: a folder without one (made before
    # run.json described its families) gets the generic table
    fn, why = section_entry(fam) if fam in run.families else (None, "")
    if why:
        print(f"trajbench report: warning: {fam}: {why}", file=sys.stderr)
        qual.add(Para(f"The family's own section is missing: {why}; its metric columns follow."))
    try:
        qual.add(*(fn(ctx) if fn else [generic_quality(df, rec)]))
    except Exception as e:  # noqa: BLE001
        qual.add(_broken(f"{fam} quality section", e))
    sec.add(qual)
    return sec, picks


def _broken(what: str, e: Exception) -> Para:
    print(f"trajbench report: warning: {what} could not be built: {e!r}", file=sys.stderr)
    if os.environ.get("TRAJBENCH_TRACEBACK"):  # the one warning line, unless asked for more
        traceback.print_exc(file=sys.stderr)
    return Para(
        f"**The {what} could not be built** ({type(e).__name__}: {e}); the tables above "
        f"are unaffected."
    )


def build_report(
    run_dir,
    baseline=None,
    changes_md: str | None = None,
    extra_sections: list[ExtraSection] | None = None,
) -> Path:
    """Build <run_dir>/report/{index.md,index.html,*.png}; returns the index.md path.

    ``changes_md``: a Markdown "changes since baseline" section (the nightly's compare output),
    placed after the overview. ``extra_sections``: (title, markdown, [png paths]) appended at the
    end; PNGs outside the report folder are copied in.
    """
    run = load_run(run_dir)
    base = load_run(baseline) if baseline else None
    outdir = run.dir / "report"
    outdir.mkdir(parents=True, exist_ok=True)
    for p in outdir.glob("*.png"):
        if p.name != "screenshot.png":
            p.unlink()
    doc = Doc(f"trajbench report — run `{run.meta.get('run_id', run.dir.name)}`")
    fam_secs, picks = [], {}
    figures.STATS.clear()
    order = {f: i for i, f in enumerate(run.families)}
    for fam, df in sorted(run.frames.items(), key=lambda kv: (order.get(kv[0], 99), kv[0])):
        sec, p = family_section(run, fam, df, outdir)
        fam_secs.append(sec)
        picks[fam] = p
    doc.sections.append(header(run))
    doc.sections.append(overview(run, picks))
    if changes_md or base is not None:
        ch = Section("Changes since baseline", level=2)
        if base is not None:
            ch.add(
                Para(
                    f"Baseline: `{base.meta.get('run_id', base.dir.name)}` "
                    f"(commit `{str(base.meta.get('commit', '?'))[:12]}`, "
                    f"{base.meta.get('date', '?')})."
                )
            )
        ch.add(Raw(changes_md) if changes_md else _baseline_summary(run, base))
        doc.sections.append(ch)
    doc.sections.extend(fam_secs)
    for title, md, pngs in extra_sections or []:
        sec = Section(title, level=2)
        if md:
            sec.add(Raw(md))
        for p in pngs or []:
            p = Path(p)
            if p.parent.resolve() != outdir.resolve():
                dst = outdir / p.name
                dst.write_bytes(p.read_bytes())
            sec.add(Figure(p.name, p.stem.replace("_", " ") + ". Verdict: as the section says."))
        doc.sections.append(sec)
    # what every figure of this report holds (curves, legend entries): tests read it back
    (outdir / "figures.json").write_text(json.dumps(dict(sorted(figures.STATS.items())), indent=1))
    tables = write_tables(doc, outdir)  # CSVs beside the figures, linked from the captions
    write_summary(outdir, run, picks, tables)
    md_path = outdir / "index.md"
    md_path.write_text(render_md(doc))
    (outdir / "index.html").write_text(render_html(doc))
    return md_path


def _baseline_summary(run: Run, base: Run):
    """Without the nightly's compare output: success and median solve time, case by case."""
    keys = ["family", "instance", "method", "backend", "settings"]
    rows = []
    for fam, df in run.frames.items():
        if fam not in base.frames:
            continue
        a = (
            base.frames[fam]
            .groupby(keys)
            .agg(s0=("success", "mean"), t0=("solve_time_s", "median"))
        )
        b = df.groupby(keys).agg(s1=("success", "mean"), t1=("solve_time_s", "median"))
        j = a.join(b, how="outer")
        for k, r in j.iterrows():
            ratio = r.t1 / r.t0 if r.t0 and np.isfinite(r.t0) and np.isfinite(r.t1) else np.nan
            if r.s0 != r.s1 or (np.isfinite(ratio) and (ratio > 1.1 or ratio < 1 / 1.1)):
                rows.append(
                    [
                        fam,
                        k[1],
                        k[2],
                        k[3],
                        k[4],
                        "–" if pd.isna(r.s0) else f"{100 * r.s0:.0f} %",
                        "–" if pd.isna(r.s1) else f"{100 * r.s1:.0f} %",
                        fmt_time(r.t0),
                        fmt_time(r.t1),
                        f"{ratio:.2f}" if np.isfinite(ratio) else "–",
                    ]
                )
    if not rows:
        return Para("No case changed success or its median solve time by more than 10 %.")
    return Table(
        [
            "family",
            "instance",
            "method",
            "backend",
            "settings",
            "success before",
            "after",
            "median before",
            "after",
            "ratio",
        ],
        rows[:200],
        "Cases whose success share changed or whose median solve time moved by more "
        "than a factor 1.1 against the baseline (no significance test here; "
        "`trajbench compare` applies one). Verdict: `success`.",
    )


def cmd_report(args) -> int:
    t0 = time.perf_counter()
    md = build_report(args.run_dir, getattr(args, "baseline", None))
    print(
        f"report: {md} and {md.with_suffix('.html')} "
        f"({len(list(md.parent.glob('*.png')))} figures, {time.perf_counter() - t0:.1f} s)"
    )
    return 0
