"""Earlier nightlies on this machine, the history store, each case's noise and steps, trends.

- **Which runs count as earlier nightlies** (:func:`nightly_runs`): complete run folders under
  ``--out`` of the same suite, the same *selection* (a smoke run, ``nightly --family F
  --repeat 2``, is only ever compared with smoke runs of the same selection; a full nightly
  never takes one as its baseline) and the same machine *fingerprint* (bench/metadata.py:
  CPU model, id and count, memory, kernel, Python, BLAS, host name).
- **The history store** (:func:`append_history`, :func:`read_history`): one row per case per
  nightly in ``<out>/history/<run_id>.parquet`` (Parquet through pyarrow, pinned), appended
  after each nightly and read as one dataset, so a year of nightlies is one query. Rows keep
  the case key, the run (id, date, commit, fingerprint, suite, selection), the timing medians
  (wall and thread CPU, per repeat too), the rates of the verdicts, the status, peak memory,
  the metric medians, the instance's parameters and the nightly's timing verdict. ``--keep``
  never deletes a history row.
- **Noise and steps** (:func:`noise_for`, :func:`steps_for`): each case's spread over its past
  medians (drift-corrected run by run) and the steps established at the end of its series
  (bench/gate/noise.py, bench/gate/changepoints.py).
- **Trends** (:func:`trend_frame`, :func:`trend_plots`): median solve time and success rate of
  each method × backend over the last runs, with the established steps marked.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..metadata import machine, same_machine
from . import noise

HISTORY_DIR = "history"
KEY = ("family", "instance", "method", "backend", "settings")


@dataclass
class RunInfo:
    dir: Path
    meta: dict

    @property
    def date(self) -> str:
        return str(self.meta.get("date", ""))

    @property
    def run_id(self) -> str:
        return str(self.meta.get("run_id", self.dir.name))

    @property
    def status(self) -> str:
        return str(self.meta.get("status", ""))


def selection_of(meta: dict) -> dict:
    """The run's selection (filters) as recorded; {} for the whole suite."""
    sel = meta.get("selection")
    return dict(sel) if isinstance(sel, dict) else {}


def nightly_runs(
    out_dir,
    suite: str = "nightly",
    this_machine: dict | None = None,
    status: str | None = "complete",
    selection: dict | None = None,
) -> list[RunInfo]:
    """Nightly run folders under ``out_dir`` on this machine, oldest first (``selection``:
    only runs of that selection; None: any)."""
    here = this_machine or machine()
    out = []
    root = Path(out_dir)
    if not root.is_dir():
        return []
    for mp in root.glob("*/run.json"):
        try:
            meta = json.loads(mp.read_text())
        except (OSError, ValueError):
            continue
        if not isinstance(meta, dict) or meta.get("suite") != suite:
            continue
        if not same_machine(meta.get("machine", {}), here):
            continue
        if status is not None and meta.get("status") != status:
            continue
        if selection is not None and selection_of(meta) != selection:
            continue
        out.append(RunInfo(mp.parent, meta))
    out.sort(key=lambda r: (r.date, r.run_id))
    return out


def latest_before(
    runs: list[RunInfo], current: Path | None, date: str | None = None
) -> RunInfo | None:
    """The newest run that is not ``current`` (and, given ``date``, not newer than it)."""
    cur = Path(current).resolve() if current is not None else None
    cands = [r for r in runs if r.dir.resolve() != cur and (date is None or r.date <= date)]
    return cands[-1] if cands else None


# ---------------------------------------------------------------- the store

_SCHEMA = None


def _schema():
    global _SCHEMA
    if _SCHEMA is None:
        import pyarrow as pa

        s, f, i = pa.string(), pa.float64(), pa.int64()
        _SCHEMA = pa.schema(
            [
                ("run_id", s),
                ("date", s),
                ("commit", s),
                ("fingerprint", s),
                ("hostname", s),
                ("suite", s),
                ("selection", s),
                ("planted", s),
                *[(k, s) for k in KEY],
                ("n", i),
                ("n_ok", i),
                ("status", s),
                ("statuses", s),
                ("failure", s),
                ("success_rate", f),
                ("solved_rate", f),
                ("meets_task_rate", f),
                ("time_median_s", f),
                ("cpu_median_s", f),
                ("times", pa.list_(f)),
                ("cpu_times", pa.list_(f)),
                ("batch", f),
                ("wall_median_s", f),
                ("peak_rss_mb", f),
                ("metrics", pa.map_(s, f)),
                ("params", s),
                ("timing_flag", s),
                ("timing_ratio", f),
            ]
        )
    return _SCHEMA


def _med(x) -> float:
    x = [v for v in x if v == v]
    return float(np.median(x)) if x else math.nan


def append_history(out_dir, run, flags: dict | None = None) -> Path:
    """Write the run's rows to ``<out>/history/<run_id>.parquet`` (``run``: a compare.Run;
    ``flags``: {key: (verdict, ratio)} of the nightly's timing gate). Returns the file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    flags = flags or {}
    m = run.meta
    mach = m.get("machine", {}) or {}
    rows = []
    for k, c in run.cases.items():
        flag, ratio = flags.get(k, ("", math.nan))
        rows.append(
            {
                "run_id": str(m.get("run_id", run.dir.name)),
                "date": str(m.get("date", "")),
                "commit": str(m.get("commit", "")),
                "fingerprint": str(mach.get("fingerprint", "")),
                "hostname": str(mach.get("hostname", "")),
                "suite": str(m.get("suite", "")),
                "selection": json.dumps(selection_of(m), sort_keys=True),
                "planted": json.dumps(m.get("planted_slowdown") or {}, sort_keys=True),
                **dict(zip(KEY, k)),
                "n": c.n,
                "n_ok": int(c.statuses.get("ok", 0)),
                "status": c.status,
                "statuses": json.dumps(c.statuses, sort_keys=True),
                "failure": c.failure,
                "success_rate": c.success_rate,
                "solved_rate": c.solved_rate,
                "meets_task_rate": c.meets_task_rate,
                "time_median_s": _med(c.times),
                "cpu_median_s": _med(c.cpu_times),
                "times": [float(x) for x in c.times],
                "cpu_times": [float(x) for x in c.cpu_times],
                "batch": c.batch,
                "wall_median_s": c.wall_median,
                "peak_rss_mb": c.peak_rss_mb,
                "metrics": [(n, float(v)) for n, v in c.metrics.items()],
                "params": json.dumps(run.instances.get(k[0], {}).get(k[1]), sort_keys=True),
                "timing_flag": flag,
                "timing_ratio": float(ratio),
            }
        )
    d = Path(out_dir) / HISTORY_DIR
    d.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist(rows, schema=_schema())
    path = d / f"{m.get('run_id', run.dir.name)}.parquet"
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp, compression="zstd")
    tmp.replace(path)
    return path


def read_history(out_dir, **where):
    """Every history row under ``<out>/history`` as a pandas frame, oldest run first;
    ``where``: column=value or column=[values] filters (e.g. family="synthesis")."""
    import pandas as pd
    import pyarrow.dataset as ds

    d = Path(out_dir) / HISTORY_DIR
    files = sorted(d.glob("*.parquet")) if d.is_dir() else []
    if not files:
        return pd.DataFrame(columns=_schema().names)
    dset = ds.dataset([str(f) for f in files], format="parquet", schema=_schema())
    flt = None
    for col, val in where.items():
        if val is None:
            continue
        vals = val if isinstance(val, (list, tuple, set)) else [val]
        e = ds.field(col).isin(list(vals))
        flt = e if flt is None else flt & e
    df = dset.to_table(filter=flt).to_pandas()
    return df.sort_values(["date", "run_id"], kind="stable").reset_index(drop=True)


def history_of(out_dir, meta: dict, exclude: str | None = None):
    """The rows of earlier nightlies comparable with run ``meta``: same suite, selection and
    fingerprint (and not the run ``exclude``)."""
    fp = (meta.get("machine") or {}).get("fingerprint", "")
    df = read_history(out_dir, suite=meta.get("suite"), fingerprint=fp)
    if df.empty:
        return df
    df = df[df["selection"] == json.dumps(selection_of(meta), sort_keys=True)]
    if exclude is not None:
        df = df[df["run_id"] != exclude]
    return df


# ---------------------------------------------------------------- noise and steps


def _figure_column(fig: str) -> str:
    return "cpu_median_s" if fig == "cpu" else "time_median_s"


def corrected_series(df, fig: str) -> tuple[dict, list[str]]:
    """{key: {run_id: drift-corrected log median}} and the run order, from history rows."""
    table, runs, _ = _corrected(df, fig)
    return table, runs


def _corrected(df, fig: str) -> tuple[dict, list[str], dict]:
    """:func:`corrected_series` and the drift removed from each run ({run_id: d})."""
    col = _figure_column(fig)
    runs = list(dict.fromkeys(df["run_id"]))
    table: dict = {}
    vals = df[col].to_numpy(float)
    keys = list(zip(*(df[k] for k in KEY)))
    for k, run, v in zip(keys, df["run_id"], vals):
        if v > 0 and math.isfinite(v):
            table.setdefault(k, {})[run] = math.log(v)
    d = noise.run_drifts(table)
    for k, rs in table.items():
        for run in rs:
            rs[run] -= d.get(run, 0.0)
    return table, runs, d


LEVEL_RUNS = 3  # the nightly's timing base: the median of the last 3 nightlies, baseline included
#: flags that start a case's base window again: a confirmed regression (of the case or of a
#: group it is in) and an established step — never an unconfirmed improvement
RESETS = ("regression", "group regression", "step")


def levels_for(out_dir, base, new, runs: int = LEVEL_RUNS) -> dict:
    """The nightly's timing base, from the history store (``base``, ``new``: compare.Run):
    {key: {figure: (log level, m)}}, the median of the case's drift-corrected log medians over
    the last ``runs`` earlier nightlies comparable with ``new``, up to and including the
    baseline run, put back on the baseline's scale (+ its drift); m the nightlies behind it,
    only m ≥ 2, none when the baseline is not in the history.

    The window of a case starts again at the last nightly that confirmed a change of its
    timing (:data:`RESETS`: a confirmed regression of it or of one of its groups, an
    established step; an improvement is never confirmed, so it never moves a base): from
    there on its level is the new one, so
    a slowdown reported once is not reported again the next night against a median that
    still holds the level from before it."""
    df = history_of(out_dir, new.meta, exclude=str(new.meta.get("run_id", "")))
    bid = str(base.meta.get("run_id", base.dir.name))
    if df.empty or bid not in set(df["run_id"]):
        return {}
    order = list(dict.fromkeys(df["run_id"]))
    window = order[: order.index(bid) + 1][-runs:]
    df = df[df["run_id"].isin(window)]
    pos = {r: i for i, r in enumerate(window)}
    start: dict = {}  # key -> index in the window of its last flagged nightly
    for k, r, f in zip(zip(*(df[c] for c in KEY)), df["run_id"], df["timing_flag"]):
        if f in RESETS:
            start[tuple(k)] = max(start.get(tuple(k), 0), pos[r])
    out: dict = {}
    for fig in ("cpu", "wall"):
        table, _, d = _corrected(df, fig)
        shift = d.get(bid, 0.0)
        for k, rs in table.items():
            ys = [rs[r] for r in window[start.get(k, 0) :] if r in rs]
            if len(ys) >= 2:
                out.setdefault(k, {})[fig] = (float(np.median(ys)) + shift, len(ys))
    return out


def _pooled(table: dict) -> dict:
    """Per key: the pooled σ of one run over the :data:`noise.NEIGHBOURS` cases nearest in
    time scale (the moderation target of :func:`noise.history_sigma`): the median of their
    sample variances (each on n − 1 df) over the median of χ²_ν/ν at their median ν, a
    consistent and robust pool (a case that bursts now and then does not inflate it)."""
    from scipy.stats import chi2

    keys = [k for k, rs in table.items() if len(rs) >= 2]
    if len(keys) < noise.MIN_CASES:
        return {}
    ys = {k: np.array(list(table[k].values()), float) for k in keys}
    var = {k: float(np.var(ys[k], ddof=1)) for k in keys}
    med = {k: float(np.median(ys[k])) for k in keys}
    order = sorted(keys, key=lambda k: med[k])
    w = min(noise.NEIGHBOURS, len(order))
    out = {}
    for rank, k in enumerate(order):
        lo = min(max(0, rank - w // 2), len(order) - w)
        near = order[lo : lo + w]
        nu = float(np.median([len(ys[j]) - 1 for j in near]))
        v = float(np.median([var[j] for j in near])) / (chi2.median(nu) / nu)
        out[k] = math.sqrt(v)
    return out


def noise_for(out_dir, base, new) -> dict:
    """{key: {figure: (σ, runs, df)}}: each case's moderated spread over the earlier
    nightlies comparable with ``new`` (compare.Run objects; the new run itself excluded)."""
    df = history_of(out_dir, new.meta, exclude=str(new.meta.get("run_id", "")))
    out: dict = {}
    if df.empty:
        return out
    for fig in ("cpu", "wall"):
        table, _ = corrected_series(df, fig)
        pooled = _pooled(table)
        for k, rs in table.items():
            s, n, nu = noise.history_sigma(list(rs.values()), pooled.get(k, math.nan))
            if math.isfinite(s):
                out.setdefault(k, {})[fig] = (s, n, nu)
    return out


GROUP_RUNS = 20  # earlier nightlies whose group effects give a group its own spread


def _case_table(df, figs: dict | None) -> tuple[dict, list[str]]:
    """{key: {run_id: drift-corrected log median}} with each case on its own figure (``figs``
    {key: "cpu" | "wall"}; wall where not given), and the run order."""
    out: dict = {}
    order: list[str] = []
    for fig in ("cpu", "wall"):
        table, order = corrected_series(df, fig)
        for k, rs in table.items():
            if (figs or {}).get(k, "wall") == fig:
                out[k] = rs
    return out, order


def group_series(df, figs: dict | None = None, last: int = GROUP_RUNS) -> tuple[dict, list]:
    """{group name: {run_id: (effect, se)}} and the groups by name, over the last ``last``
    runs of history rows ``df``: each run's deviations from every case's median over the
    runs (drift-corrected, each case on its figure ``figs``), fitted by the group model
    (bench/gate/groups.py) as a comparison would be."""
    from . import groups as gr

    runs = list(dict.fromkeys(df["run_id"]))[-last:]
    table, order = _case_table(df[df["run_id"].isin(runs)], figs)
    level = {k: float(np.median(list(rs.values()))) for k, rs in table.items() if len(rs) >= 2}
    glist = gr.case_groups(level)
    out: dict = {}
    for run in order:
        r = {k: rs[run] - level[k] for k, rs in table.items() if run in rs and k in level}
        if len(r) < 3:
            continue
        keep = [g for g in glist if sum(k in r for k in g.cases) >= gr.MIN_GROUP_CASES]
        fit = gr.fit(r, None, keep, drift=0.0)
        for g, (u, se) in fit.effects.items():
            out.setdefault(g.name, {})[run] = (u, se)
    return out, {g.name: g for g in glist}


def group_steps_for(out_dir, new) -> list[EstablishedStep]:
    """Steps of whole groups established at the end of their series (history + ``new``):
    :func:`noise.established_steps` on each group's effect per nightly, H0 no step (a
    group's effect per night is already an average over its cases), σ the spread of its
    effects before (moderated towards the median spread of all groups), never below the
    typical standard error of its effect."""
    import pandas as pd

    df = history_of(out_dir, new.meta, exclude=str(new.meta.get("run_id", "")))
    if df.empty:
        return []
    rid = str(new.meta.get("run_id", new.dir.name))
    figs = {k: c.timing_figure() for k, c in new.cases.items()}
    rows = [
        {
            **dict(zip(KEY, k)),
            "run_id": rid,
            "time_median_s": _med(c.times),
            "cpu_median_s": _med(c.cpu_times),
        }
        for k, c in new.cases.items()
    ]
    both = pd.concat([df[[*KEY, "run_id", "time_median_s", "cpu_median_s"]], pd.DataFrame(rows)])
    series, by_name = group_series(both, figs)
    info = {r: (c, d) for r, c, d in zip(df["run_id"], df["commit"], df["date"])} | {
        rid: (str(new.meta.get("commit", "")), str(new.meta.get("date", "")))
    }
    order = list(dict.fromkeys(both["run_id"]))
    seqs, floor, spreads = {}, {}, []
    for name, by_run in series.items():
        if rid not in by_run:
            continue
        seq = [r for r in order if r in by_run]
        seqs[name] = seq
        floor[name] = float(np.median([by_run[r][1] for r in seq]))
        ys = [by_run[r][0] for r in seq[: -noise.STEP_MIN_AFTER]]
        if len(ys) >= 2:
            spreads.append(float(np.std(ys, ddof=1)))
    pooled_all = float(np.median(spreads)) if spreads else math.nan
    found = noise.established_steps(
        {n: [series[n][r][0] for r in seq] for n, seq in seqs.items()},
        {n: pooled_all for n in seqs},
        floor,
        min_effect=False,
        tails=math.inf,
        floor_df=math.inf,
    )
    flags = set(df.loc[df["timing_flag"].isin(["group regression", "step"]), "run_id"])
    out = []
    for name, st in found.items():
        seq = seqs[name]
        first = seq[st.index]
        c, d = info.get(first, ("", ""))
        g = by_name[name]
        reported = any(r in flags for r in seq[st.index : -1]) and _flagged_before(
            df, g, seq[st.index : -1]
        )
        out.append(EstablishedStep(tuple(g.key), "group", st, first, c, d, reported, g))
    return out


def _flagged_before(df, group, runs: list) -> bool:
    """Did a nightly among ``runs`` flag the group's cases (as a group or as steps)?"""
    keys = set(group.cases)
    sub = df[df["run_id"].isin(runs) & df["timing_flag"].isin(["group regression", "step"])]
    hit = {tuple(k) for k in zip(*(sub[c] for c in KEY))} & keys
    return len(hit) >= max(1, len(keys) // 2)


def group_noise_for(out_dir, new, base_runs: int = 1) -> dict:
    """{group name: (τ, df, m)}: each group's run-to-run spread beyond its cases' noise over
    the earlier nightlies comparable with ``new`` (the variance of its past effects less
    their mean squared standard error, never below 0), m = ``base_runs`` (the nightlies
    behind the base); only groups with :data:`noise.MIN_HISTORY` past effects."""
    df = history_of(out_dir, new.meta, exclude=str(new.meta.get("run_id", "")))
    if df.empty:
        return {}
    series, _ = group_series(df, {k: c.timing_figure() for k, c in new.cases.items()})
    out = {}
    for name, by_run in series.items():
        if len(by_run) < noise.MIN_HISTORY:
            continue
        u = np.array([v[0] for v in by_run.values()])
        se = np.array([v[1] for v in by_run.values()])
        extra = float(np.var(u, ddof=1) - np.mean(se**2))
        out[name] = (math.sqrt(max(extra, 0.0)), float(len(u) - 1), base_runs)
    return out


@dataclass(frozen=True)
class EstablishedStep:
    key: tuple
    figure: str
    step: noise.Step
    run_id: str  # the first run after the step
    commit: str
    date: str
    reported_before: bool  # an earlier nightly at or after the step already flagged it
    group: object = None  # groups.Group for a step of a whole group (key: its wildcard key)


def steps_for(out_dir, new) -> list[EstablishedStep]:
    """Timing steps established at the end of each case's series (history + ``new``)."""
    df = history_of(out_dir, new.meta, exclude=str(new.meta.get("run_id", "")))
    if df.empty:
        return []
    rid = str(new.meta.get("run_id", new.dir.name))
    info = {r: (c, d) for r, c, d in zip(df["run_id"], df["commit"], df["date"])} | {
        rid: (str(new.meta.get("commit", "")), str(new.meta.get("date", "")))
    }
    flags = {
        (k, r): f
        for k, r, f in zip(zip(*(df[c] for c in KEY)), df["run_id"], df["timing_flag"])
        if f
    }
    out = []
    for fig in ("cpu", "wall"):
        keys = [k for k, c in new.cases.items() if c.timing_figure() == fig]
        if not keys:
            continue
        col = "cpu_times" if fig == "cpu" else "times"
        cur = {
            k: getattr(new.cases[k], col)
            for k in keys
            if math.isfinite(noise.log_median(getattr(new.cases[k], col)))
        }
        rows = [
            {**dict(zip(KEY, k)), "run_id": rid, _figure_column(fig): float(np.median(t))}
            for k, t in cur.items()
        ]
        import pandas as pd

        both = pd.concat([df[[*KEY, "run_id", _figure_column(fig)]], pd.DataFrame(rows)])
        table, runs = corrected_series(both, fig)
        pooled = {k: v for k, v in _pooled(table).items()}
        # each case's repeat scatter: the standard error of one run's log median, typical
        # over its runs (a floor for the spread a step is judged against)
        ses: dict = {}
        for kk, ts in zip(zip(*(df[c] for c in KEY)), df[col]):
            if ts is not None and len(ts):
                ses.setdefault(tuple(kk), []).append(noise.median_se(list(ts)))
        for kk, ts in cur.items():
            ses.setdefault(kk, []).append(noise.median_se(ts))
        floor = {kk: float(np.median(v)) for kk, v in ses.items()}
        series, order = {}, {}
        for k in keys:
            rs = table.get(k, {})
            if rid not in rs:
                continue
            seq = [r for r in runs if r in rs]
            series[k] = [rs[r] for r in seq]
            order[k] = seq
        for k, st in noise.established_steps(series, pooled, floor).items():
            seq = order[k]
            first = seq[st.index]
            after = seq[st.index : -1]
            c, d = info.get(first, ("", ""))
            reported = any(
                flags.get((k, r)) in ("regression", "group regression", "step", "improvement")
                for r in after
            )
            out.append(EstablishedStep(k, fig, st, first, c, d, reported))
    return out


# ---------------------------------------------------------------- retention


def prune(out_dir, suite: str, keep: int, current: Path | None = None) -> list[Path]:
    """Delete the recordings (``*.rrd``) and series (``series/``) of all but the newest
    ``keep`` run folders of ``suite`` under ``out_dir`` (the current run always kept); a
    ``pruned.json`` in each says what went. History rows are never touched. Returns the
    folders pruned."""
    runs = []
    for mp in Path(out_dir).glob("*/run.json"):
        try:
            meta = json.loads(mp.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(meta, dict) and meta.get("suite") == suite:
            runs.append(RunInfo(mp.parent, meta))
    runs.sort(key=lambda r: (r.date, r.run_id))
    cur = Path(current).resolve() if current is not None else None
    older = [r for r in runs if r.dir.resolve() != cur]
    n_keep = max(0, keep - (1 if cur is not None else 0))
    done = []
    for r in older[: max(0, len(older) - n_keep)]:
        gone = [p for p in r.dir.glob("*.rrd")] + (
            [r.dir / "series"] if (r.dir / "series").is_dir() else []
        )
        if not gone:
            continue
        size = sum(
            f.stat().st_size
            for p in gone
            for f in ([p] if p.is_file() else p.rglob("*"))
            if f.is_file()
        )
        for p in gone:
            shutil.rmtree(p) if p.is_dir() else p.unlink()
        packed = [_gzip_table(p) for p in _large_tables(r.dir)]
        (r.dir / "pruned.json").write_text(
            json.dumps(
                {
                    "removed": sorted(p.name for p in gone),
                    "bytes": size,
                    "why": f"--keep {keep}: recordings and series kept for the newest runs only",
                    "compressed": [
                        {"table": str(p.relative_to(r.dir)), "bytes": b, "gzip_bytes": g}
                        for p, b, g in packed
                    ],
                },
                indent=2,
            )
        )
        done.append(r.dir)
    return done


PACK_BYTES = 1 << 20  # an older folder's extra tables of 1 MiB and more are gzipped


def _large_tables(run_dir: Path) -> list[Path]:
    """The extra tables (``ik_targets_detail.csv``, ...) of ``run_dir`` and its confirmation
    pass of at least :data:`PACK_BYTES`: every row kept, gzipped (the readers open ``.csv.gz``
    alike); the family CSVs stay plain (``compare`` reads them)."""
    from ..registry import InputError
    from ..results import open_run_folder

    out = []
    for d in (run_dir, run_dir / "confirm"):
        try:
            _, _, _, extra = open_run_folder(d, require_meta=False)
        except InputError:
            continue
        out += [p for p in extra if p.suffix == ".csv" and p.stat().st_size >= PACK_BYTES]
    return out


def _gzip_table(p: Path) -> tuple[Path, int, int]:
    """``p`` → ``p.gz`` (written aside, then swapped in, then ``p`` removed): (path, bytes
    before, bytes after)."""
    import gzip

    gz = p.with_name(p.name + ".gz")
    tmp = p.with_name(p.name + ".gz.tmp")
    with p.open("rb") as src, gzip.open(tmp, "wb", compresslevel=6) as dst:
        shutil.copyfileobj(src, dst, 1 << 20)
    tmp.replace(gz)
    before = p.stat().st_size
    p.unlink()
    return gz, before, gz.stat().st_size


def folder_bytes(path) -> int:
    """Bytes of every file under ``path``."""
    return sum(f.stat().st_size for f in Path(path).rglob("*") if f.is_file())


# ---------------------------------------------------------------- trends


def trend_frame(df):
    """Per run × family × method × backend × settings: the median over its cases of the
    median solve time (ok repeats) and the success rate, from history rows."""
    import pandas as pd

    cols = ["run_id", "date", "commit", "family", "method", "backend", "settings"]
    if df.empty:
        return pd.DataFrame(columns=[*cols, "solve_time_median_s", "success_rate", "cases"])
    g = df.groupby(cols, sort=False)
    out = g.agg(
        solve_time_median_s=("time_median_s", "median"),
        success_rate=("success_rate", "mean"),
        cases=("instance", "count"),
    ).reset_index()
    return out.sort_values(["date", "run_id"], kind="stable").reset_index(drop=True)


def trend_plots(df, out_dir, steps: list | None = None, max_lines: int = 10) -> list[Path]:
    """One PNG per family: median solve time and success rate of each method × backend over
    the runs, a dotted line where a case of it stepped (commit beside). Returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    if df.empty:
        return paths
    order = list(dict.fromkeys(df.sort_values(["date", "run_id"])["run_id"]))
    xs = {rid: i for i, rid in enumerate(order)}
    marks: dict = {}
    for st in steps or []:
        fam, _inst, meth, be, sett = st.key
        marks.setdefault((fam, meth, be, sett), set()).add((st.run_id, st.commit[:8]))
    for fam, g in df.groupby("family"):
        g = g.assign(
            label=g["method"]
            + " · "
            + g["backend"]
            + g["settings"].map(lambda s: "" if s == "default" else f" · {s}")
        )
        top = (
            g.groupby("label")
            .agg(n=("run_id", "nunique"), c=("cases", "max"))
            .sort_values(["n", "c"], ascending=False)
            .index[:max_lines]
        )
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        styles = ["-", "--", "-.", ":"]
        for i, lab in enumerate(top):
            s = g[g["label"] == lab].sort_values("date")
            x = [xs[r] for r in s["run_id"]]
            ls = styles[(i // 10) % len(styles)]
            (line,) = ax1.plot(x, s["solve_time_median_s"] * 1e3, marker="o", ls=ls, label=lab)
            ax2.plot(x, s["success_rate"] * 100, marker="o", ls=ls, label=lab)
            r0 = s.iloc[0]
            for rid, commit in sorted(
                marks.get((fam, r0["method"], r0["backend"], r0["settings"]), ())
            ):
                if rid in xs:
                    ax1.axvline(xs[rid] - 0.5, color=line.get_color(), ls=":", lw=1)
                    ax1.annotate(
                        commit,
                        (xs[rid] - 0.5, 1),
                        xycoords=("data", "axes fraction"),
                        fontsize=6,
                        rotation=90,
                        va="top",
                        color=line.get_color(),
                    )
        ax1.set_yscale("log")
        ax1.set_ylabel("median solve time (ms)")
        ax2.set_ylabel("success (%)")
        ax2.set_ylim(-5, 105)
        ax2.set_xticks(range(len(order)))
        ax2.set_xticklabels(order, rotation=30, ha="right", fontsize=7)
        ax1.set_title(f"{fam}: key medians over the last {len(order)} nightly runs")
        ax1.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        for ax in (ax1, ax2):
            ax.grid(alpha=0.3)
        fig.tight_layout()
        p = out_dir / f"trend_{fam}.png"
        fig.savefig(p, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(p)
    return paths


# ---------------------------------------------------------------- trajbench history


def add_arguments(h, add_filters) -> None:
    """The ``history`` subcommand's options (``add_filters``: the CLI's selection filters)."""
    h.add_argument("--out", default="results", help="the --out of the nightlies")
    h.add_argument("--last", type=int, default=20, help="the newest N runs (default 20)")
    h.add_argument("--all-machines", action="store_true", help="not only this fingerprint")
    add_filters(h)


def cmd_history(a) -> int:
    """Print the history of the cases matching the filters, one block per case."""
    from ..registry import InputError, split_specs

    def flat(v):  # commas inside a method spec's parentheses kept
        return [t for s in v for t in split_specs(s)] if v else None

    if a.last < 1:
        raise InputError(f"--last must be a positive integer, got {a.last}")
    if not (Path(a.out) / HISTORY_DIR).is_dir():
        raise InputError(
            f"no history under '{a.out}' (it is written by 'trajbench nightly --out {a.out}')"
        )
    where = {
        k: flat(getattr(a, k)) for k in ("family", "instance", "method", "backend", "settings")
    }
    if not a.all_machines:
        where["fingerprint"] = machine().get("fingerprint")
    df = read_history(a.out, **where)
    if df.empty:
        raise InputError(
            "no history row matches the filters"
            + ("" if a.all_machines else " on this machine (--all-machines for every machine)")
        )
    runs = list(dict.fromkeys(df["run_id"]))[-a.last :]
    df = df[df["run_id"].isin(runs)]
    for k, g in df.groupby(list(KEY), sort=True):
        print(" · ".join(k))
        print(
            f"  {'run':26s} {'date':20s} {'commit':8s} {'status':8s} {'succ':>5s} "
            f"{'wall/call':>10s} {'cpu/call':>10s} {'batch':>6s} {'rss MB':>7s}  flag"
        )
        for _, r in g.iterrows():
            flag = r["timing_flag"] or ""
            if flag and r["timing_ratio"] == r["timing_ratio"]:
                flag += f" × {r['timing_ratio']:.2f}"
            print(
                f"  {r['run_id'][:26]:26s} {r['date'][:19]:20s} {r['commit'][:8]:8s} "
                f"{r['status'][:8]:8s} {r['success_rate']:5.0%} {_t(r['time_median_s'])} "
                f"{_t(r['cpu_median_s'])} {r['batch']:6.0f} {r['peak_rss_mb']:7.1f}  {flag}"
            )
    return 0


def _t(v: float) -> str:
    if not (v == v):
        return f"{'–':>10s}"
    for unit, f in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if v >= f:
            return f"{v / f:8.3g}{unit:>2s}"
    return f"{v * 1e9:8.3g}ns"
