"""The nightly's verdicts of one family at two commits, row by row (issue 25's closing figures).

Runs ``trajbench run --suite nightly --family F --repeat 1`` (plus any filters given after
``--``) in a clean export of each commit (``git archive``, imported from there: the export's
folder comes first on ``sys.path``), then compares the two family CSVs by row key
(instance, method, backend, settings, repeat): the counts of ``solved`` / ``meets_task`` /
``success`` (and statuses) before and after, and every row whose verdict changed, with both
messages so that each change can be traced to its cause. The commit ``WORKTREE`` stands for
this checkout as it is, uncommitted changes included.

    .venv/bin/python scripts/verdict_diff.py --family ik_tracking --base main --head WORKTREE
    .venv/bin/python scripts/verdict_diff.py --family redundancy --base main --head WORKTREE \\
        -- --instance planar3r_line,planar3r_circle      # a subset of a heavy family

Writes ``<out>/<family>_diff.md`` and ``.json``; the run folders stay under ``<out>``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
KEY = ["instance", "method", "backend", "settings", "repeat"]
VERDICTS = ["status", "solved", "meets_task", "success"]


def export(commit: str, dest: Path) -> Path:
    """A clean copy of ``commit``'s tree in ``dest`` (``WORKTREE``: this checkout itself)."""
    if commit == "WORKTREE":
        return ROOT
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryFile() as fh:
        subprocess.run(["git", "archive", commit], cwd=ROOT, stdout=fh, check=True)
        fh.seek(0)
        with tarfile.open(fileobj=fh) as tar:
            tar.extractall(dest, filter="data")
    return dest


def run(src: Path, family: str, out: Path, run_id: str, workers: int, extra: list[str]) -> Path:
    """The nightly's cases of ``family`` at repeat 1, run from the code in ``src``."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    env.pop("TRAJBENCH_TEST_BACKENDS", None)
    cmd = [
        sys.executable, "-m", "bench", "run", "--suite", "nightly", "--family", family,
        "--repeat", "1", "--workers", str(workers), "--no-rerun", "--out", str(out),
        "--run-id", run_id, *extra,
    ]  # fmt: skip
    print("+", " ".join(cmd), f"(in {src})", file=sys.stderr, flush=True)
    subprocess.run(cmd, cwd=src, env=env, check=True)
    return out / run_id / f"{family}.csv"


def _bool(s: pd.Series) -> pd.Series:
    return s.astype(str).str.lower().eq("true")


def load(csv: Path) -> pd.DataFrame:
    df = pd.read_csv(csv, dtype=str, keep_default_na=False)
    for c in ("solved", "meets_task", "success"):
        df[c] = _bool(df[c])
    return df.set_index(KEY)


def counts(df: pd.DataFrame) -> dict[str, int]:
    ran = df[df["status"] != "skipped"]
    return {
        "rows": len(df),
        "ran": len(ran),
        "solved": int(ran["solved"].sum()),
        "meets_task": int(ran["meets_task"].sum()),
        "success": int(ran["success"].sum()),
        **{f"status {k}": int(v) for k, v in df["status"].value_counts().sort_index().items()},
    }


def diff(base: pd.DataFrame, head: pd.DataFrame) -> list[dict]:
    """Rows whose status or a verdict differs, or that exist on one side only."""
    out = []
    for key in sorted(set(base.index) | set(head.index), key=str):
        b = base.loc[key] if key in base.index else None
        h = head.loc[key] if key in head.index else None
        if b is not None and h is not None and all(b[c] == h[c] for c in VERDICTS):
            continue
        out.append(
            {
                **dict(zip(KEY, key)),
                **{f"{c} before": None if b is None else b[c] for c in VERDICTS},
                **{f"{c} after": None if h is None else h[c] for c in VERDICTS},
                "message before": "" if b is None else b["message"],
                "message after": "" if h is None else h["message"],
            }
        )
    return out


def _v(d: dict, side: str) -> str:
    if d[f"status {side}"] is None:
        return "(absent)"
    flags = "".join(
        ch if d[f"{c} {side}"] else "·" for c, ch in (("solved", "S"), ("meets_task", "M"))
    )
    return f"{d[f'status {side}']} {flags}"


def report(family: str, base: str, head: str, cb: dict, ch: dict, changed: list[dict]) -> str:
    lines = [f"## `{family}`: nightly cases at repeat 1, {base} → {head}", ""]
    keys = list(dict.fromkeys([*cb, *ch]))
    lines += ["| count | " + base + " | " + head + " |", "|---|---:|---:|"]
    lines += [f"| {k} | {cb.get(k, 0)} | {ch.get(k, 0)} |" for k in keys]
    lines += ["", f"{len(changed)} rows changed (S = solved, M = meets_task):", ""]
    if changed:
        lines += ["| instance | method | backend | settings | before | after | message after |"]
        lines += ["|---|---|---|---|---|---|---|"]
        for d in changed:
            msg = d["message after"].replace("|", "\\|")[:220]
            lines.append(
                f"| {d['instance']} | {d['method']} | {d['backend']} | {d['settings']} | "
                f"{_v(d, 'before')} | {_v(d, 'after')} | {msg} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", required=True)
    ap.add_argument("--base", default="main", help="commit before (default: main)")
    ap.add_argument("--head", default="WORKTREE", help="commit after (default: this checkout)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None, help="folder of the runs and the diff")
    ap.add_argument("extra", nargs="*", help="after --: filters passed to trajbench run")
    a = ap.parse_args(argv)
    out = Path(a.out or tempfile.mkdtemp(prefix="verdict_diff_"))
    out.mkdir(parents=True, exist_ok=True)
    csvs = {}
    for label, commit in (("base", a.base), ("head", a.head)):
        src = export(commit, out / f"src_{label}")
        csvs[label] = run(src, a.family, out / "runs", f"{a.family}_{label}", a.workers, a.extra)
    base, head = load(csvs["base"]), load(csvs["head"])
    changed = diff(base, head)
    cb, ch = counts(base), counts(head)
    md = report(a.family, a.base, a.head, cb, ch, changed)
    (out / f"{a.family}_diff.md").write_text(md)
    (out / f"{a.family}_diff.json").write_text(
        json.dumps({"base": cb, "head": ch, "changed": changed}, indent=1, default=str)
    )
    print(md)
    print(f"written: {out / f'{a.family}_diff.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
