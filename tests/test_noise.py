"""The timing gate's statistics (bench/gate/noise.py, groups.py) on simulated noise of the
measured size (issue 26: σ 0.18 per case, drift × 1.35, group drifts within ±10 %): false
alarms and detection power, each estimator against an independent reference (order
statistics, Monte Carlo with its own seed, statsmodels). Seeds are fixed: every figure here is
deterministic. docs/gate.md says each choice these tests check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.gate import groups, noise, robust
from tests.gate_folders import simulate, synthesis_like_keys

KEYS = synthesis_like_keys()  # 651 cases: 21 instances × (27 QP backends + 4 closed forms)
REPEAT_SE = 0.03 * math.sqrt(robust.median_var(5))  # repeats scattering by 3 %, median of 5


def timings(base: dict, new: dict, hist: dict | None = None) -> dict:
    out = {}
    for k in base:
        hs, hn, hdf = (hist or {}).get(k, (math.nan, 0, math.nan))
        out[k] = noise.CaseTiming(
            base[k], new[k], REPEAT_SE, REPEAT_SE, hs, hn, 1, "", hdf, 5
        )  # fmt: skip
    return out


def flagged(j: noise.Judgement) -> tuple[list, list]:
    return [g for g in j.groups if g.severity], [k for k, v in j.cases.items() if v.severity]


# ---------------------------------------------------------------- the estimators


@pytest.mark.parametrize("n", [3, 5, 7, 9])
def test_median_variance_of_small_n_is_that_of_the_order_statistic(n):
    """v_n, the variance of the median of n normal points, from the density of the middle
    order statistic integrated numerically (not the asymptotic π/(2n), 17 % too large at 3)."""
    from scipy import integrate
    from scipy.special import comb
    from scipy.stats import norm

    k = (n + 1) // 2
    c = n * comb(n - 1, k - 1)
    dens = lambda x: c * norm.pdf(x) * norm.cdf(x) ** (k - 1) * norm.sf(x) ** (n - k)
    var, _ = integrate.quad(lambda x: x * x * dens(x), -10, 10)
    assert robust.median_var(n) == pytest.approx(var, rel=0.01)
    assert robust.median_var(n) < math.pi / (2 * n)


def test_the_mad_of_few_points_is_made_unbiased():
    """The MAD of 3 normal points is a third below σ on average; mad_sigma is not (Monte
    Carlo with another seed than the table's)."""
    rng = np.random.default_rng(7)
    for n in (3, 5, 10):
        x = rng.standard_normal((3000, n))
        raw = np.mean([robust.robust_sigma(r) for r in x])
        fixed = np.mean([robust.mad_sigma(r) for r in x])
        assert fixed == pytest.approx(1.0, abs=0.03), n
        if n == 3:
            assert raw < 0.7


def test_history_spread_is_moderated_towards_the_pool_with_its_degrees_of_freedom():
    """Smyth's moderated variance: ((n−1)s² + d₀s₀²)/(n − 1 + d₀) on n − 1 + d₀ df; its
    average over many 3-night histories is σ² (the old pooled MAD of deviations from medians of
    3 gave about 0.6 σ)."""
    s, n, df = noise.history_sigma([0.0, 0.1, 0.2], pooled=0.05)
    assert n == 3 and df == 2 + noise.PRIOR_DF
    assert s**2 == pytest.approx((2 * 0.01 + noise.PRIOR_DF * 0.0025) / (2 + noise.PRIOR_DF))
    assert math.isnan(noise.history_sigma([0.0, 0.1], pooled=0.1)[0])  # too few runs
    rng = np.random.default_rng(3)
    v = np.mean([noise.history_sigma(rng.normal(0, 0.1, 3), 0.1)[0] ** 2 for _ in range(4000)])
    assert v == pytest.approx(0.01, rel=0.05)


def test_huber_location_equals_statsmodels_rlm():
    """The group fit's Huber location (written out for speed) against statsmodels' RLM with
    the HuberT norm and the scale held fixed, on contaminated data."""
    import statsmodels.api as sm

    rng = np.random.default_rng(5)
    x = np.concatenate([rng.normal(0.3, 0.1, 40), [2.0, 3.0, 2.5]])
    res = sm.RLM(x, np.ones(len(x)), M=sm.robust.norms.HuberT()).fit(
        scale_est="mad", update_scale=False, start_scale=0.1
    )
    mu, se = groups.huber_location(x, np.ones(len(x)), 0.1)
    assert mu == pytest.approx(float(res.params[0]), abs=1e-6)
    assert se == pytest.approx(float(res.bse[0]), rel=0.1)
    assert abs(mu - 0.3) < 0.05 and abs(np.mean(x) - 0.3) > 0.05  # robust where a mean is not


def test_degrees_of_freedom_follow_where_sigma_came_from():
    """The same residual against the same σ is weaker evidence when σ comes from three
    nightlies than from a hundred neighbours: the t reference has fewer degrees of freedom."""
    rng = np.random.default_rng(1)
    base = {("f", f"i{i}", "m", "b", "default"): rng.uniform(-12, -2) for i in range(200)}
    new = {k: y + rng.normal(0, 0.05) for k, y in base.items()}
    k0 = next(iter(base))
    new[k0] = base[k0] + 0.6
    j_scale = noise.judge(timings(base, new))
    s = j_scale.cases[k0].sigma
    hist = {k0: (s / math.sqrt(2.0), 3, 2 + noise.PRIOR_DF)}
    j_hist = noise.judge(timings(base, new, hist))
    assert j_hist.cases[k0].sigma == pytest.approx(s, rel=1e-6)
    assert j_hist.cases[k0].df < j_scale.cases[k0].df
    assert j_hist.cases[k0].p > 2 * j_scale.cases[k0].p


def test_benjamini_hochberg_runs_once_over_both_directions():
    """The cases' p-values are adjusted once, slowdowns and speed-ups together (scipy's BH
    over all of them, computed here independently)."""
    from scipy.stats import false_discovery_control

    rng = np.random.default_rng(2)
    base, new = simulate(KEYS, rng, sigma=0.05, group_drift=0.0)
    for i, k in enumerate(KEYS[:60:3]):  # some cases × 2 slower, some × 2 faster
        new[k] += math.log(2.0) * (1 if i % 2 else -1)
    j = noise.judge(timings(base, new))
    ks = list(j.cases)
    p = np.array([j.cases[k].p for k in ks])
    assert np.allclose([j.cases[k].p_adj for k in ks], false_discovery_control(p))
    sev = {j.cases[k].severity for k in ks}
    assert {"regression", "improvement"} <= sev


# ---------------------------------------------------------------- false alarms and power


@pytest.mark.parametrize("tails, allowed", [(math.inf, 0), (4.0, 1)])
def test_unchanged_code_raises_no_alarm_on_noise_of_the_measured_size(tails, allowed):
    """12 simulated comparisons of unchanged code (651 cases, σ 0.18, drift × 1.35, each
    backend and instance drifting within ±10 %): with normal case noise no group and no case
    flagged in any; with Student-t(4) noise (a 9σ outlier among 651 cases every other
    comparison) at most one comparison with a flag."""
    alarms = []
    for seed in range(12):
        rng = np.random.default_rng(100 + seed)
        base, new = simulate(KEYS, rng, df=tails)
        j = noise.judge(timings(base, new))
        assert math.exp(j.drift) == pytest.approx(1.35, rel=0.06)
        g, c = flagged(j)
        assert g == [], (seed, [x.group.name for x in g])
        if c:
            alarms.append((seed, c))
    assert len(alarms) <= allowed, alarms


def test_one_backend_at_x1_5_is_one_group_regression_and_nothing_else():
    """× 1.5 planted on one QP backend's 21 cases (a different backend each time, 8 tries)
    in noise of the measured size: reported as that backend's group regression with a
    confidence interval holding 1.5, no other group and no case flagged — every time (the
    per-case test alone found none: z ≈ 2.3 against BH over 651 cases)."""
    for seed in range(8):
        rng = np.random.default_rng(200 + seed)
        be = f"qp:b{(3 * seed) % 27:02d}"
        plant = {k: 1.5 for k in KEYS if k[3] == be}
        base, new = simulate(KEYS, rng, plant=plant)
        j = noise.judge(timings(base, new))
        g, c = flagged(j)
        assert [(x.group.factor, x.group.label, x.severity) for x in g] == [
            ("backend", be, "regression")
        ], seed
        assert c == []
        lo, hi = g[0].ci()
        assert lo < 1.5 * 1.1 and hi > 1.5 / 1.1  # the planted size within its drift
        assert set(g[0].group.cases) == set(plant)


def test_a_single_case_that_moved_on_its_own_is_found_on_its_residual():
    """× 5 on one case (9σ at σ 0.18): no group moves (Huber keeps its groups where they
    were), the case is flagged on its residual."""
    rng = np.random.default_rng(9)
    k = KEYS[40]
    base, new = simulate(KEYS, rng, plant={k: 5.0})
    j = noise.judge(timings(base, new))
    g, c = flagged(j)
    assert g == [] and c == [k]
    assert j.cases[k].ratio == pytest.approx(5.0, rel=0.5)


def test_a_group_that_drifts_within_ten_percent_is_never_flagged():
    """A group of 200 cases moved by exactly × 1.09 (a tight estimate, z ≈ 6 against 1): the
    minimum-effect test leaves it; moved by × 1.3 it is flagged."""
    keys = synthesis_like_keys(instances=40, backends=5, numpy_methods=0)
    rng = np.random.default_rng(4)
    for factor, flag in ((1.09, False), (1.3, True)):
        plant = {k: factor for k in keys if k[3] == "qp:b01"}
        base, new = simulate(keys, rng, sigma=0.05, group_drift=0.0, plant=plant)
        g, _ = flagged(noise.judge(timings(base, new)))
        assert bool(g) == flag, (factor, [x.group.name for x in g])


# ---------------------------------------------------------------- steps over history


def _series(rng, n_before, n_after, factor, sigma=0.03, df=math.inf):
    e = rng.standard_t(df, n_before + n_after) * math.sqrt((df - 2) / df) if df < 99 else (
        rng.standard_normal(n_before + n_after)
    )  # fmt: skip
    y = sigma * e
    y[n_before:] += math.log(factor)
    return list(y)


def test_no_step_in_unchanged_heavy_tailed_histories():
    """600 unchanged series of 12 nightlies, Student-t(4) noise of 8 % a night (so the 10 %
    minimum effect alone does not hold them back): at most one false step."""
    rng = np.random.default_rng(5)
    series = {k: _series(rng, 12, 0, 1.0, sigma=0.08, df=4.0) for k in range(600)}
    assert len(noise.established_steps(series)) <= 1


def test_a_step_is_established_after_two_nightlies_and_not_before():
    """× 1.3 on 30 of 400 cases (nightly σ 3 %, 8 nightlies before): established after two
    nightlies for at least 25 of them, none elsewhere, never on the night of the step
    itself; the split is the last two nightlies, fixed, so its p needs no search."""
    rng = np.random.default_rng(4)
    stepped = set(range(30))
    two = {k: _series(rng, 8, 2, 1.3 if k in stepped else 1.0) for k in range(400)}
    found = noise.established_steps(two)
    assert set(found) <= stepped and len(found) >= 25, len(found)
    for k in found:
        assert found[k].index == 8 and found[k].n_after == 2 and found[k].n_before == 8
        assert found[k].factor == pytest.approx(1.3, rel=0.06)
    one = {k: ys[:-1] for k, ys in two.items()}
    assert noise.established_steps(one) == {}


def test_a_step_long_past_is_not_found_again():
    """A step ten nightlies ago, flat since: the last two nights sit at the level before
    them, no step (the old search over splits found the old step at every night)."""
    rng = np.random.default_rng(6)
    series = {k: _series(rng, 4, 10, 1.5) for k in range(50)}
    assert noise.established_steps(series) == {}


def test_a_group_step_of_x1_2_over_two_nightlies_is_found():
    """A group's effect per nightly (its standard error 0.035: 27 cases at σ 0.18) steps by
    × 1.2 for two nightlies: established as a step with H0 "no step" against its own spread
    (groups.py averages its cases, so no minimum effect is needed on top of the group
    drift its history shows); 60 other groups: none."""
    rng = np.random.default_rng(8)
    series = {g: list(rng.normal(0, 0.035, 8)) for g in range(60)}
    series[0] = list(rng.normal(0, 0.035, 6)) + list(math.log(1.2) + rng.normal(0, 0.035, 2))
    floor = {g: 0.035 for g in series}
    pooled = {g: 0.035 for g in series}
    found = noise.established_steps(series, pooled, floor, min_effect=False, tails=math.inf)
    assert set(found) == {0}
