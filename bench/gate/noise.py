"""How much a case's solve time moves between runs of unchanged code, and whether a change is
beyond it: the statistics behind ``compare``'s timing gate (docs/architecture.md, "compare").

Per case, y = log(median solve time over the repeats). Between a base run and a new run:

0. **Base.** y_base is the base run's, or, in the nightly when the history holds them, the
   median of the case's drift-corrected log medians over the last nightlies up to the base
   run (bench/gate/history.py ``levels_for``, on the base run's scale): one slow or fast baseline
   night no longer decides a case.
1. **Drift.** The run-wide drift D = median over every case timed in both of (y_new − y_base)
   (the machine was busier that night, the CPU clock lower) is removed: r = y_new − y_base − D.
2. **Noise.** The spread of r under unchanged code, per case:
   - from the case's *history* (earlier nightlies on the same machine, bench/gate/history.py) when
     it has at least :data:`MIN_HISTORY` points: the robust spread (1.4826 · MAD) of its past
     drift-corrected y, shrunk towards the pooled spread of cases of the same time scale with
     the weight of :data:`PRIOR_RUNS` runs (few points give a poor spread), times √2 (both runs
     carry it; √(1 + π/(2m)) when the base is the median of m nightlies);
   - else from this comparison: the robust spread of r over the :data:`NEIGHBOURS` cases
     nearest in time scale (a microsecond solve is noisier than a one-second one);
   - never below the case's own repeat scatter (standard error of both medians) nor
     :data:`SIGMA_FLOOR`.
3. **Test.** p = P(T > r/σ), T Student-t with :data:`T_DF` degrees of freedom (heavier tails
   than a normal: a neighbour's burst during a case's repeats happens); the
   Benjamini–Hochberg procedure (``scipy.stats.false_discovery_control``) over every timed
   case controls the false-discovery rate at :data:`FDR` for slowdowns and for speedups apart.
   A change counts only when it is also at least :data:`MIN_FACTOR` after the drift.

Steps over history (:func:`established_steps`): the change point of each case's series
(bench/gate/changepoints.py) and a test of the step's size against the case's noise, across cases
with the same false-discovery control: a slowdown too small for one night is reported once it
has persisted over :data:`STEP_MIN_AFTER` nightlies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_FACTOR = 1.10  # a timing change smaller than 10 % (after the drift) is never flagged
FDR = 0.01  # Benjamini–Hochberg false-discovery rate over all timed cases (compare)
SCREEN_FDR = 0.05  # the nightly's first pass: what it flags is re-run and must be confirmed
T_DF = 5  # degrees of freedom of the Student-t reference distribution
SIGMA_FLOOR = 0.01  # no case is assumed steadier than 1 % between runs
NEIGHBOURS = 100  # cases nearest in time scale that pool their spread (no history)
MIN_CASES = 12  # fewer matched cases: the spread comes from the repeats alone
MIN_HISTORY = 3  # earlier nightlies a case needs before its own spread is used
PRIOR_RUNS = 4.0  # weight, in runs, of the pooled spread in a case's history spread
STEP_MIN_AFTER = 2  # nightlies after a step before it counts as established
MAD_K = 1.4826  # MAD → σ for normal data


def robust_sigma(x) -> float:
    """1.4826 · median absolute deviation (NaN for fewer than two values)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return math.nan
    return float(MAD_K * np.median(np.abs(x - np.median(x))))


def log_median(times) -> float:
    """log of the median of the positive finite times (NaN if none)."""
    t = np.asarray(times, float)
    t = t[np.isfinite(t) & (t > 0)]
    return float(np.log(np.median(t))) if len(t) else math.nan


def median_se(times) -> float:
    """Standard error of log(median) from the repeats: 1.2533 · σ_log / √n (0 for n < 3)."""
    t = np.asarray(times, float)
    t = t[np.isfinite(t) & (t > 0)]
    if len(t) < 3:
        return 0.0
    return float(1.2533 * robust_sigma(np.log(t)) / math.sqrt(len(t)))


@dataclass(frozen=True)
class CaseTiming:
    """One case in both runs: log medians, repeat standard errors, and its history spread."""

    y_base: float
    y_new: float
    se_base: float = 0.0
    se_new: float = 0.0
    hist_sigma: float = math.nan  # robust spread of its past drift-corrected log medians
    hist_n: int = 0  # past runs behind hist_sigma
    base_runs: int = 1  # runs behind y_base: 1 the base run, m > 1 the median of m nightlies
    group: str = ""  # noise pool: "" (solves on the calling thread), else its own (see below)


@dataclass(frozen=True)
class TimingVerdict:
    """The timing gate's answer for one case."""

    ratio: float  # new / base median, drift removed
    raw_ratio: float  # new / base median as measured
    sigma: float  # σ of the drift-corrected log ratio
    source: str  # where σ came from
    p: float  # one-sided p-value in the direction of the change
    p_adj: float  # Benjamini–Hochberg adjusted
    severity: str  # "regression" | "improvement" | ""


def drift(cases: dict) -> float:
    """Run-wide drift: median of y_new − y_base over the cases timed in both (0 if none)."""
    d = [c.y_new - c.y_base for c in cases.values() if math.isfinite(c.y_new - c.y_base)]
    return float(np.median(d)) if d else 0.0


def scale_sigmas(cases: dict, d: float) -> dict:
    """σ of the drift-corrected log ratio per case from the :data:`NEIGHBOURS` cases nearest in
    time scale (log base median) within its noise pool (``CaseTiming.group``: a solve that runs
    on threads it starts is exposed to the scheduler and pools with its own backend's cases;
    a pool of fewer than :data:`MIN_CASES` joins the main one); {} when fewer than
    :data:`MIN_CASES` cases in all."""
    keys = [k for k, c in cases.items() if math.isfinite(c.y_new - c.y_base)]
    if len(keys) < MIN_CASES:
        return {}
    pools: dict = {}
    for k in keys:
        pools.setdefault(cases[k].group, []).append(k)
    small = [g for g, ks in pools.items() if g and len(ks) < MIN_CASES]
    for g in small:
        pools.setdefault("", []).extend(pools.pop(g))
    out = {}
    for ks in pools.values():
        out.update(_scale_sigmas(cases, ks, d))
    return out


def _scale_sigmas(cases: dict, keys: list, d: float) -> dict:
    if len(keys) < 2:
        return {}
    yb = np.array([cases[k].y_base for k in keys])
    r = np.array([cases[k].y_new - cases[k].y_base - d for k in keys])
    order = np.argsort(yb)
    w = min(NEIGHBOURS, len(keys))
    out = {}
    for rank, i in enumerate(order):
        lo = min(max(0, rank - w // 2), len(keys) - w)
        near = order[lo : lo + w]
        out[keys[i]] = robust_sigma(r[near])
    return out


def history_sigma(series, pooled: float) -> tuple[float, int]:
    """(σ of one run's drift-corrected log median, runs behind it) from a case's past series,
    shrunk towards ``pooled`` (the same σ over cases of its time scale) with the weight of
    :data:`PRIOR_RUNS` runs; (NaN, n) below :data:`MIN_HISTORY` runs."""
    y = np.asarray(series, float)
    y = y[np.isfinite(y)]
    n = len(y)
    if n < MIN_HISTORY:
        return math.nan, n
    s = robust_sigma(y)
    if not math.isfinite(pooled):
        return s, n
    s2 = ((n - 1) * s * s + PRIOR_RUNS * pooled * pooled) / (n - 1 + PRIOR_RUNS)
    return math.sqrt(s2), n


def _t_sf(z: np.ndarray) -> np.ndarray:
    from scipy.stats import t

    return t.sf(z, T_DF)


def bh_adjust(p) -> np.ndarray:
    """Benjamini–Hochberg adjusted p-values (scipy.stats.false_discovery_control)."""
    from scipy.stats import false_discovery_control

    p = np.asarray(p, float)
    if not len(p):
        return p
    return false_discovery_control(np.clip(p, 0.0, 1.0), method="bh")


def judge(cases: dict, d: float | None = None, fdr: float = FDR) -> tuple[float, dict]:
    """(drift, {key: TimingVerdict}) for the cases timed in both runs (see module doc);
    ``fdr``: the false-discovery rate (:data:`FDR`, or :data:`SCREEN_FDR` for a first pass
    that a confirmation follows)."""
    d = drift(cases) if d is None else d
    scale = scale_sigmas(cases, d)
    keys = [k for k, c in cases.items() if math.isfinite(c.y_new - c.y_base)]
    r = np.array([cases[k].y_new - cases[k].y_base - d for k in keys])
    sig, src = [], []
    for k in keys:
        c = cases[k]
        rep = math.hypot(c.se_base, c.se_new)
        if math.isfinite(c.hist_sigma):
            # the new run carries σ², the base σ² (one run) or (π/2)·σ²/m (a median of m)
            base_var = 1.0 if c.base_runs <= 1 else (math.pi / 2.0) / c.base_runs
            s = c.hist_sigma * math.sqrt(1.0 + base_var)
            where = f"history of {c.hist_n} runs"
        elif math.isfinite(scale.get(k, math.nan)):
            s, where = scale[k], "spread of cases of its time scale"
        else:
            s, where = 0.0, "repeats"
        if rep > s:
            s, where = rep, "repeats"
        if s < SIGMA_FLOOR:
            s, where = SIGMA_FLOOR, f"floor {SIGMA_FLOOR:g}"
        sig.append(s)
        src.append(where)
    sig = np.array(sig)
    z = r / sig if len(keys) else np.zeros(0)
    p_up, p_down = _t_sf(z), _t_sf(-z)
    a_up, a_down = bh_adjust(p_up), bh_adjust(p_down)
    out = {}
    for i, k in enumerate(keys):
        up = r[i] > 0
        p, pa = (p_up[i], a_up[i]) if up else (p_down[i], a_down[i])
        ratio = math.exp(r[i])
        big = ratio >= MIN_FACTOR if up else ratio <= 1.0 / MIN_FACTOR
        sev = ("regression" if up else "improvement") if big and pa <= fdr else ""
        raw = math.exp(cases[k].y_new - cases[k].y_base)
        out[k] = TimingVerdict(ratio, raw, float(sig[i]), src[i], float(p), float(pa), sev)
    return d, out


# ---------------------------------------------------------------- history: run drifts, steps


def run_drifts(table: dict) -> dict:
    """Drift of each run against the typical run: ``table`` {case: {run: y}} → {run: d_r},
    d_r = median over cases of (y_case,run − median over runs of y_case) (one pass of a
    median polish; 0 for a run with no case)."""
    dev: dict = {}
    for runs in table.values():
        ys = [y for y in runs.values() if math.isfinite(y)]
        if len(ys) < 2:
            continue
        m = float(np.median(ys))
        for run, y in runs.items():
            if math.isfinite(y):
                dev.setdefault(run, []).append(y - m)
    return {run: float(np.median(v)) for run, v in dev.items()}


@dataclass(frozen=True)
class Step:
    """An established change of level in one case's series."""

    index: int  # position of the first point after the step
    factor: float  # exp(median after − median before)
    z: float  # the weakest nightly after the step, in standard errors beyond level × MIN_FACTOR
    p_adj: float
    n_before: int
    n_after: int


def _median_var(n: int) -> float:
    """Variance of the median of n normal points over σ²/n: 1 for n ≤ 2 (the mean), π/2
    beyond (its large-n value, an upper bound for small n)."""
    return 1.0 if n <= 2 else math.pi / 2.0


def established_steps(series: dict, pooled: dict | None = None, floor: dict | None = None) -> dict:
    """The upward or downward steps established at the end of each series: ``series``
    {key: drift-corrected log medians, oldest first, the current run last}. A step is the
    last change point (bench/gate/changepoints.py) that has at least :data:`STEP_MIN_AFTER` points
    after it (and :data:`MIN_HISTORY` before), whose size is ≥ :data:`MIN_FACTOR` and
    significant for every nightly after it: each nightly beyond the level before by more than
    :data:`MIN_FACTOR` (a minimum-effect test), in units of the error of one nightly and of
    that level, σ·√(1 + v/n_before) (v: :func:`_median_var`); the weakest one decides, the
    p-value is that of all of them, Benjamini–Hochberg over the keys at :data:`FDR`. σ is the pre-step spread (shrunk towards ``pooled``), never below the
    case's own repeat scatter (``floor``: {key: standard error of one run's log median}) nor
    :data:`SIGMA_FLOOR`: three tight nightlies before a step say little of a case whose
    repeats scatter by 15 %."""
    from .changepoints import change_points

    pooled = pooled or {}
    floor = floor or {}
    cand = {}
    for k, ys in series.items():
        y = np.asarray(ys, float)
        y = y[np.isfinite(y)]
        if len(y) < MIN_HISTORY + STEP_MIN_AFTER:
            continue
        # the spread for locating change points: from successive differences, which a step
        # barely moves (a spread around one median would count the step as noise)
        s0 = robust_sigma(np.diff(y)) / math.sqrt(2.0)
        if not math.isfinite(s0):
            continue
        cps = [c for c in change_points(y, max(s0, SIGMA_FLOOR)) if len(y) - c >= STEP_MIN_AFTER]
        if not cps:
            continue
        cp = cps[-1]  # the last change with enough nightlies after it
        nb, na = cp, len(y) - cp
        if nb < MIN_HISTORY or na < STEP_MIN_AFTER:
            continue
        sb, _ = history_sigma(y[:cp], pooled.get(k, math.nan))
        fl = floor.get(k, 0.0)
        s = max(sb if math.isfinite(sb) else s0, fl if math.isfinite(fl) else 0.0, SIGMA_FLOOR)
        before = float(np.median(y[:cp]))
        step = float(np.median(y[cp:]) - before)
        # every nightly after the step must be beyond the level before it, judged with the
        # error of that level too (it is the median of a few nightlies): the weakest one
        # decides, and the p-value is that of all of them
        # and beyond MIN_FACTOR, not just beyond that level (a minimum-effect test, as the
        # nightly's confirmation: a persistent shift of about 10 % is what unchanged code
        # shows between processes)
        err = s * math.sqrt(1.0 + _median_var(nb) / nb)
        if step > 0:
            z = float((y[cp:] - before - math.log(MIN_FACTOR)).min() / err)
        else:
            z = float((before - y[cp:] - math.log(MIN_FACTOR)).min() / err)
        cand[k] = (cp, step, z, nb, na)
    if not cand:
        return {}
    keys = list(cand)
    p = np.array([float(_t_sf(np.array([cand[k][2]]))[0]) ** cand[k][4] for k in keys])
    adj = bh_adjust(p)
    out = {}
    for k, pa in zip(keys, adj):
        cp, step, z, nb, na = cand[k]
        factor = math.exp(step)
        if z > 0 and pa <= FDR and (factor >= MIN_FACTOR or factor <= 1 / MIN_FACTOR):
            out[k] = Step(cp, factor, z, float(pa), nb, na)
    return out
