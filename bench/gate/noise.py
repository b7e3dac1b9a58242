"""How much a solve time moves between runs of unchanged code, and whether a change is beyond
it: the statistics behind the timing gate (docs/gate.md says each choice and why).

Per case, y = log(median solve time over its repeats); r = y_new − y_base, where y_base is the
base run's, or in the nightly the median of the case's last m drift-corrected nightlies
(bench/gate/history.py ``levels_for``).

1. **Groups first** (bench/gate/groups.py): r = drift + the effects of the case's groups
   (backend, method, family, backend × family, instance) + a residual, fitted robustly. Each
   group's effect is tested (:func:`judge`): a group found slower is one regression.
2. **Noise of a case** (σ of its residual, with the degrees of freedom of where it came from):
   its *history* (earlier nightlies): the standard deviation of its drift-corrected log
   medians, moderated towards the pooled spread of cases of its time scale with
   :data:`PRIOR_DF` degrees of freedom (Smyth's moderated variance), times √(1 + v_m) (the
   new run carries σ², a base that is the median of m nightlies v_m·σ², v_m the exact
   variance of a median of m normal points, :func:`median_var`); else the MAD of the
   residuals of the :data:`NEIGHBOURS` cases nearest in time scale (small-sample consistent,
   :func:`mad_sigma`, with the MAD's 37 % efficiency in its degrees of freedom); never below
   the case's repeat scatter (a floor: it raises σ, the source's degrees of freedom stay)
   nor :data:`SIGMA_FLOOR`.
3. **Test**: a minimum-effect test, H0 |change| ≤ log :data:`MIN_FACTOR` (a change under 10 %
   is never flagged, and group drifts of that size are what unchanged code shows), Student-t
   with the degrees of freedom of σ combined with the noise's own tails (:func:`tail_df`,
   fitted to the comparison's standardised residuals);
   Benjamini–Hochberg once over every tested case, both directions together (and once over
   the groups).

Steps over history (:func:`established_steps`): the last :data:`STEP_MIN_AFTER` nightlies
against the level of the nightlies before them — a split fixed in advance, so nothing is
chosen on the data being tested.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .robust import mad_df, mad_sigma, median_var

MIN_FACTOR = 1.10  # a timing change smaller than 10 % (after drift and groups) is never flagged
FDR = 0.01  # Benjamini–Hochberg false-discovery rate (compare)
SCREEN_FDR = 0.05  # the nightly's first pass: what it flags is re-run and must be confirmed
TAIL_DF_RANGE = (3.0, 200.0)  # the tails' degrees of freedom fitted to a comparison's residuals
MIN_TAIL_POINTS = 50  # fewer standardised residuals: tails of Student-t(TAIL_DF_DEFAULT)
TAIL_DF_DEFAULT = 5.0
SIGMA_FLOOR = 0.01  # no case is assumed steadier than 1 % between runs
NEIGHBOURS = 100  # cases nearest in time scale that pool their spread (no history)
MIN_CASES = 12  # fewer matched cases: the spread comes from the repeats alone
MIN_HISTORY = 3  # earlier nightlies a case needs before its own spread is used
PRIOR_DF = 4.0  # degrees of freedom of the pooled spread in a case's moderated spread
STEP_MIN_AFTER = 2  # nightlies after a step before it counts as established
STEP_WINDOW = 10  # nightlies before them that give the level a step is measured from


def tail_df(z) -> float:
    """Degrees of freedom of the Student-t whose quantiles fit standardised residuals ``z``:
    ν with t.ppf(0.95, ν)/t.ppf(0.75, ν) = q₀.₉/q₀.₅ of |z| (a quantile match, so up to a
    tenth of the cases that really moved do not make the reference heavier), within
    :data:`TAIL_DF_RANGE`; :data:`TAIL_DF_DEFAULT` below :data:`MIN_TAIL_POINTS` points. The
    tails of a timing's noise (a neighbour's burst during one run) are measured on the
    comparison itself: normal-looking residuals give a normal-like reference, heavy ones a
    heavy one."""
    from scipy.optimize import brentq
    from scipy.stats import t

    z = np.abs(np.asarray(z, float))
    z = z[np.isfinite(z)]
    if len(z) < MIN_TAIL_POINTS:
        return TAIL_DF_DEFAULT
    q50, q90 = np.quantile(z, [0.5, 0.9])
    if not q50 > 0:
        return TAIL_DF_DEFAULT
    ratio = float(q90 / q50)
    lo, hi = TAIL_DF_RANGE

    def gap(nu: float) -> float:
        return float(t.ppf(0.95, nu) / t.ppf(0.75, nu)) - ratio

    if gap(hi) >= 0:  # as light as a normal or lighter
        return hi
    if gap(lo) <= 0:
        return lo
    return float(brentq(gap, lo, hi, xtol=1e-3))


def noise_tails(fitted: float, sigma_dfs) -> float:
    """The noise's own tails, ν_e, from the tails ``fitted`` to residuals standardised by
    estimated σ's with ``sigma_dfs`` degrees of freedom: 1/ν_e = 1/ν_fit − median 1/ν_σ (the
    excess kurtoses add), ∞ when nothing is left."""
    inv = [1.0 / d for d in sigma_dfs if d and math.isfinite(d)]
    left = 1.0 / fitted - (float(np.median(inv)) if inv else 0.0)
    return 1.0 / left if left > 1e-9 else math.inf


def combine_df(*dfs: float) -> float:
    """Degrees of freedom of a t whose heavy tails come from several sources:
    1/ν = Σ 1/ν_i (the excess kurtoses of the sources add, to first order)."""
    inv = sum(1.0 / d for d in dfs if d and math.isfinite(d))
    return 1.0 / inv if inv > 0 else math.inf


def log_median(times) -> float:
    """log of the median of the positive finite times (NaN if none)."""
    t = np.asarray(times, float)
    t = t[np.isfinite(t) & (t > 0)]
    return float(np.log(np.median(t))) if len(t) else math.nan


def median_se(times) -> float:
    """Standard error of log(median) from the repeats: σ̂_log · √v_n (v_n the variance of a
    median of n normal points, σ̂ the small-sample consistent MAD); 0 for n < 3."""
    t = np.asarray(times, float)
    t = t[np.isfinite(t) & (t > 0)]
    if len(t) < 3:
        return 0.0
    return float(mad_sigma(np.log(t)) * math.sqrt(median_var(len(t))))


@dataclass(frozen=True)
class CaseTiming:
    """One case in both runs: log medians, repeat standard errors, and its history spread."""

    y_base: float
    y_new: float
    se_base: float = 0.0
    se_new: float = 0.0
    hist_sigma: float = math.nan  # moderated spread of one run's drift-corrected log median
    hist_n: int = 0  # past runs behind hist_sigma
    base_runs: int = 1  # runs behind y_base: 1 the base run, m > 1 the median of m nightlies
    group: str = ""  # noise pool: "" (solves on the calling thread), else its own
    hist_df: float = math.nan  # degrees of freedom of hist_sigma
    n_repeats: int = 0  # repeats behind the smaller of the two medians (df of se)


@dataclass(frozen=True)
class TimingVerdict:
    """The timing gate's answer for one case (on its residual after drift and groups)."""

    ratio: float  # residual ratio: new / base after the drift and the case's group effects
    raw_ratio: float  # new / base median as measured
    sigma: float  # σ of the residual log ratio
    source: str  # where σ came from
    p: float  # minimum-effect p-value (two-sided)
    p_adj: float  # Benjamini–Hochberg adjusted over every tested case
    severity: str  # "regression" | "improvement" | ""
    df: float = math.inf
    group_ratio: float = 1.0  # exp(Σ of its groups' effects)


@dataclass(frozen=True)
class GroupVerdict:
    """The gate's answer for one group of cases (bench/gate/groups.py)."""

    group: object  # groups.Group
    effect: float  # log ratio beyond the drift and the coarser groups
    se: float  # its standard error from this comparison's fit
    sigma: float  # the σ it is tested against (se, and the group's own history)
    df: float
    p: float
    p_adj: float
    severity: str
    source: str = "this comparison"

    @property
    def ratio(self) -> float:
        return math.exp(self.effect)

    def ci(self, level: float = 0.95) -> tuple[float, float]:
        """Confidence interval of the ratio (Student-t with :attr:`df`)."""
        from scipy.stats import t

        q = float(t.ppf(0.5 + level / 2.0, self.df)) if math.isfinite(self.df) else 1.96
        return math.exp(self.effect - q * self.sigma), math.exp(self.effect + q * self.sigma)


@dataclass
class Judgement:
    """:func:`judge`'s answer: the drift, each case's verdict, each group's, and the fit."""

    drift: float
    cases: dict = field(default_factory=dict)  # key -> TimingVerdict
    groups: list = field(default_factory=list)  # GroupVerdict, in groups.FACTORS order
    fit: object = None  # groups.GroupFit
    tail_df: float = math.inf  # the tails of the cases' standardised residuals (tail_df)

    def flagged_groups(self, severity: str = "regression") -> list:
        return [g for g in self.groups if g.severity == severity]


def drift(cases: dict) -> float:
    """Run-wide drift: median of y_new − y_base over the cases timed in both (0 if none)."""
    d = [c.y_new - c.y_base for c in cases.values() if math.isfinite(c.y_new - c.y_base)]
    return float(np.median(d)) if d else 0.0


def scale_sigmas(values: dict, cases: dict) -> dict:
    """{key: (σ, df)} of ``values`` {key: residual} from the :data:`NEIGHBOURS` cases nearest
    in time scale (log base median) within its noise pool (``CaseTiming.group``: a solve that
    runs on threads it starts pools with its own backend's cases; a pool of fewer than
    :data:`MIN_CASES` joins the main one); {} when fewer than :data:`MIN_CASES` cases."""
    keys = [k for k in values if math.isfinite(values[k])]
    if len(keys) < MIN_CASES:
        return {}
    pools: dict = {}
    for k in keys:
        pools.setdefault(cases[k].group, []).append(k)
    for g in [g for g, ks in pools.items() if g and len(ks) < MIN_CASES]:
        pools.setdefault("", []).extend(pools.pop(g))
    out = {}
    for ks in pools.values():
        if len(ks) < 2:
            continue
        yb = np.array([cases[k].y_base for k in ks])
        r = np.array([values[k] for k in ks])
        order = np.argsort(yb)
        w = min(NEIGHBOURS, len(ks))
        for rank, i in enumerate(order):
            lo = min(max(0, rank - w // 2), len(ks) - w)
            out[ks[i]] = (mad_sigma(r[order[lo : lo + w]]), mad_df(w))
    return out


def history_sigma(series, pooled: float = math.nan) -> tuple[float, int, float]:
    """(σ of one run's drift-corrected log median, runs behind it, degrees of freedom) from a
    case's past series: its standard deviation (n − 1 df) moderated towards ``pooled`` (the
    same σ over cases of its time scale) with :data:`PRIOR_DF` df, s̃² = ((n−1)s² +
    d₀s₀²)/(n − 1 + d₀) on n − 1 + d₀ df (Smyth 2004); (NaN, n, NaN) below
    :data:`MIN_HISTORY` runs."""
    y = np.asarray(series, float)
    y = y[np.isfinite(y)]
    n = len(y)
    if n < MIN_HISTORY:
        return math.nan, n, math.nan
    s2 = float(np.var(y, ddof=1))
    if not math.isfinite(pooled):
        return math.sqrt(s2), n, float(n - 1)
    m2 = ((n - 1) * s2 + PRIOR_DF * pooled * pooled) / (n - 1 + PRIOR_DF)
    return math.sqrt(m2), n, float(n - 1 + PRIOR_DF)


def _sf(z, df):
    from scipy.stats import norm, t

    z = np.asarray(z, float)
    df = np.broadcast_to(np.asarray(df, float), z.shape)
    out = np.where(np.isfinite(df), t.sf(z, np.where(np.isfinite(df), df, 1.0)), norm.sf(z))
    return out


def min_effect_p(x, sigma, df, delta: float = math.log(MIN_FACTOR)) -> np.ndarray:
    """Two-sided p-value of H0 |μ| ≤ δ for an estimate x with standard error σ (Student-t
    with ``df``; normal for df = inf): P(T > (|x| − δ)/σ) + P(T > (|x| + δ)/σ), the size at
    the least favourable μ = ±δ."""
    x = np.abs(np.asarray(x, float))
    sigma = np.asarray(sigma, float)
    return np.clip(_sf((x - delta) / sigma, df) + _sf((x + delta) / sigma, df), 0.0, 1.0)


def bh_adjust(p) -> np.ndarray:
    """Benjamini–Hochberg adjusted p-values (scipy.stats.false_discovery_control)."""
    from scipy.stats import false_discovery_control

    p = np.asarray(p, float)
    if not len(p):
        return p
    return false_discovery_control(np.clip(p, 0.0, 1.0), method="bh")


def _prior_sigmas(cases: dict, keys: list, r: dict) -> dict:
    """The per-case scale the group fit weighs rows by: the history σ where known, else the
    spread of r around its median among cases of its time scale (group effects included: an
    overestimate, which only evens the weights)."""
    med = float(np.median([r[k] for k in keys]))
    scale = scale_sigmas({k: r[k] - med for k in keys}, cases)
    out = {}
    for k in keys:
        c = cases[k]
        if math.isfinite(c.hist_sigma):
            s = c.hist_sigma * math.sqrt(1.0 + _base_var(c.base_runs))
        else:
            s = scale.get(k, (math.nan, 0))[0]
        out[k] = max(s if math.isfinite(s) else 0.0, math.hypot(c.se_base, c.se_new), SIGMA_FLOOR)
    return out


def _base_var(m: int) -> float:
    """Variance of the base, in units of one run's σ²: 1 (one run) or v_m (a median of m)."""
    return 1.0 if m <= 1 else median_var(m)


def judge(
    cases: dict,
    d: float | None = None,
    fdr: float = FDR,
    group_noise: dict | None = None,
    groups: list | None = None,
) -> Judgement:
    """Judge the cases timed in both runs (see the module doc): the group model first, then
    each case's residual. ``d``: a fixed drift instead of the fitted one; ``fdr``: the
    false-discovery rate (:data:`FDR`, or :data:`SCREEN_FDR` for a first pass that a
    confirmation follows); ``group_noise``: {group name: (σ, df, m)}, a group's own run-to-run
    spread beyond its cases' noise from history (bench/gate/history.py ``group_noise_for``),
    m the nightlies behind the base; ``groups``: the groups to fit (default: all of
    bench/gate/groups.py ``case_groups``)."""
    from . import groups as gr

    keys = [k for k, c in cases.items() if math.isfinite(c.y_new - c.y_base)]
    if not keys:
        return Judgement(0.0 if d is None else d)
    r = {k: cases[k].y_new - cases[k].y_base for k in keys}
    glist = gr.case_groups(keys) if groups is None else groups
    s0 = _prior_sigmas(cases, keys, r)
    fit = gr.fit(r, s0, glist, drift=d)
    # the scale of each case again, now from the residuals (group effects removed), and fit
    scale = scale_sigmas(fit.residual, cases)
    s1 = {
        k: max(scale[k][0], s0[k] if math.isfinite(cases[k].hist_sigma) else 0.0, SIGMA_FLOOR)
        if k in scale
        else s0[k]
        for k in keys
    }
    fit = gr.fit(r, s1, glist, drift=d)
    out = Judgement(fit.drift, fit=fit)
    out.groups = _judge_groups(fit, group_noise or {}, fdr)
    scale = scale_sigmas(fit.residual, cases)
    sig, src, dfs = [], [], []
    for k in keys:
        c = cases[k]
        rep = math.hypot(c.se_base, c.se_new)
        if math.isfinite(c.hist_sigma):
            s = c.hist_sigma * math.sqrt(1.0 + _base_var(c.base_runs))
            nu = c.hist_df if math.isfinite(c.hist_df) else float(max(c.hist_n - 1, 1))
            where = f"history of {c.hist_n} runs"
        elif k in scale and math.isfinite(scale[k][0]):
            s, nu = scale[k]
            where = "spread of cases of its time scale"
        else:
            s, nu, where = 0.0, float(max(c.n_repeats - 1, 1)), "repeats"
        if rep > s:  # a floor: σ raised to the repeats' scatter, the source's df kept
            s, where = rep, "repeats"
        if s < SIGMA_FLOOR:
            s, nu, where = SIGMA_FLOOR, math.inf, f"floor {SIGMA_FLOOR:g}"
        sig.append(s)
        src.append(where)
        dfs.append(nu)
    e = np.array([fit.residual[k] for k in keys])
    # the fitted tails hold σ's own estimation noise already: what is left is the noise's
    out.tail_df = noise_tails(tail_df(e / np.array(sig)), dfs)
    dfs = [combine_df(nu, out.tail_df) for nu in dfs]
    p = min_effect_p(e, np.array(sig), np.array(dfs))
    pa = bh_adjust(p)
    for i, k in enumerate(keys):
        sev = ""
        if pa[i] <= fdr:
            sev = "regression" if e[i] > 0 else "improvement"
        out.cases[k] = TimingVerdict(
            ratio=math.exp(e[i]),
            raw_ratio=math.exp(r[k]),
            sigma=float(sig[i]),
            source=src[i],
            p=float(p[i]),
            p_adj=float(pa[i]),
            severity=sev,
            df=float(dfs[i]),
            group_ratio=math.exp(fit.fitted.get(k, 0.0)),
        )
    return out


def satterthwaite(parts: list[tuple[float, float]]) -> float:
    """Welch–Satterthwaite degrees of freedom of a sum of variances [(v_i, df_i)]."""
    num = sum(v for v, _ in parts) ** 2
    den = sum(v * v / d for v, d in parts if v > 0 and math.isfinite(d) and d > 0)
    return num / den if den > 0 else math.inf


def _judge_groups(fit, group_noise: dict, fdr: float) -> list:
    """Each fitted group's minimum-effect test, Benjamini–Hochberg once over all of them."""
    rows = []
    for g, (u, se) in fit.effects.items():
        parts = [(se * se, fit.df)]
        source = "this comparison"
        gn = group_noise.get(g.name)
        if gn is not None and math.isfinite(gn[0]):
            tau, tdf, m = gn
            parts.append((tau * tau * (1.0 + _base_var(m)), tdf))
            source = "this comparison and its history"
        sigma = math.sqrt(sum(v for v, _ in parts))
        rows.append((g, u, se, sigma, satterthwaite(parts), source))
    if not rows:
        return []
    p = min_effect_p(
        np.array([x[1] for x in rows]),
        np.array([x[3] for x in rows]),
        np.array([x[4] for x in rows]),
    )
    pa = bh_adjust(p)
    out = []
    for (g, u, se, sigma, df, source), pi, ai in zip(rows, p, pa):
        sev = ("regression" if u > 0 else "improvement") if ai <= fdr else ""
        out.append(GroupVerdict(g, u, se, sigma, df, float(pi), float(ai), sev, source))
    return out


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
    """An established change of level at the end of one series."""

    index: int  # position of the first point after the step
    factor: float  # exp(mean after − median before)
    z: float  # (|step| − δ) / its standard error
    p_adj: float
    n_before: int
    n_after: int
    p: float = math.nan


def established_steps(
    series: dict,
    pooled: dict | None = None,
    floor: dict | None = None,
    min_effect: bool = True,
    tails: float | None = None,
    fdr: float = FDR,
    floor_df: float | None = None,
) -> dict:
    """The steps established at the end of each series: ``series`` {key: drift-corrected log
    values, oldest first, the current run last}. The split is fixed in advance: the last
    :data:`STEP_MIN_AFTER` points against the level of the (up to :data:`STEP_WINDOW`)
    points before them, which need :data:`MIN_HISTORY` of them — no split is chosen on the
    data it is tested on. Step = mean after − median before, standard error
    σ·√(1/n_a + v_{n_b}) (v: :func:`median_var`), σ the moderated spread of the points before
    (:func:`history_sigma`, shrunk towards ``pooled`` {key: σ}), never below ``floor`` {key:
    one run's standard error from its repeats} nor :data:`SIGMA_FLOOR`; every point after on
    the same side of the level; the minimum-effect test (``min_effect``; else H0 no step, and
    the step ≥ × :data:`MIN_FACTOR`); Student-t with the df of σ combined with the tails
    (``tails``, else :func:`tail_df` of every series' points before, standardised);
    Benjamini–Hochberg once over the keys, both directions, at ``fdr``. ``floor_df``: the
    degrees of freedom of the floor when it is the larger (a group's standard error from its
    fit is known on hundreds; None: the spread's own)."""
    pooled = pooled or {}
    floor = floor or {}
    na = STEP_MIN_AFTER
    delta = math.log(MIN_FACTOR) if min_effect else 0.0
    cand = {}
    std: list = []
    for k, ys in series.items():
        y = np.asarray(ys, float)
        y = y[np.isfinite(y)]
        if len(y) < MIN_HISTORY + na:
            continue
        before, after = y[:-na][-STEP_WINDOW:], y[-na:]
        nb = len(before)
        s, _, nu = history_sigma(before, pooled.get(k, math.nan))
        fl = floor.get(k, 0.0)
        fl = fl if math.isfinite(fl) else 0.0
        if floor_df is not None and fl > s:
            nu = floor_df
        s = max(s, fl, SIGMA_FLOOR)
        level = float(np.median(before))
        step = float(np.mean(after) - level)
        if not np.all(np.sign(after - level) == np.sign(step)) or step == 0.0:
            continue
        err = s * math.sqrt(1.0 / na + median_var(nb))
        cand[k] = (len(y) - na, step, err, nb, nu)
        std.extend((before - level) / s)
    if not cand:
        return {}
    nu_tail = noise_tails(tail_df(std), [v[4] for v in cand.values()]) if tails is None else tails
    cand = {k: (*v[:4], combine_df(v[4], nu_tail)) for k, v in cand.items()}
    keys = list(cand)
    p = min_effect_p(
        [cand[k][1] for k in keys],
        [cand[k][2] for k in keys],
        [cand[k][4] for k in keys],
        delta,
    )
    adj = bh_adjust(p)
    out = {}
    for k, pk, pa in zip(keys, p, adj):
        idx, step, err, nb, _ = cand[k]
        factor = math.exp(step)
        if pa <= fdr and (factor >= MIN_FACTOR or factor <= 1 / MIN_FACTOR):
            z = (abs(step) - delta) / err
            out[k] = Step(idx, factor, z, float(pa), nb, na, float(pk))
    return out
