"""Reading a run folder and aggregating timings (docs/references.md, "Benchmark methodology").

- shifted geometric mean (sgm): ``sgm = exp(mean ln(t_i + sh)) - sh``, the shift ``sh`` in seconds;
  the report's own sgm runs over the problems a solver solved (failure counts shown beside
  it), with ``sh`` of the order of the family's typical solve time; qpbenchmark's, with
  ``sh = 10 s`` and every unsolved problem charged the run's time limit, is shown as a ratio
  to the best (:func:`sgm_charged`);
- Dolan–Moré performance profiles: ``r_ps = t_ps / min_s t_ps`` (∞ on failure) and
  ``rho_s(tau)`` = share of problems with ``r_ps <= tau``.
"""

from __future__ import annotations

import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from bench.registry import COMMON_COLUMNS, Metric
from bench.results import FamilyRecord, family_records, open_run_folder, table_name

KEY = ["family", "instance", "method", "backend", "settings"]
SOLVER = ["method", "backend", "settings"]
DEFAULT_TIMEOUT_S = 600.0
#: qpbenchmark's shift of the runtime sgm (seconds)
QPBENCH_SHIFT_S = 10.0
#: the verdict columns (bench/registry.py COMMON_COLUMNS), read as booleans
VERDICTS = ("success", "solved", "meets_task")


@dataclass
class Run:
    dir: Path
    meta: dict
    frames: dict[str, pd.DataFrame]  # family -> main CSV
    extra: dict[str, pd.DataFrame] = field(default_factory=dict)  # other CSVs (detail tables)
    families: dict[str, FamilyRecord] = field(default_factory=dict)  # what run.json declares

    def record(self, family: str) -> FamilyRecord:
        """The family's run.json record; for a run folder made before run.json recorded
        families, a bare one naming the CSV's metric columns (no units, directions, peers)."""
        if family in self.families:
            return self.families[family]
        df = self.frames.get(family)
        cols = [c for c in (df.columns if df is not None else []) if c not in COMMON_COLUMNS]
        mets = []
        for c in cols:
            try:
                mets.append(Metric(c, caption=c))
            except ValueError:
                continue
        return FamilyRecord(family, "", tuple(mets), (), frozenset(), {}, "", {})

    @property
    def timeout_s(self) -> tuple[float, bool]:
        """The run's per-case time limit and whether it is known (recorded in run.json, or on
        the command line) rather than assumed (the default)."""
        for k in ("timeout", "timeout_s"):
            if isinstance(self.meta.get(k), (int, float)):
                return float(self.meta[k]), True
        try:
            argv = shlex.split(str(self.meta.get("command", "")))
        except ValueError:
            argv = str(self.meta.get("command", "")).split()
        for i, a in enumerate(argv):
            try:
                if a == "--timeout" and i + 1 < len(argv):
                    return float(argv[i + 1]), True
                if a.startswith("--timeout="):
                    return float(a.split("=", 1)[1]), True
            except ValueError:
                pass
        return DEFAULT_TIMEOUT_S, False


def _read_csv(p: Path) -> pd.DataFrame:
    df = pd.read_csv(p, keep_default_na=True, dtype={c: str for c in KEY + ["run_id"]})
    for c in KEY:
        if c in df:
            df[c] = df[c].fillna("").astype(str)
    for c in VERDICTS:
        if c in df:
            df[c] = df[c].astype(str).str.lower().isin(["true", "1", "1.0"])
    if "success" in df:  # a run folder from before the two verdicts: both from success
        for c in ("solved", "meets_task"):
            if c not in df:
                df[c] = df["success"]
    if "status" in df:
        df["status"] = df["status"].fillna("").astype(str)
    for c in df.columns:
        if (
            c not in KEY + ["run_id", "status", *VERDICTS, "solver_status", "message"]
            and df[c].dtype == object
        ):
            conv = pd.to_numeric(df[c], errors="coerce")
            if conv.notna().sum() >= df[c].notna().sum() * 0.99 and df[c].notna().any():
                df[c] = conv
    return df


def load_run(run_dir) -> Run:
    d, meta, csvs, tables = open_run_folder(run_dir, require_meta=False)
    frames, extra = {}, {}
    for p in csvs:
        df = _read_csv(p)
        if len(df):
            frames[table_name(p)] = df
    for p in tables:
        extra[table_name(p)] = _read_csv(p)
    return Run(d, meta, frames, extra, family_records(meta))


# ---------------------------------------------------------------- time aggregation


def nice_shift(times) -> float:
    """A round shift (10^k s) of the order of the typical successful time."""
    t = np.asarray([x for x in times if np.isfinite(x) and x > 0], float)
    if not len(t):
        return 1e-3
    return float(10.0 ** math.floor(math.log10(np.median(t))))


def sgm(values, shift: float) -> float:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if not len(v):
        return float("nan")
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def sgm_charged(times, ok, limit: float, shift: float = QPBENCH_SHIFT_S) -> float:
    """qpbenchmark's shifted geometric mean: a problem not solved is charged ``limit`` (the
    run's time limit), a solved one its time; shift 10 s unless given."""
    t = np.where(np.asarray(ok, bool), np.asarray(times, float), limit)
    t = np.where(np.isfinite(t), t, limit)
    return float(np.exp(np.mean(np.log(t + shift))) - shift) if len(t) else float("nan")


# ---------------------------------------------------------------- performance profiles


def profile_ratios(times: pd.DataFrame) -> pd.DataFrame:
    """times: index problems, columns solvers, NaN/inf = failed. Returns r_ps (inf on failure).

    Problems that every solver failed are dropped (their ratio is undefined)."""
    t = times.astype(float).where(np.isfinite(times.astype(float)) & (times > 0))
    best = t.min(axis=1)
    keep = best.notna()
    r = t[keep].div(best[keep], axis=0)
    return r.fillna(np.inf)


def profile_curve(r: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """Step-function points (tau, rho) of one solver's ratios."""
    v = np.sort(np.asarray(r, float))
    n = len(v)
    fin = v[np.isfinite(v)]
    taus = np.unique(np.concatenate([[1.0], fin]))
    rho = np.array([(v <= tau).sum() / n for tau in taus]) if n else np.zeros(len(taus))
    return taus, rho


# ---------------------------------------------------------------- formatting


def fmt_time(s) -> str:
    try:
        s = float(s)
    except (TypeError, ValueError):
        return "–"
    if not np.isfinite(s):
        return "–"
    a = abs(s)
    if a == 0:
        return "0 s"
    if a < 1e-3:
        return f"{s * 1e6:.3g} µs"
    if a < 1:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


def fmt_ratio(r, what: str = "") -> str:
    """A time ratio (other ÷ reference) as a reader says it: ``×40 slower``, ``×2.5 faster``,
    ``as fast`` (within 0.5 %); ``what`` names the reference (``"than pink"``)."""
    try:
        r = float(r)
    except (TypeError, ValueError):
        return "–"
    if not np.isfinite(r) or r <= 0:
        return "–"
    tail = f" {what}" if what else ""
    if abs(r - 1.0) < 5e-3:
        return "as fast" + (f" as {what.removeprefix('than ')}" if what else "")
    return f"×{r:.3g} slower{tail}" if r > 1 else f"×{1 / r:.3g} faster{tail}"


def fmt_num(v, digits: int = 3) -> str:
    if v is None:
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    try:
        f = float(v)
    except (TypeError, ValueError):
        s = str(v)
        return s if s and s != "nan" else "–"
    if not np.isfinite(f):
        return "–" if math.isnan(f) else ("∞" if f > 0 else "−∞")
    if f == int(f) and abs(f) < 1e6:
        return str(int(f))
    a = abs(f)
    if a >= 1e4 or a < 1e-3:
        return f"{f:.{digits - 1}e}"
    return f"{f:.{digits}g}"


def is_peer(method: str, peers: frozenset[str]) -> bool:
    """Is a method label (``pink(secondary=posture)``) one of a family's peer methods?"""
    return method.split("(", 1)[0] in peers


def method_label(method: str, peers: frozenset[str] = frozenset()) -> str:
    return f"{method} *(peer)*" if is_peer(method, peers) else method


def solver_label(
    method: str,
    backend: str,
    settings: str,
    show_settings: bool,
    peers: frozenset[str] = frozenset(),
) -> str:
    s = f"{method}{' (peer)' if is_peer(method, peers) else ''} · {backend}"
    return f"{s} · {settings}" if show_settings else s
