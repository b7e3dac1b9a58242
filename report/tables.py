"""Generic per-family tables: solve-time summary (sgm), status counts, failures, per-case medians."""

from __future__ import annotations

import numpy as np
import pandas as pd

from bench.registry import Metric
from bench.results import FamilyRecord

from .aggregate import KEY, SOLVER, fmt_num, fmt_time, method_label, nice_shift, sgm
from .doc import Table

STATUS_ORDER = ("ok", "failed", "infeasible", "timeout", "crash", "error", "skipped")
MAX_FAILURE_ROWS = 25


def summary(
    df: pd.DataFrame,
    col: str = "solve_time_s",
    what: str = "solve time",
    peers: frozenset[str] = frozenset(),
) -> Table:
    """Every method × backend × settings: its runs, the three verdicts' counts, and the
    shifted geometric mean of ``col`` over its successful cases (failures counted beside it,
    never folded into the time)."""
    ran = df[df["status"] != "skipped"]
    ok_t = pd.to_numeric(ran.loc[ran["success"], col], errors="coerce") if col in ran else []
    sh = nice_shift(ok_t)
    d = ran.assign(_t=pd.to_numeric(ran[col], errors="coerce") if col in ran else np.nan)
    cases = d.groupby(KEY, sort=False).agg(
        t=("_t", "median"), ok=("success", "mean"), n=("_t", "size")
    )
    cases = cases.reset_index()
    rows = []
    for key, g in df.groupby(SOLVER, sort=False):
        r = ran[
            (ran["method"] == key[0]) & (ran["backend"] == key[1]) & (ran["settings"] == key[2])
        ]
        c = cases[
            (cases["method"] == key[0])
            & (cases["backend"] == key[1])
            & (cases["settings"] == key[2])
        ]
        okc = c[c["ok"] >= 0.5]
        rows.append(
            {
                "key": key,
                "instances": c["instance"].nunique(),
                "runs": len(r),
                "skipped": int((g["status"] == "skipped").sum()),
                "solved": int(r["solved"].sum()),
                "meets": int(r["meets_task"].sum()),
                "success": int(r["success"].sum()),
                "sgm": sgm(okc["t"], sh),
                "n_ok": len(okc),
                "n_cases": len(c),
                "wall": pd.to_numeric(r["wall_time_s"], errors="coerce").median(),
            }
        )
    rows.sort(key=lambda x: (x["key"][0], -x["success"] / max(1, x["runs"]), x["key"][1]))
    body = [
        [
            method_label(x["key"][0], peers),
            x["key"][1],
            x["key"][2],
            str(x["instances"]),
            f"{x['runs']}" + (f" (+{x['skipped']} skipped)" if x["skipped"] else ""),
            str(x["solved"]),
            str(x["meets"]),
            str(x["success"]),
            fmt_time(x["sgm"]),
            f"{x['n_cases'] - x['n_ok']} of {x['n_cases']}",
            fmt_time(x["wall"]),
        ]
        for x in rows
    ]
    return Table(
        [
            "method",
            "backend",
            "settings",
            "instances",
            "runs",
            "solved",
            "meets task",
            "success",
            f"sgm of {what} over successful cases",
            "cases not successful",
            "median wall time per run",
        ],
        body,
        f"Every method × backend × settings of this run: case × repeat runs and how many the "
        f"suite judged `solved`, `meets_task` and `success` (both, status ok); the shifted "
        f"geometric mean (sgm) of {what} (`{col}`, perf_counter_ns around the solve alone) over the "
        f"cases that succeeded in most repeats (each case's median across repeats, "
        f"sh = {fmt_time(sh)}), with the cases that did not succeed counted beside it — never "
        f"charged into the time; wall time includes the harness. Rows with *(peer)* are "
        f"external reference tools run in the same job. Sorted by method, then success. "
        f"Verdicts: `solved`, `meets_task`, `success`.",
        align=["l", "l", "l", "r", "r", "r", "r", "r", "r", "r", "r"],
    )


def status_counts(df: pd.DataFrame, peers: frozenset[str] = frozenset()) -> Table:
    present = [s for s in STATUS_ORDER if (df["status"] == s).any()]
    present += sorted(set(df["status"]) - set(STATUS_ORDER))
    rows = []
    for (m, b, st), g in df.groupby(SOLVER, sort=True):
        vc = g["status"].value_counts()
        rows.append(
            [method_label(m, peers), b, st]
            + [str(int(vc.get(s, 0))) or "0" for s in present]
            + [str(int((g["status"].eq("ok") & ~g["success"]).sum())), str(len(g))]
        )
    return Table(
        ["method", "backend", "settings"] + present + ["ok but unsuccessful", "total"],
        rows,
        "Status of every case × repeat run per method × backend × settings, as written "
        "by the harness (ok = the method returned an answer; the verdicts are then judged "
        "by the suite's own checks; 'ok but unsuccessful' counts ok runs that are not "
        "`solved` or do not meet the task). Nothing is filtered out. Verdict: `success` "
        "(in the last but one column only).",
        align=["l", "l", "l"] + ["r"] * (len(present) + 2),
    )


def failures(df: pd.DataFrame, peers: frozenset[str] = frozenset()) -> Table | None:
    bad = df[~df["success"]]
    if not len(bad):
        return None
    rows = []
    for r in bad.head(MAX_FAILURE_ROWS).itertuples():
        msg = str(getattr(r, "message", "") or "")
        msg = "" if msg == "nan" else msg
        rows.append(
            [
                r.instance,
                method_label(r.method, peers),
                r.backend,
                r.settings,
                str(r.repeat),
                r.status,
                fmt_num(bool(r.solved)),
                fmt_num(bool(r.meets_task)),
                (msg[:117] + "…") if len(msg) > 120 else msg,
            ]
        )
    more = len(bad) - len(rows)
    return Table(
        [
            "instance",
            "method",
            "backend",
            "settings",
            "repeat",
            "status",
            "solved",
            "meets task",
            "message",
        ],
        rows,
        f"Unsuccessful runs ({len(bad)} of {len(df)}: not `solved`, not meeting the task, or "
        f"not status ok) with the harness's message"
        + (f"; the first {len(rows)} shown, {more} more in the CSV" if more > 0 else "")
        + ". Verdicts: `solved`, `meets_task`, `success`.",
    )


def case_medians(df: pd.DataFrame, cols: list[str]) -> pd.DataFrame:
    """One row per case: medians over repeats of numeric columns, the shares of repeats that
    are successful (``_success``), solved (``_solved``) and meet the task (``_meets``)."""
    num = [c for c in cols if c in df and pd.api.types.is_numeric_dtype(df[c])]
    other = [c for c in cols if c in df and c not in num]
    d = df.assign(
        _s=df["success"].astype(float),
        _sv=df["solved"].astype(float),
        _mt=df["meets_task"].astype(float),
    )
    agg = {c: (c, "median") for c in num}
    agg.update({c: (c, "first") for c in other})
    agg["_success"] = ("_s", "mean")
    agg["_solved"] = ("_sv", "mean")
    agg["_meets"] = ("_mt", "mean")
    agg["_n"] = ("_s", "size")
    agg["_status"] = (
        "status",
        lambda s: ", ".join(f"{k} {v}" if len(s) > 1 else k for k, v in s.value_counts().items()),
    )
    agg["_solve"] = ("solve_time_s", "median")
    if "peak_rss_mb" in d:  # issue 17 §8: memory beside time
        agg["_rss"] = ("peak_rss_mb", "median")
    return d.groupby(KEY, sort=False).agg(**agg).reset_index()


def case_table(
    df: pd.DataFrame,
    cols: list[tuple[str, str, object]],
    caption: str,
    sort: list[str] | None = None,
    include_time: bool = True,
    peers: frozenset[str] = frozenset(),
) -> Table:
    """Per-case table. cols: (column, header, formatter or None)."""
    cols = [c for c in cols if c[0] in df and df[c[0]].notna().any()]
    cm = case_medians(df, [c[0] for c in cols])
    if sort:
        cm = cm.sort_values([s for s in sort if s in cm], kind="stable")
    hdr = ["instance", "method", "backend", "settings", "status", "solved", "meets task"]
    rss = include_time and "_rss" in cm and cm["_rss"].notna().any()
    hdr += [h for _, h, _ in cols] + (["median solve time"] if include_time else [])
    hdr += ["peak RSS [MiB]"] if rss else []
    rows = []
    for _, r in cm.iterrows():
        row = [
            r["instance"],
            method_label(r["method"], peers),
            r["backend"],
            r["settings"],
            r["_status"],
            f"{100 * r['_solved']:.0f} %",
            f"{100 * r['_meets']:.0f} %",
        ]
        for c, _, f in cols:
            row.append((f or fmt_num)(r[c]))
        if include_time:
            row.append(fmt_time(r["_solve"]))
        if rss:
            row.append(fmt_num(r["_rss"]))
        rows.append(row)
    align = ["l"] * 5 + ["r"] * (len(hdr) - 5)
    if "Verdict" not in caption:
        caption += (
            " Verdicts: `solved` and `meets_task` as the share of repeats (columns 6–7); the "
            "other columns are shown whatever the verdicts."
        )
    if include_time:
        caption += (
            " Median solve time: wall time per call (`solve_time_s`; a short solve is timed as "
            "batches of back-to-back calls)"
            + (
                "; peak RSS: the worker's peak resident memory growth over prepare + solve "
                "(`peak_rss_mb`)."
                if rss
                else "."
            )
        )
    return Table(hdr, rows, caption, align=align)


# ---------------------------------------------------------------- declared metric columns

#: units shown by the value's own formatting (no "[unit]" in the column heading)
_SELF_FORMATTED = ("", "s", "%", "fraction", "bool")


def fmt_pct(v) -> str:
    """A signed percentage (gains and gaps)."""
    try:
        v = float(v)
        return "–" if not np.isfinite(v) else ("0.0 %" if abs(v) < 0.05 else f"{v:+.1f} %")
    except (TypeError, ValueError):
        return "–"


def fmt_share(v) -> str:
    """A share 0..1 as a percentage."""
    try:
        return "–" if not np.isfinite(float(v)) else f"{100 * float(v):.1f} %"
    except (TypeError, ValueError):
        return "–"


def fmt_bool(v) -> str:
    return fmt_num(bool(v)) if pd.notna(v) else "–"


def metric_column(m: Metric) -> tuple[str, str, object]:
    """(column, heading, formatter) of a declared metric: the heading is its caption (with the
    unit in brackets where the value does not show it), the formatter follows the unit."""
    head = m.caption or m.name
    if m.unit not in _SELF_FORMATTED:
        head += f" [{m.unit}]"
    fmt = {"s": fmt_time, "%": fmt_pct, "fraction": fmt_share, "bool": fmt_bool}.get(m.unit)
    return m.name, head, fmt


def generic_quality(df: pd.DataFrame, record: FamilyRecord) -> Table:
    """Every declared metric column with values (at most 12), formatted by its unit: the
    quality table of a family that brings no report section of its own."""
    mets = [m for m in record.metrics if m.name in df and df[m.name].notna().any()][:12]
    cols = [metric_column(m) for m in mets]
    if "objective" in df and df["objective"].notna().any():
        cols.insert(0, ("objective", "objective", None))
    return case_table(
        df,
        cols,
        f"Per case of `{record.name}`: medians over repeats of the family's metric columns, "
        f"headed by their declared captions and units (the family brings no report section "
        f"of its own, so its columns are shown as run.json declares them).",
        sort=["instance", "method", "backend"],
        peers=record.peers,
    )
