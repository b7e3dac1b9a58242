"""``trajbench compare BASE_DIR NEW_DIR``: what changed between two runs, and is it a regression.

Cases are matched by (family, instance, method, backend, settings); every repeat of a case is one
sample. Following asv (docs/references.md, "Benchmark methodology"), deterministic results and
timings are gated separately:

- **instance definitions**: an instance whose resolved parameters differ between the two
  run.json records (``families[f].instances``) is a *changed definition*: its cases' changes
  are listed as such, never as a regression of the algorithm.
- **status and the verdicts** (deterministic): a case whose usual status moves away from ``ok``
  (or to another failure status, or fails with another message) is a *regression*, the
  reverse an *improvement*; so are the rates of ``success``, ``solved`` and ``meets_task``.
  A case that timed out although its base median took more than half the time limit is
  listed as "near the time limit", not as a regression.
- **quality metrics** (deterministic): every metric that run.json declares with a direction
  (``lower`` or ``higher`` is better), its median over the repeats against the tolerance
  recorded with it in run.json (else :data:`TOLERANCES`, else :data:`DEFAULT_TOL`):
  ``|new − base| > abs + rel·|base|`` in the worse direction is a regression. ``peak_rss_mb``
  is watched the same way (lower is better, :data:`MEMORY_TOL`).
- **clock-dependent counts** (``Metric.trials``: e.g. the IK targets reached within a time
  budget per target, whose restarts stop on the wall clock): k of n trials in each run,
  Fisher's exact test, Benjamini–Hochberg at :data:`bench.gate.noise.FDR` over all such changed
  counts, and beyond the metric's tolerance. A verdict rate of such a case that moved while
  none of its counts moved significantly for the worse is listed as a change, not a regression.
- **timing**: the CPU time per call where the case's solve keeps the CPU busy (in the least
  disturbed repeat of either run, CPU ≥ half the wall time, or half the share of the cases of
  its time scale, which a loaded machine lowers alike), else the wall time (``solve_time_s``),
  median over the ``ok`` repeats. The CPU time is the worker process's (``solve_proc_cpu_s``:
  every thread, those a solver starts included) where both runs recorded it, else the thread
  CPU time (``solve_cpu_s``). **Groups first** (bench/gate/groups.py, noise.py): the run
  drift and the effects of every group of five cases or more (backend, method, family,
  backend × family, instance) are fitted robustly; a group found slower is one regression
  (kind ``group``, its cases listed), then each case is judged on its residual. Each case's
  noise is taken from its own history when there is one (else from cases of the same time
  scale); every test is a minimum-effect test (beyond × 1.10) with the false-discovery rate
  controlled once over the groups and once over the cases (Benjamini–Hochberg):
  docs/gate.md.
- **cases added or gone**: listed. A gone case is a regression only when it was successful in the
  base run (a working case silently lost from the suite); otherwise it is an informational change.

Improvements, added cases and other changes never fail. Exit code: 0 no regression,
1 regression, 2 bad input (missing folders, folders that are not run folders).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..registry import COMMON_COLUMNS, InputError, align_labels
from ..results import complete_common_columns, family_records, open_run_folder
from . import noise

KEY = ("family", "instance", "method", "backend", "settings")
RATES = ("success", "solved", "meets_task")  # the verdicts, compared as rates over the repeats
CPU_SHARE = 0.5  # the CPU time is gated when its share of the wall time is ≥ half its peers'
OFF_THREAD = 0.95  # thread / process CPU time below this: the solve works on threads it starts
PEERS = 50  # cases of the nearest time scale whose CPU shares are a case's peers


@dataclass(frozen=True)
class Tol:
    """How far a quality metric's median may move before it counts: abs + rel·|base|."""

    rel: float
    abs: float
    doc: str = ""


_VIOLATION = Tol(0.0, 1e-6, "limit violation (amount or count)")
#: Tolerance per metric name. Which metrics are compared, and which way is better, is what
#: run.json declares (Metric.direction); a directed metric not listed here gets DEFAULT_TOL.
TOLERANCES: dict[str, Tol] = {
    "duration_s": Tol(0.01, 1e-4, "trajectory duration (min_time), s"),
    "gap_vs_best_pct": Tol(0.0, 1.0, "gap to the best duration, percentage points"),
    "path_deviation": Tol(0.10, 1e-6, "min_time path deviation, rad"),
    "endpoint_error": Tol(0.10, 1e-6, "min_time endpoint error, rad"),
    "vel_violation": _VIOLATION,
    "acc_violation": _VIOLATION,
    "torque_violation": _VIOLATION,
    "track_err_max": Tol(0.10, 1e-6, "task-space tracking error, m"),
    "track_err_rms": Tol(0.10, 1e-6, "task-space tracking error, m"),
    "w_mean": Tol(0.02, 1e-6, "mean manipulability (redundancy)"),
    "w_min": Tol(0.05, 1e-6, "minimum manipulability (redundancy)"),
    "w_gain_vs_pinv_pct": Tol(0.0, 2.0, "manipulability gain over pinv, percentage points"),
    "pos_limit_violation": _VIOLATION,
    "vel_limit_violation": _VIOLATION,
    "qd_peak": Tol(0.10, 1e-6, "peak joint speed (ik_tracking), rad/s"),
    "qd_limit_ratio": Tol(0.10, 1e-6, "peak joint speed over its limit (ik_tracking)"),
    "success_rate": Tol(0.0, 0.005, "share of IK targets solved (0..1)"),
    "limit_violations": _VIOLATION,
    "design_error": Tol(0.05, 1e-9, "synthesis design-equation residual"),
    "structural_error_max_deg": Tol(0.05, 1e-3, "synthesis structural error, deg"),
    "structural_error_rms_deg": Tol(0.05, 1e-3, "synthesis structural error, deg"),
    "assembles": Tol(0.0, 0.0, "the linkage assembles (synthesis): any change"),
    "transmission_min_deg": Tol(0.0, 0.5, "transmission angle, deg"),
    "transmission_max_deg": Tol(0.0, 0.5, "transmission angle, deg"),
    "x_error": Tol(0.50, 1e-6, "testqp distance to the known solution"),
    "primal_residual": Tol(0.0, 1e-6, "testqp primal residual"),
    "dual_residual": Tol(0.0, 1e-6, "testqp dual residual"),
}
DEFAULT_TOL = Tol(0.05, 1e-9, "a directed metric with no tolerance of its own")


def tolerance(metric: str) -> Tol:
    """The tolerance of a directed metric (its own, else :data:`DEFAULT_TOL`)."""
    return TOLERANCES.get(metric, DEFAULT_TOL)


MEMORY_TOL = Tol(0.5, 32.0, "peak RSS growth over prepare + solve, MiB")


@dataclass
class Change:
    # status, success, solved, meets_task, quality, memory, timing, definition, near_limit,
    # step, added, gone
    kind: str
    severity: str  # regression, improvement, change, not confirmed
    key: tuple
    what: str
    base: str = ""
    new: str = ""
    detail: str = ""
    clock: bool = False  # a clock-dependent count (Metric.trials): the nightly re-runs it
    cases: list = field(default_factory=list)  # a group change: its member case keys


@dataclass
class CaseStats:
    n: int
    status: str  # the most common status over the repeats
    statuses: dict
    success_rate: float
    times: list  # solve_time_s (wall, per call) of the ok repeats
    metrics: dict = field(default_factory=dict)  # metric -> median over finite repeats
    solved_rate: float = math.nan
    meets_task_rate: float = math.nan
    cpu_times: list = field(default_factory=list)  # the CPU time (cpu_kind) of the ok repeats
    thread_times: list = field(default_factory=list)  # solve_cpu_s of the ok repeats
    cpu_kind: str = "thread"  # "process" (solve_proc_cpu_s recorded) or "thread"
    wall_median: float = math.nan  # median wall_time_s of the whole job (the time limit's)
    peak_rss_mb: float = math.nan  # median over the ok repeats
    batch: float = math.nan  # median calls per sample
    failure: str = ""  # the most common message of the repeats that are not ok
    best_share: float = math.nan  # largest CPU time / solve_time_s over the ok repeats
    peer_share: float = 1.0  # median best_share of the run's cases of its time scale

    def rate(self, what: str) -> float:
        return {
            "success": self.success_rate,
            "solved": self.solved_rate,
            "meets_task": self.meets_task_rate,
        }[what]

    def cpu_share(self) -> float:
        """Median thread CPU time over median wall time (NaN without both)."""
        if len(self.cpu_times) and len(self.times):
            c, w = np.nanmedian(self.cpu_times), np.nanmedian(self.times)
            if w > 0:
                return float(c / w)
        return math.nan

    def timing_figure(self, other: CaseStats | None = None) -> str:
        """The figure the timing gate uses: "cpu" when the solve runs on the calling thread,
        else "wall" (a solver working in other threads, or waiting). The best repeat's CPU
        share (being descheduled only lowers a share) is judged against the best shares of
        the cases of its time scale in the same run (``peer_share``: a loaded machine lowers
        every long solve's share alike): "cpu" when it is at least CPU_SHARE of theirs in
        this run or in ``other``, the same case in the run it is compared with."""
        rel = [
            c.best_share / min(1.0, max(c.peer_share, 1e-3))
            for c in (self, other)
            if c is not None and math.isfinite(c.best_share) and math.isfinite(c.peer_share)
        ]
        return "cpu" if rel and max(rel) >= CPU_SHARE else "wall"

    def thread_share(self) -> float:
        """Median thread CPU time over median process CPU time (1 when not both recorded):
        below 1 the solve works on threads it starts."""
        if self.cpu_kind != "process" or not self.thread_times or not self.cpu_times:
            return 1.0
        p = float(np.median(self.cpu_times))
        return float(np.median(self.thread_times)) / p if p > 0 else 1.0

    def sample(self, figure: str) -> list:
        return self.cpu_times if figure == "cpu" else self.times


@dataclass
class Run:
    dir: Path
    meta: dict
    cases: dict  # key tuple -> CaseStats
    directions: dict = field(default_factory=dict)  # family -> {metric: "lower" | "higher"}
    tolerances: dict = field(default_factory=dict)  # family -> {metric: Tol} recorded
    instances: dict = field(default_factory=dict)  # family -> {instance: resolved params}
    time_limits: dict = field(default_factory=dict)  # key tuple -> its time limit, s (jobs.json)
    trials: dict = field(default_factory=dict)  # family -> {metric: (column of n, fraction?)}


# ---------------------------------------------------------------- loading


def _rate(flags, idx) -> float:
    """Share of True over the rows ``idx`` (NaN without the column or rows)."""
    return float(flags[idx].mean()) if flags is not None and len(idx) else math.nan


def _finite(x) -> list:
    return [float(v) for v in x[~np.isnan(x)]]


def _nanmedian(x) -> float:
    x = x[~np.isnan(x)]
    return float(np.median(x)) if len(x) else math.nan


def _best_share(cpu, wall) -> float:
    """The largest CPU / wall share over paired repeats (NaN without one)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (cpu / wall)[(wall > 0) & ~np.isnan(cpu)]
    return float(r.max()) if len(r) else math.nan


def _time_limits(d: Path) -> dict:
    """{case key: time limit in s} from the run's jobs.json (plain JSON; {} when absent or
    unreadable: the run-wide limit of run.json applies)."""
    try:
        cases = json.loads((d / "jobs.json").read_text()).get("cases", [])
        return {
            tuple(str(c[x]) for x in KEY): float(c["time_limit"])
            for c in cases
            if isinstance(c.get("time_limit"), (int, float)) and c["time_limit"] > 0
        }
    except (OSError, ValueError, AttributeError, KeyError, TypeError):
        return {}


def load_run(run_dir) -> Run:
    """Read a run folder (run.json and its family CSVs); InputError if it is not one."""
    import pandas as pd

    d, meta, csvs, _ = open_run_folder(run_dir)
    recs = family_records(meta)
    directions = {
        f: {m.name: m.direction for m in r.metrics if m.direction} for f, r in recs.items()
    }
    tolerances = {
        f: {m.name: Tol(*m.tolerance) for m in r.metrics if m.direction and m.tolerance}
        for f, r in recs.items()
    }
    instances = {f: r.instances for f, r in recs.items()}
    trials = {
        f: {m.name: (m.trials, m.unit == "fraction") for m in r.metrics if m.direction and m.trials}
        for f, r in recs.items()
    }
    text = (*KEY, "status", "success", "solved", "meets_task", "message")
    cases: dict = {}
    for p in csvs:
        try:
            df = pd.read_csv(p, dtype={c: str for c in text}, keep_default_na=False, na_values=[""])
        except (ValueError, pd.errors.ParserError) as e:
            raise InputError(
                f"'{p}' is not a readable CSV ({' '.join(str(e).split())[:200]})"
            ) from None
        df = complete_common_columns(df)  # an older run folder: its missing columns empty
        for c in text:
            if c in df:
                df[c] = df[c].fillna("").astype(str)
        metric_cols = [c for c in df.columns if c not in COMMON_COLUMNS and c != "traceback"]
        for c in metric_cols:  # numbers as numbers, bools as 1 / 0, anything else nan
            col = df[c].replace({"True": 1.0, "False": 0.0}) if df[c].dtype == object else df[c]
            df[c] = pd.to_numeric(col.astype(float) if col.dtype == bool else col, errors="coerce")
        num = {
            c: pd.to_numeric(df[c], errors="coerce") if c in df else pd.Series(np.nan, df.index)
            for c in (
                "solve_time_s",
                "solve_cpu_s",
                "solve_proc_cpu_s",
                "wall_time_s",
                "peak_rss_mb",
                "batch",
            )
        }
        # per case by positions (numpy): a pandas operation per case took ~20 ms each
        arr = {c: num[c].to_numpy(float) for c in num}
        status = df["status"].to_numpy(object)
        message = df["message"].to_numpy(object) if "message" in df else None
        verdicts = {c: df[c].to_numpy(object) == "True" for c in RATES if c in df}
        mets_arr = {c: df[c].to_numpy(float) for c in metric_cols}
        for key, idx in df.groupby(list(KEY), sort=False).indices.items():
            st = Counter(status[idx]).most_common()
            okm = status[idx] == "ok"
            ok = idx[okm]
            mets = {}
            for c, col in mets_arr.items():
                v = col[idx]
                v = v[~np.isnan(v)]
                mets[c] = float(np.median(v)) if len(v) else math.nan
            bad = [m for m in message[idx[~okm]]] if message is not None else []
            thread, proc = arr["solve_cpu_s"][ok], arr["solve_proc_cpu_s"][ok]
            kind = "process" if len(ok) and not np.isnan(proc).any() else "thread"
            cpu = proc if kind == "process" else thread
            wall = arr["solve_time_s"][ok]
            cases[tuple(key)] = CaseStats(
                n=len(idx),
                status=str(st[0][0]),
                statuses={str(k): int(v) for k, v in st},
                success_rate=_rate(verdicts.get("success"), idx),
                times=_finite(wall),
                metrics=mets,
                solved_rate=_rate(verdicts.get("solved"), idx),
                meets_task_rate=_rate(verdicts.get("meets_task"), idx),
                cpu_times=_finite(cpu),
                thread_times=_finite(thread),
                cpu_kind=kind,
                wall_median=_nanmedian(arr["wall_time_s"][idx]),
                peak_rss_mb=_nanmedian(arr["peak_rss_mb"][ok]),
                batch=_nanmedian(arr["batch"][ok]),
                failure=Counter(bad).most_common(1)[0][0] if len(bad) else "",
                best_share=_best_share(cpu, wall),
            )
    _peer_shares(cases)
    return Run(d, meta, cases, directions, tolerances, instances, _time_limits(Path(d)), trials)


def _peer_shares(cases: dict, near: int = PEERS) -> None:
    """Set each case's ``peer_share``: the median ``best_share`` of the ``near`` cases nearest
    in median wall time per call (itself included)."""
    keys = [k for k, c in cases.items() if math.isfinite(c.best_share) and len(c.times)]
    if not keys:
        return
    y = np.array([math.log(max(float(np.median(cases[k].times)), 1e-12)) for k in keys])
    share = np.array([cases[k].best_share for k in keys])
    order = np.argsort(y)
    w = min(near, len(keys))
    for rank, i in enumerate(order):
        lo = min(max(0, rank - w // 2), len(keys) - w)
        cases[keys[i]].peer_share = float(np.median(share[order[lo : lo + w]]))


# ---------------------------------------------------------------- comparing


def _fmt(v) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _status_text(c: CaseStats) -> str:
    if len(c.statuses) == 1:
        return c.status
    return ", ".join(f"{k}×{v}" for k, v in c.statuses.items())


def _value_change(
    k, kind: str, what: str, vb: float, vn: float, tol: Tol, better: str
) -> Change | None:
    """A directed value compared against its tolerance (None: within it)."""
    if math.isnan(vb) and math.isnan(vn):
        return None
    if math.isnan(vn) or math.isnan(vb):
        sev = "regression" if math.isnan(vn) else "improvement"
        note = "value missing" if math.isnan(vn) else "value now present"
        return Change(kind, sev, k, what, _fmt(vb), _fmt(vn), note)
    d = vn - vb
    allowed = tol.abs + tol.rel * abs(vb)
    if abs(d) <= allowed:
        return None
    worse = d > 0 if better == "lower" else d < 0
    return Change(
        kind,
        "regression" if worse else "improvement",
        k,
        what,
        _fmt(vb),
        _fmt(vn),
        f"Δ {d:+.3g}, tolerance ±{allowed:.3g} ({better} is better)",
    )


def compare_cases(
    k: tuple,
    b: CaseStats,
    n: CaseStats,
    directions: dict | None = None,
    tolerances: dict | None = None,
    time_limit: float | None = None,
    trials: dict | None = None,
) -> list[Change]:
    """The deterministic changes of one case (timing is judged over all cases together, and
    so are the metrics counted over clock-dependent trials: :func:`trial_tests`);
    ``directions``: metric -> "lower" | "higher" (the metrics to compare as quality, from
    run.json), ``tolerances``: metric -> Tol recorded in run.json, ``trials``: metric ->
    (the column holding its number of trials, is a fraction) (left to :func:`trial_tests`)."""
    directions, tolerances = directions or {}, tolerances or {}
    out: list[Change] = []
    near = (
        time_limit is not None
        and n.status == "timeout"
        and b.status == "ok"
        and b.wall_median > 0.5 * time_limit
    )
    if near:
        out.append(
            Change(
                "near_limit",
                "change",
                k,
                "near the time limit",
                _status_text(b),
                _status_text(n),
                f"base median {_fmt(b.wall_median)} s > half the {time_limit:g} s limit",
            )
        )
        return out  # a timeout has no answer: its missing metrics are not regressions
    if b.statuses != n.statuses:
        # more ok repeats: improvement; fewer, or one failure status turned into another: regression
        sev = "improvement" if n.statuses.get("ok", 0) > b.statuses.get("ok", 0) else "regression"
        out.append(Change("status", sev, k, "status", _status_text(b), _status_text(n)))
    elif b.failure != n.failure and b.status != "ok" and n.status != "skipped":
        out.append(
            Change(
                "status",
                "regression",
                k,
                "failure message",
                b.failure[:120],
                n.failure[:120],
                "fails with another message",
            )
        )
    for what in RATES:
        rb, rn = b.rate(what), n.rate(what)
        if math.isnan(rb) or math.isnan(rn) or abs(rn - rb) <= 1e-12:
            continue
        out.append(
            Change(
                what,
                "regression" if rn < rb else "improvement",
                k,
                what,
                f"{rb:.0%}",
                f"{rn:.0%}",
                f"over {b.n} / {n.n} repeats",
            )
        )
    for m in sorted(set(b.metrics) & set(n.metrics) & set(directions) - set(trials or {})):
        c = _value_change(
            k,
            "quality",
            m,
            b.metrics[m],
            n.metrics[m],
            tolerances.get(m) or tolerance(m),
            directions[m],
        )
        if c:
            out.append(c)
    if b.status == "ok" and n.status == "ok":
        c = _value_change(
            k, "memory", "peak_rss_mb", b.peak_rss_mb, n.peak_rss_mb, MEMORY_TOL, "lower"
        )
        if c and not (math.isnan(b.peak_rss_mb) or math.isnan(n.peak_rss_mb)):
            out.append(c)
    return out


def timing_input(
    b: CaseStats,
    n: CaseStats,
    hist: dict | None = None,
    level: dict | None = None,
    backend: str = "",
):
    """The timing gate's view of one case: (figure, noise.CaseTiming) or None when it is not
    timed in both runs. ``hist``: {figure: (σ, runs)} of its history; ``level``: {figure:
    (log level, m)}, the median of its last m nightlies up to the base run, on the base run's
    scale (bench/gate/history.py ``levels_for``), which then stands for the base run; ``backend``:
    the case's, its noise pool when its solve works off-thread."""
    fig = b.timing_figure(n)
    if fig == "cpu" and not (b.cpu_times and n.cpu_times):
        fig = "wall"  # one side has no CPU time (a run folder from before the column)
    tb, tn = b.sample(fig), n.sample(fig)
    mixed = fig == "cpu" and b.cpu_kind != n.cpu_kind
    if mixed:  # one run from before solve_proc_cpu_s: thread CPU time on both sides
        tb, tn = b.thread_times, n.thread_times
    yb, yn = noise.log_median(tb), noise.log_median(tn)
    if not (math.isfinite(yb) and math.isfinite(yn)):
        return None
    h = (hist or {}).get(fig, (math.nan, 0, math.nan))
    hs, hn, hdf = (*h, math.nan)[:3]
    se_b, m = noise.median_se(tb), 1
    lv = None if mixed else (level or {}).get(fig)
    if lv is not None and math.isfinite(lv[0]) and lv[1] >= 2 and math.isfinite(hs):
        yb, m = float(lv[0]), int(lv[1])
        se_b /= math.sqrt(m)
    # a solve whose work runs on threads it starts (thread CPU time well below the process's)
    # pools its noise with its own backend's cases: measured, qpalm's cases moved with a
    # spread of 0.094 in log between two nightlies of unchanged code, the others' 0.022
    off = fig == "cpu" and min(b.thread_share(), n.thread_share()) < OFF_THREAD
    group = f"off-thread {backend}" if off else ""
    return fig, noise.CaseTiming(
        yb,
        yn,
        se_b,
        noise.median_se(tn),
        hs,
        hn,
        m,
        group,
        hdf,
        min(len(tb), len(tn)),
    )


def _same_files(value):
    """Instance parameters with every file-backed definition (a dict with ``sha256``) keyed by
    its content, not its path: a run folder from another checkout names the same URDF by
    another absolute path."""
    if isinstance(value, dict):
        if "sha256" in value:
            return {k: _same_files(v) for k, v in value.items() if k not in ("urdf", "file")}
        return {k: _same_files(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_same_files(v) for v in value]
    return value


def definition_changes(base: Run, new: Run) -> dict:
    """{(family, instance): "param a → b, ..."} for instances whose resolved parameters differ
    between the two run.json records (both must record them)."""
    out = {}
    for fam, insts in new.instances.items():
        for inst, params in insts.items():
            old = base.instances.get(fam, {}).get(inst)
            if old is None or _same_files(old) == _same_files(params):
                continue
            keys = sorted(set(old) | set(params))
            diff = [
                f"{p} {json.dumps(old.get(p))} → {json.dumps(params.get(p))}"
                for p in keys
                if old.get(p) != params.get(p)
            ]
            out[(fam, inst)] = ", ".join(diff)
    return out


@dataclass
class Comparison:
    base: Run
    new: Run
    changes: list[Change]
    notes: list[str]
    matched: int
    drift: float = 0.0
    timing: dict = field(default_factory=dict)  # key -> (figure, noise.TimingVerdict)
    base_y: dict = field(default_factory=dict)  # key -> (log base time the gate used, runs)
    groups: list = field(default_factory=list)  # noise.GroupVerdict of every fitted group

    @property
    def regressions(self) -> list[Change]:
        return [c for c in self.changes if c.severity == "regression"]

    @property
    def regression(self) -> bool:
        return bool(self.regressions)

    def counts(self) -> dict:
        out = {s: 0 for s in ("regression", "improvement", "change", "not confirmed")}
        for c in self.changes:
            out[c.severity] = out.get(c.severity, 0) + 1
        return out

    def summary(self) -> str:
        """One line: the verdict and the counts by kind."""
        regs = Counter(c.kind for c in self.regressions)
        what = ", ".join(f"{v} {k}" for k, v in sorted(regs.items()))
        cnt = self.counts()
        return (
            f"{'REGRESSION' if self.regression else 'no regression'}: {self.matched} cases "
            f"matched, {cnt['regression']} regressions"
            + (f" ({what})" if what else "")
            + f", {cnt['improvement']} improvements, {cnt['not confirmed']} not confirmed, "
            f"drift × {math.exp(self.drift):.2f}"
        )

    def to_dict(self) -> dict:
        def side(r: Run) -> dict:
            return {
                "dir": str(r.dir),
                "run_id": r.meta.get("run_id", ""),
                "commit": r.meta.get("commit", ""),
                "date": r.meta.get("date", ""),
            }

        return {
            "base": side(self.base),
            "new": side(self.new),
            "matched_cases": self.matched,
            "regression": self.regression,
            "counts": self.counts(),
            "drift": math.exp(self.drift),
            "notes": self.notes,
            "changes": [asdict(c) | {"key": dict(zip(KEY, c.key))} for c in self.changes],
        }

    def to_markdown(self, heading: str = "#") -> str:
        b, n = self.base.meta, self.new.meta
        cnt = self.counts()
        lines = [
            f"{heading} Comparison `{b.get('run_id', self.base.dir.name)}` → "
            f"`{n.get('run_id', self.new.dir.name)}`",
            "",
            f"Base: `{self.base.dir}` (commit `{str(b.get('commit', ''))[:12]}`, "
            f"{b.get('date', '?')}); new: `{self.new.dir}` (commit "
            f"`{str(n.get('commit', ''))[:12]}`, {n.get('date', '?')}).",
            "",
            f"**{'REGRESSION' if self.regression else 'No regression'}**: "
            f"{self.matched} cases matched; {cnt['regression']} regressions, "
            f"{cnt['improvement']} improvements, {cnt['change']} other changes"
            + (
                f", {cnt['not confirmed']} timing changes not confirmed"
                if cnt["not confirmed"]
                else ""
            )
            + ".",
            "",
        ]
        for note in self.notes:
            lines.append(f"- {note}")
        if self.notes:
            lines.append("")
        titles = (
            ("regression", "Regressions"),
            ("improvement", "Improvements"),
            ("not confirmed", "Timing changes not confirmed"),
            ("change", "Other changes"),
        )
        for sev, title in titles:
            rows = [c for c in self.changes if c.severity == sev]
            if not rows:
                continue
            lines += [
                f"{heading}# {title}",
                "",
                "| family | instance | method | backend | settings | what | base | new | detail |",
                "|---|---|---|---|---|---|---|---|---|",
            ]
            for c in rows:
                cells = [*c.key, c.what, c.base, c.new, c.detail]
                lines.append("| " + " | ".join(str(x).replace("|", "\\|") for x in cells) + " |")
            lines.append("")
        grouped = [c for c in self.changes if c.kind == "group" and c.cases]
        if grouped:
            lines += [f"{heading}# Cases of the groups that moved", ""]
            for c in grouped:
                names = [" · ".join(k[1:4]) for k in c.cases]
                lines += [
                    f"- {c.what.split(': solve time')[0]} ({c.severity}): " + "; ".join(names),
                    "",
                ]
        if not self.changes:
            lines += ["Nothing changed beyond the tolerances.", ""]
        return "\n".join(lines)


def _time_limit(meta: dict) -> float | None:
    v = meta.get("time_limit")
    return float(v) if isinstance(v, (int, float)) and v > 0 else None


@dataclass
class TrialTest:
    """One clock-dependent count of a case in both runs: k of n trials (base, new)."""

    key: tuple
    metric: str
    kb: int
    nb: int
    kn: int
    nn: int
    worse: bool  # the new share is worse in the metric's direction
    beyond: bool  # and beyond the metric's tolerance
    vb: float
    vn: float
    p: float = 1.0  # two-sided Fisher exact p
    p_adj: float = 1.0  # Benjamini–Hochberg adjusted over all the comparison's tests


def trial_tests(
    k: tuple, b: CaseStats, n: CaseStats, directions: dict, tolerances: dict, trials: dict
) -> list[TrialTest]:
    """The case's changed clock-dependent counts (Metric.trials) as binomial comparisons:
    a fraction is k/n of the trials, a count is k; two-sided Fisher exact p of the 2×2 table
    (scipy.stats.fisher_exact). Unchanged or unmeasured ones are left out."""
    from scipy.stats import fisher_exact

    out = []
    for m, (col, frac) in sorted((trials or {}).items()):
        vb, vn = b.metrics.get(m, math.nan), n.metrics.get(m, math.nan)
        nb, nn = b.metrics.get(col, math.nan), n.metrics.get(col, math.nan)
        if not all(math.isfinite(x) for x in (vb, vn, nb, nn)) or nb < 1 or nn < 1:
            continue
        kb, kn = (round(vb * nb), round(vn * nn)) if frac else (round(vb), round(vn))
        kb, kn = min(max(kb, 0), int(nb)), min(max(kn, 0), int(nn))
        if kb * nn == kn * nb:
            continue
        up = kn / nn > kb / nb
        worse = up if directions.get(m) == "lower" else not up
        tol = tolerances.get(m) or tolerance(m)
        beyond = abs(vn - vb) > tol.abs + tol.rel * abs(vb)
        p = float(fisher_exact([[kb, int(nb) - kb], [kn, int(nn) - kn]])[1])
        out.append(TrialTest(k, m, kb, int(nb), kn, int(nn), worse, beyond, vb, vn, p))
    return out


def judge_trials(tests: list[TrialTest], fdr: float = noise.FDR) -> list[TrialTest]:
    """The tests significant at false-discovery rate ``fdr`` (Benjamini–Hochberg over all of
    them, bench/gate/noise.py) and beyond their metric's tolerance."""
    if not tests:
        return []
    adj = noise.bh_adjust(np.array([t.p for t in tests]))
    for t, a in zip(tests, adj):
        t.p_adj = float(a)
    return [t for t in tests if t.p_adj <= fdr and t.beyond]


def _method_params(meta: dict) -> dict:
    """family -> its methods' parameter defaults, from run.json (bench.registry.match_label)."""
    return {f: r.method_params for f, r in family_records(meta).items()}


def compare_runs(
    base_dir,
    new_dir,
    history: dict | None = None,
    fdr: float = noise.FDR,
    levels: dict | None = None,
    group_noise: dict | None = None,
) -> Comparison:
    """Compare two run folders (or loaded Runs). ``history``: {key: {figure: (σ, runs, df)}}, each
    case's spread over earlier nightlies on this machine (bench/gate/history.py ``noise_for``);
    ``fdr``: the timing gate's false-discovery rate (the nightly screens at a higher one and
    confirms what it flags); ``levels``: {key: {figure: (log level, m)}}, each case's median
    over its last m nightlies up to the base run (``levels_for``; the nightly's base);
    ``group_noise``: {group name: (σ, df, m)}, each group's run-to-run spread from history
    (``group_noise_for``)."""
    base, new = (
        base_dir if isinstance(base_dir, Run) else load_run(base_dir),
        new_dir if isinstance(new_dir, Run) else load_run(new_dir),
    )
    # labels of runs made before labels stated default values (issue 28) read as the new's
    base = replace(base, cases=align_labels(base.cases, new.cases, _method_params(new.meta)))
    history = history or {}
    levels = levels or {}
    changes: list[Change] = []
    notes: list[str] = []
    matched = sorted(set(base.cases) & set(new.cases))
    defs = definition_changes(base, new)
    directions = {
        f: new.directions.get(f) or base.directions.get(f) or {} for f in {k[0] for k in matched}
    }
    limit = _time_limit(new.meta)
    timed, figure = {}, {}
    tests: list[TrialTest] = []
    rate_changes: dict = {}  # key -> its verdict-rate changes (cases with clock-dependent counts)
    for k in matched:
        b, n = base.cases[k], new.cases[k]
        tols = new.tolerances.get(k[0]) or base.tolerances.get(k[0]) or {}
        tri = new.trials.get(k[0]) or base.trials.get(k[0]) or {}
        cs = compare_cases(k, b, n, directions[k[0]], tols, new.time_limits.get(k, limit), tri)
        if (k[0], k[1]) in defs:  # a changed definition: said so, never the algorithm's fault
            for c in cs:
                if c.severity == "regression":
                    c.severity, c.detail = "change", (c.detail + "; instance definition changed")
        elif tri:
            tests += trial_tests(k, b, n, directions[k[0]], tols, tri)
            rate_changes[k] = [c for c in cs if c.kind in RATES]
            cs = [c for c in cs if c.kind not in RATES]
        changes += cs
        ti = timing_input(b, n, history.get(k), levels.get(k), backend=k[3])
        if ti is not None and (k[0], k[1]) not in defs:
            figure[k], timed[k] = ti
    significant = judge_trials(tests)
    regressed = {t.key for t in significant if t.worse}
    for t in significant:
        changes.append(
            Change(
                "quality",
                "regression" if t.worse else "improvement",
                t.key,
                t.metric,
                _fmt(t.vb),
                _fmt(t.vn),
                f"{t.kb}/{t.nb} → {t.kn}/{t.nn} trials, Fisher exact test, BH-adjusted p "
                f"{t.p_adj:.2g} over the {len(tests)} changed clock-dependent counts",
                clock=True,
            )
        )
    for k, cs in rate_changes.items():  # a verdict moved by counts within their noise: a change
        for c in cs:
            if c.severity == "regression" and k not in regressed:
                c.severity = "change"
                c.detail += "; its clock-dependent counts moved within their binomial noise"
        changes += cs
    jd = noise.judge(timed, fdr=fdr, group_noise=group_noise)
    d, verdicts = jd.drift, jd.cases
    changes += group_changes(jd, figure, timed)
    for k, v in verdicts.items():
        if not v.severity:
            continue
        fig, c = figure[k], timed[k]
        lvl = f", base: median of {c.base_runs} nightlies" if c.base_runs > 1 else ""
        grp = f", its groups × {v.group_ratio:.2f}" if abs(v.group_ratio - 1) >= 0.005 else ""
        changes.append(
            Change(
                "timing",
                v.severity,
                k,
                f"solve {'CPU' if fig == 'cpu' else 'wall'} time median",
                _fmt(math.exp(c.y_base)),
                _fmt(math.exp(c.y_new)),
                f"× {v.ratio:.2f} on its own, after the drift{' and its groups' if grp else ''} "
                f"(× {v.raw_ratio:.2f} measured{grp}{lvl}), σ {v.sigma:.3f} ({v.source}, "
                f"{_df(v.df)}), BH-adjusted p {v.p_adj:.2g}",
            )
        )
    for (fam, inst), what in sorted(defs.items()):
        n_cases = sum(1 for k in matched if k[0] == fam and k[1] == inst)
        changes.append(
            Change(
                "definition",
                "change",
                (fam, inst, "*", "*", "*"),
                "instance definition changed",
                "",
                "",
                f"{what} ({n_cases} cases: their changes are listed as changes, not regressions)",
            )
        )
    for k in sorted(set(new.cases) - set(base.cases)):
        c = new.cases[k]
        changes.append(
            Change(
                "added",
                "change",
                k,
                "case added",
                "",
                _status_text(c),
                f"success {c.success_rate:.0%}",
            )
        )
    for k in sorted(set(base.cases) - set(new.cases)):
        c = base.cases[k]
        sev = "regression" if c.success_rate > 0 else "change"
        changes.append(
            Change(
                "gone",
                sev,
                k,
                "case gone",
                _status_text(c),
                "",
                f"was successful in {c.success_rate:.0%} of repeats"
                if sev == "regression"
                else "was not successful",
            )
        )
    notes += _notes(base, new, d, verdicts, figure, directions, fdr, jd)
    lv = Counter(c.base_runs for c in timed.values() if c.base_runs > 1)
    if lv:
        notes.append(
            f"timing base: for {sum(lv.values())} cases the median of their last "
            + " or ".join(str(m) for m in sorted(lv))
            + " nightlies up to the baseline (drift-corrected, on the baseline's scale), "
            "instead of the baseline run alone"
        )
    return Comparison(
        base,
        new,
        changes,
        notes,
        len(matched),
        d,
        {k: (figure[k], v) for k, v in verdicts.items()},
        {k: (c.y_base, c.base_runs) for k, c in timed.items()},
        jd.groups,
    )


def _df(df: float) -> str:
    return "normal" if not math.isfinite(df) else f"t with {df:.1f} df"


def _case_name(k: tuple, group) -> str:
    """A member case named by the key columns its group does not fix."""
    return " · ".join(x for x, g in zip(k, group.key) if g == "*")


def group_changes(jd, figure: dict, timed: dict) -> list[Change]:
    """One change per group found slower or faster (noise.Judgement.groups), its cases
    listed."""
    out = []
    for gv in jd.groups:
        if not gv.severity:
            continue
        g = gv.group
        lo, hi = gv.ci()
        figs = Counter(figure.get(k, "wall") for k in g.cases)
        out.append(
            Change(
                "group",
                gv.severity,
                tuple(g.key),
                f"{g.factor} {g.label}: solve time of its {len(g.cases)} cases",
                "",
                f"× {gv.ratio:.2f}",
                f"× {gv.ratio:.2f} over its {len(g.cases)} cases (95 % CI × {lo:.2f}–× {hi:.2f}) "
                f"after the drift and the coarser groups, σ {gv.sigma:.3f} ({gv.source}, "
                f"{_df(gv.df)}), BH-adjusted p {gv.p_adj:.2g} over the {len(jd.groups)} groups; "
                + ", ".join(f"{v} on {f} time" for f, v in sorted(figs.items())),
                cases=[list(k) for k in g.cases],
            )
        )
    return out


def _cpu_kinds(base: Run, new: Run, figure: dict) -> str:
    """Which CPU time the cases judged on CPU time used: process (both runs recorded it) or
    thread."""
    kinds = Counter(
        "process" if base.cases[k].cpu_kind == new.cases[k].cpu_kind == "process" else "thread"
        for k, f in figure.items()
        if f == "cpu" and k in base.cases and k in new.cases
    )
    return ", ".join(f"{v} {k}" for k, v in kinds.most_common()) or "none"


def _notes(
    base: Run,
    new: Run,
    d: float,
    verdicts: dict,
    figure: dict,
    directions: dict,
    fdr: float,
    jd=None,
) -> list[str]:
    from ..metadata import same_machine

    notes = []
    mb, mn = base.meta.get("machine", {}), new.meta.get("machine", {})
    if mb and mn and not same_machine(mb, mn):
        notes.append(
            f"different machines ({mb.get('hostname')}, {mb.get('cpu')} vs "
            f"{mn.get('hostname')}, {mn.get('cpu')}): timing changes are unreliable"
        )
    eb, en = (
        (base.meta.get("executor"), base.meta.get("workers")),
        (new.meta.get("executor"), new.meta.get("workers")),
    )
    if all(eb) and all(en) and eb != en:
        notes.append(f"different executors ({eb[0]} × {eb[1]} vs {en[0]} × {en[1]})")
    for r, side in ((base, "base"), (new, "new")):
        if r.meta.get("planted_slowdown"):
            notes.append(f"the {side} run has a planted slowdown: {r.meta['planted_slowdown']}")
    vb, vn = base.meta.get("versions", {}) or {}, new.meta.get("versions", {}) or {}
    moved = [
        f"{p} {vb.get(p) or '—'} → {vn.get(p) or '—'}"
        for p in sorted(set(vb) | set(vn))
        if (vb.get(p) or "") != (vn.get(p) or "")
    ]
    if moved:
        notes.append("versions changed: " + ", ".join(moved))
    src = Counter(
        v.source.split(" of ")[0] if v.source.startswith("history") else v.source
        for v in verdicts.values()
    )
    figs = Counter(figure.values())
    factors = Counter(gv.group.factor for gv in (jd.groups if jd is not None else []))
    notes.append(
        f"timing: {len(verdicts)} cases timed in both runs ({figs.get('cpu', 0)} on CPU time "
        f"({_cpu_kinds(base, new, figure)}), {figs.get('wall', 0)} on wall time); run-wide "
        f"drift × {math.exp(d):.3f} and the effects of "
        + (", ".join(f"{v} {f} groups" for f, v in factors.items()) or "no group")
        + " (≥ 5 cases each) fitted robustly and removed (bench/gate/groups.py); each group "
        "tested, then each case's residual; noise from "
        + ", ".join(f"{s} ({v})" for s, v in src.most_common())
        + f"; flagged when significantly beyond × {noise.MIN_FACTOR:g} (a minimum-effect "
        f"test) with the false-discovery rate controlled at {fdr:g} once over the groups and "
        "once over the cases, both directions (Benjamini–Hochberg, Student-t with the degrees "
        "of freedom of each σ's source; docs/gate.md)"
    )
    undeclared = sorted(f for f, dd in directions.items() if not dd)
    if undeclared:
        notes.append(
            "no metric directions recorded in either run.json for "
            + ", ".join(undeclared)
            + ": quality metrics not compared there (status, success and timing only)"
        )
    notes.append(
        "quality metrics: those run.json declares with a direction, each against the "
        "tolerance recorded with it; peak_rss_mb against "
        f"{MEMORY_TOL.abs:g} MiB + {MEMORY_TOL.rel:.0%}"
    )
    return notes
