"""What the report writes for machines beside index.md and index.html: every table as CSV
(``table-NN-<section>.csv``, numbered as in the report, linked from its caption) and
``summary.json``, the overview's numbers (per family the verdict counts, the best solver per
method and the best algorithm per instance with their runner-ups) and the table index."""

from __future__ import annotations

import csv
import json
import re
from dataclasses import asdict
from pathlib import Path

from .aggregate import Run
from .doc import Doc, Section, Table, _slug


def _plain(cell) -> str:
    """A table cell without its inline Markdown (code spans, bold, italics, links)."""
    s = str(cell)
    s = re.sub(r"\[([^\]]+)\]\([^)\s]+\)", r"\1", s)
    return re.sub(r"`([^`]*)`|\*\*([^*]+)\*\*", lambda m: m.group(1) or m.group(2) or "", s)


def _tables(doc: Doc) -> list[tuple[Table, str, str]]:
    """Every table in document order with its family ("" outside a family's section) and the
    title of the section holding it."""
    out = []

    def walk(sec: Section, family: str) -> None:
        m = re.match(r"Family `([^`]+)`", sec.title)
        family = m.group(1) if m and sec.level == 2 else family
        for b in sec.blocks:
            if isinstance(b, Table):
                out.append((b, family, sec.title))
            elif isinstance(b, Section):
                walk(b, family)

    for s in doc.sections:
        walk(s, "")
    return out


def write_tables(doc: Doc, outdir: Path) -> list[dict]:
    """Write each table as CSV (cells as the report prints them, Markdown stripped) and set
    its ``csv`` so the captions link it; returns the index for summary.json."""
    for p in outdir.glob("table-*.csv"):
        p.unlink()
    index = []
    for i, (t, family, title) in enumerate(_tables(doc), 1):
        name = f"table-{i:02d}-{(family + '-' if family else '')}{_slug(_plain(title))}"[:80]
        t.csv = name + ".csv"
        with (outdir / t.csv).open("w", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow([_plain(h) for h in t.headers])
            w.writerows([[_plain(c) for c in r] for r in t.rows])
        index.append(
            {"table": i, "file": t.csv, "family": family, "section": _plain(title),
             "caption": _plain(t.caption), "rows": len(t.rows)}
        )  # fmt: skip
    return index


def family_counts(run: Run) -> dict[str, dict]:
    """Per family: cases, case × repeat runs, and the runs judged solved, meeting the task,
    successful (both), skipped — what the overview's first table shows."""
    out = {}
    for fam, df in run.frames.items():
        ran = df[df["status"] != "skipped"]
        out[fam] = {
            "cases": int(df[["instance", "method", "backend", "settings"]].drop_duplicates().shape[0]),
            "runs": int(len(df)),
            "solved": int(ran["solved"].sum()),
            "meets_task": int(ran["meets_task"].sum()),
            "success": int(ran["success"].sum()),
            "skipped": int((df["status"] == "skipped").sum()),
            "primary": run.record(fam).primary or "",
        }  # fmt: skip
    return out


def write_summary(outdir: Path, run: Run, picks: dict, tables: list[dict]) -> Path:
    """summary.json: the run, the overview's numbers per family, the tables written."""
    m = run.meta
    fams = family_counts(run)
    for fam, (solvers, algos) in picks.items():
        fams.setdefault(fam, {})
        fams[fam]["best_solver"] = [asdict(p) for p in solvers]
        fams[fam]["best_algorithm"] = [asdict(p) for p in algos]
    data = {
        "run_id": m.get("run_id", run.dir.name),
        "status": m.get("status", ""),
        "suite": m.get("suite", ""),
        "commit": m.get("commit", ""),
        "date": m.get("date", ""),
        "command": m.get("command", ""),
        "families": fams,
        "tables": tables,
    }
    p = outdir / "summary.json"
    p.write_text(json.dumps(data, indent=1, default=str))
    return p
