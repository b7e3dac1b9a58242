"""Reading a built report back: do its tables say what their captions say (issue 28 §3–4)?

:func:`check_markdown` takes ``report/index.md`` and returns one line per contradiction it
finds (none: an empty list). It knows nothing of how the tables were made — it reads the
Markdown a reader reads:

- **crowns**: a row in bold, or at rank 1, meets its task (a "meets task" cell of at least
  50 % for bold, above 0 % for rank 1); the overview's best algorithm meets the task in most
  repeats;
- **shares**: an unsigned percentage in a column of shares ("meets task", "solved", "share
  of …", "targets reached") or written "meets task N %" lies in [0, 100] unless the caption
  explains a share above 100 % (signed values, "+23.5 %", are gains, not shares);
- **counts**: "a/b" and "a of b" have a ≤ b and name their unit (runs, cases, problems,
  targets, instances, …) in the cell or the column heading;
- **ratios**: a time ratio written with "×" reads "slower" or "faster";
- **shifts and abbreviations**: no heading uses the bare "sh"; "sgm" and "RSS" are spelled
  out at or before their first use;
- **scope**: a *Solvers* caption's "on the N <unit> they share" matches every row's problem
  count.

``python -m report.consistency RUN_DIR`` prints the findings (exit 1 when there are any).
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

#: the units a count may name
UNITS = (
    "run",
    "case",
    "problem",
    "target",
    "instance",
    "point",
    "sample",
    "step",
    "repeat",
    "method",
    "backend",
    "pose",
)
#: column headings whose unsigned percentages are shares (of repeats, targets, a gap)
SHARE_HEADINGS = ("meets task", "solved", "share", "reached", "rate")
#: abbreviations and what spells them out (at or before their first use in the document)
ABBREVIATIONS = {"sgm": "shifted geometric mean", "RSS": "resident set size"}

_COUNT = re.compile(r"(?<![\d.\w])(\d+)\s*(?:/|\bof\b)\s*(\d+)(?![\d.])")
_SHARE = re.compile(r"(?<![+\-−\d.])(\d+(?:\.\d+)?) %")
_RATIO = re.compile(r"×\s*\d|\d\s*×(?!\s*\w)")


@dataclass
class MdTable:
    number: int
    header: list[str]
    rows: list[list[str]]
    caption: str
    heading: str


def _cells(line: str) -> list[str]:
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]


def tables(md: str) -> list[MdTable]:
    """Every pipe table of a report with its caption (the ``*Table N. …*`` line after it)."""
    out, heading = [], ""
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("#"):
            heading = lines[i]
        if lines[i].startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|-"):
            hdr, rows, j = _cells(lines[i]), [], i + 2
            while j < len(lines) and lines[j].startswith("|"):
                rows.append(_cells(lines[j]))
                j += 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            m = re.match(r"^\*Table (\d+)\. (.*)\*$", lines[j]) if j < len(lines) else None
            out.append(
                MdTable(int(m.group(1)) if m else 0, hdr, rows, m.group(2) if m else "", heading)
            )
            i = j
            continue
        i += 1
    return out


def _col(t: MdTable, *names: str) -> int | None:
    for k, h in enumerate(t.header):
        if h in names:
            return k
    return None


def _pct(cell: str) -> float | None:
    m = re.search(r"(\d+(?:\.\d+)?) %", cell)
    return float(m.group(1)) if m else None


def _where(t: MdTable, row: list[str] | None = None) -> str:
    return f"Table {t.number}" + (f", row {' | '.join(row[:3])}" if row else "")


def check_table(t: MdTable) -> list[str]:
    """The contradictions of one table (see the module docstring)."""
    out: list[str] = []
    if t.header == ["", ""]:  # the run's metadata: free text
        return out
    rank, meets = _col(t, "rank"), _col(t, "meets task")
    for row in t.rows:
        bold = any("**" in c for c in row)
        m = _pct(row[meets]) if meets is not None and meets < len(row) else None
        if bold and m is not None and m < 50:
            out.append(f"{_where(t, row)}: in bold but meets the task in {m:g} % of repeats")
        if rank is not None and m is not None and row[rank].rstrip("=") == "1" and m <= 0:
            out.append(f"{_where(t, row)}: rank 1 with 0 % meets task")
        if bold and rank is not None and row[rank].rstrip("=") != "1":
            out.append(f"{_where(t, row)}: in bold at rank {row[rank]}")
    best, verdict = _col(t, "best method · backend"), _col(t, "its verdict")
    if best is not None and verdict is not None:
        for row in t.rows:
            if not row[best].startswith("none"):
                m = _pct(row[verdict])
                if m is None or m < 50:
                    out.append(f"{_where(t, row)}: named best without meeting the task")
    explained = "above 100 %" in t.caption
    for row in t.rows:
        for h, c in zip(t.header, row):
            shares = (
                _SHARE.findall(c)
                if any(w in h for w in SHARE_HEADINGS)
                else re.findall(r"meets task (\d+(?:\.\d+)?) %", c)
            )
            for s in shares:
                if float(s) > 100 + 1e-9 and not explained:
                    out.append(f"{_where(t, row)}: {h} {s} % is a share above 100 % unexplained")
            for a, b in _COUNT.findall(c):
                if int(a) > int(b):
                    out.append(f"{_where(t, row)}: {h} {c!r} counts more than its total")
                words = f"{h} {c}".lower()
                if not any(u in words for u in UNITS):
                    out.append(f"{_where(t, row)}: {h} {c!r} names no unit")
            if _RATIO.search(c) and not re.search(r"slower|faster|as fast", c):
                out.append(f"{_where(t, row)}: {h} {c!r} is a ratio that reads no way")
    for h in t.header:
        if re.search(r"\bsh\b", h):
            out.append(f"{_where(t)}: heading {h!r} abbreviates the shift (write 'shift')")
    m = re.search(r"on the (\d+) (\w+) they share", t.caption)
    probs = _col(t, *(h for h in t.header if h.startswith("problems")))
    if m and probs is not None:
        for row in t.rows:
            if row[probs] != m.group(1):
                out.append(
                    f"{_where(t, row)}: {row[probs]} problems, the caption says {m.group(1)}"
                )
    return out


def check_markdown(md: str) -> list[str]:
    """Every contradiction between a report's tables, captions and abbreviations."""
    out = [p for t in tables(md) for p in check_table(t)]
    for abbr, full in ABBREVIATIONS.items():
        first = re.search(rf"\b{abbr}\b", md)
        spelled = md.find(full)
        if first and (spelled < 0 or spelled > first.start() + 200):
            out.append(f"'{abbr}' is used before it is spelled out ('{full}')")
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m report.consistency RUN_DIR", file=sys.stderr)
        return 2
    p = Path(argv[0])
    md = p / "report" / "index.md" if p.is_dir() else p
    found = check_markdown(md.read_text())
    for line in found:
        print(line)
    print(f"{len(found)} contradiction(s) in {md}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
