"""The timing gate's statistics (bench/gate/noise.py) on synthetic nightlies: a run-wide drift,
heavy-tailed noise whose size depends on the time scale, a planted slowdown, and a step that
persists over history. Seeds are fixed: every figure here is deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench import noise


def scale_sigma(t: float, loaded: bool = True) -> float:
    """Run-to-run σ of log time: on a loaded shared machine 20 % at 1 µs falling to 2 % at
    1 s; on a quiet one 6 % falling to 1 %."""
    top, floor = (0.20, 0.02) if loaded else (0.04, 0.01)
    return floor + (top - floor) * (1 - (math.log10(t) + 6) / 6)


def synthetic_runs(n_cases=800, n_runs=2, seed=0, df=3, drifts=None, loaded=True):
    """{case: [y per run]} of log median times with a drift per run and Student-t(df) noise,
    and each case's true σ."""
    rng = np.random.default_rng(seed)
    t0 = 10 ** rng.uniform(-6, 0, n_cases)
    sig = np.array([scale_sigma(t, loaded) for t in t0])
    drifts = rng.normal(0, 0.15, n_runs) if drifts is None else np.asarray(drifts)
    # t(3) has variance 3: scale it so that its MAD-σ matches sig
    tnoise = rng.standard_t(df, size=(n_cases, n_runs)) / 1.1
    y = np.log(t0)[:, None] + drifts[None, :] + sig[:, None] * tnoise
    return {i: list(y[i]) for i in range(n_cases)}, sig, drifts


def cases_between(y: dict, a: int, b: int, hist=None, plant=None) -> dict:
    plant = plant or {}
    out = {}
    for k, ys in y.items():
        hs, hn = (hist or {}).get(k, (math.nan, 0))
        out[k] = noise.CaseTiming(ys[a], ys[b] + math.log(plant.get(k, 1.0)), 0.0, 0.0, hs, hn)
    return out


def test_drift_is_removed_and_unchanged_code_is_clean():
    """Two runs 30 % apart overall, heavy-tailed noise: the drift is found, nothing flagged."""
    y, _, _ = synthetic_runs(drifts=[0.0, math.log(1.3)])
    d, verdicts = noise.judge(cases_between(y, 0, 1))
    assert math.exp(d) == pytest.approx(1.3, rel=0.03)
    flagged = [k for k, v in verdicts.items() if v.severity]
    assert flagged == []
    # the same comparison without removing the drift would flag a large share of the cases
    assert sum(v.raw_ratio >= noise.MIN_FACTOR for v in verdicts.values()) > 300


@pytest.mark.parametrize("seed", range(6))
def test_heavy_tails_stay_below_the_false_discovery_rate(seed):
    """Student-t(3) noise (outliers ×2 happen): over several seeds at most one false flag."""
    y, _, _ = synthetic_runs(n_cases=1200, seed=seed)
    _, verdicts = noise.judge(cases_between(y, 0, 1))
    assert sum(bool(v.severity) for v in verdicts.values()) <= 1


def test_planted_slowdown_on_a_quiet_machine_is_flagged_and_nothing_else():
    """× 1.5 on 40 cases of 20 µs and more (one backend's, as TRAJBENCH_SLOWDOWN plants it)
    on a quiet machine: the nightly's screen flags every one and no other case."""
    y, _, _ = synthetic_runs(n_cases=800, seed=1, df=30, loaded=False)
    slow = [k for k, ys in y.items() if ys[0] >= math.log(20e-6)]
    planted = set(np.random.default_rng(11).choice(slow, 40, replace=False).tolist())
    cases = cases_between(y, 0, 1, plant={k: 1.5 for k in planted})
    _, verdicts = noise.judge(cases, fdr=noise.SCREEN_FDR)
    flagged = {k for k, v in verdicts.items() if v.severity == "regression"}
    assert flagged == planted
    assert all(verdicts[k].ratio == pytest.approx(1.5, rel=0.2) for k in planted)


def test_the_nightly_screen_is_more_liberal_than_compare():
    """On a loaded machine × 1.5 hides in the noise of compare's 1 % false-discovery rate;
    the nightly's screen (5 %, then re-run) catches more of it, and flags nothing else."""
    y, _, _ = synthetic_runs(n_cases=800, seed=1, df=5)
    planted = set(np.random.default_rng(11).choice(800, 40, replace=False).tolist())
    cases = cases_between(y, 0, 1, plant={k: 1.5 for k in planted})
    strict = {k for k, v in noise.judge(cases)[1].items() if v.severity}
    screen = {k for k, v in noise.judge(cases, fdr=noise.SCREEN_FDR)[1].items() if v.severity}
    assert strict <= screen and len(screen - planted) <= 1
    assert len(screen & planted) > len(strict & planted)


def test_history_noise_gives_a_noisy_case_its_own_threshold():
    """A case whose history shows it wobbles ±40 % is not flagged at × 1.6; a steady case of
    the same time scale is."""
    y, sig, _ = synthetic_runs(n_cases=300, seed=2, df=30)
    steady, noisy = sorted(y, key=lambda k: sig[k])[:2]
    hist = {steady: (sig[steady], 8), noisy: (0.4, 8)}
    cases = cases_between(y, 0, 1, hist=hist, plant={steady: 1.6, noisy: 1.6})
    _, v = noise.judge(cases)
    assert v[steady].severity == "regression" and v[steady].source.startswith("history")
    assert v[noisy].severity == ""


def test_history_sigma_shrinks_towards_the_pooled_spread():
    s, n = noise.history_sigma([0.0, 0.0, 0.0, 0.0], pooled=0.1)
    assert n == 4 and 0.05 < s < 0.1  # four identical points do not make a case noise-free
    assert math.isnan(noise.history_sigma([0.0, 0.1], pooled=0.1)[0])  # too few runs
    many, _ = noise.history_sigma(list(np.random.default_rng(0).normal(0, 0.05, 60)), 0.1)
    assert many == pytest.approx(0.05, rel=0.3)  # a long history speaks for itself


def test_run_drifts_are_recovered_from_a_history():
    rng = np.random.default_rng(3)
    mu = rng.uniform(-12, 0, 200)
    d_true = {f"r{i}": rng.normal(0, 0.2) for i in range(8)}
    table = {k: {r: mu[k] + d + rng.normal(0, 0.03) for r, d in d_true.items()} for k in range(200)}
    d = noise.run_drifts(table)
    centre = np.median(list(d_true.values()))
    for r in d_true:
        assert d[r] == pytest.approx(d_true[r] - centre, abs=0.02)


def _series(rng, n_before, n_after, factor, sigma=0.03):
    y = rng.normal(0, sigma, n_before + n_after)
    y[n_before:] += math.log(factor)
    return list(y)


def test_a_step_is_established_after_two_nightlies_and_not_before():
    """A step must be beyond × 1.10 on every night after it (a minimum-effect test): × 1.2 on
    30 of 400 cases whose nightly σ is 2 % (the measured spread of 20 µs QP solves) is
    established after two nightlies for ≥ 90 % of them, × 1.3 at σ 3 % for all but one; never
    after one night; the other cases have none."""
    rng = np.random.default_rng(4)
    stepped = set(range(30))
    two = {k: _series(rng, 8, 2, 1.2 if k in stepped else 1.0, 0.02) for k in range(400)}
    found = noise.established_steps(two)
    assert set(found) <= stepped and len(found) >= 27
    for k in found:
        assert found[k].index == 8 and found[k].n_after == 2
        assert found[k].factor == pytest.approx(1.2, rel=0.06)
    one = {k: ys[:-1] for k, ys in two.items()}  # the night of the step itself
    assert noise.established_steps(one) == {}
    big = {k: _series(rng, 8, 2, 1.3 if k in stepped else 1.0) for k in range(400)}
    found3 = set(noise.established_steps(big))
    assert found3 <= stepped and len(found3) >= 29


def test_no_step_in_heavy_tailed_unchanged_history():
    rng = np.random.default_rng(5)
    series = {k: list(0.03 * rng.standard_t(3, 12) / 1.1) for k in range(600)}
    assert len(noise.established_steps(series)) <= 1


def test_bh_is_scipys():
    p = [0.001, 0.008, 0.039, 0.041, 0.042, 0.06, 0.074, 0.205, 0.212, 0.216]
    adj = noise.bh_adjust(p)
    assert adj[0] == pytest.approx(0.01) and adj[1] == pytest.approx(0.04)
    assert np.all(np.diff(adj) >= -1e-12)


def test_a_base_that_is_the_median_of_several_nightlies_carries_less_noise():
    """σ of the log ratio: √2·σ_h against one base run, √(1 + π/(2m))·σ_h against the median
    of m nightlies (the nightly's base, bench/gate/history.py levels_for)."""
    one = {0: noise.CaseTiming(0.0, 0.1, 0.0, 0.0, 0.05, 8)}
    three = {0: noise.CaseTiming(0.0, 0.1, 0.0, 0.0, 0.05, 8, 3)}
    s1 = noise.judge(one, d=0.0)[1][0].sigma
    s3 = noise.judge(three, d=0.0)[1][0].sigma
    assert s1 == pytest.approx(0.05 * math.sqrt(2))
    assert s3 == pytest.approx(0.05 * math.sqrt(1 + math.pi / 6))


def test_a_step_after_three_tight_nightlies_is_judged_against_the_cases_repeat_scatter():
    """casadi:qpoases on a synthesis smoke history of unchanged code (timed in single calls,
    repeats ±15 %: the standard error of one night's median is 0.07) had three nightlies
    within 2 % of each other. Two nights 20 % above them would be a step against those three
    nights' own spread; against the case's repeat scatter they are noise. A steady case with
    the same × 1.2 step is still found after two nightlies."""
    before, after = [-7.795, -7.843, -7.799], [-7.600, -7.620]
    steady = [0.0, 0.005, -0.004, math.log(1.2), math.log(1.2) + 0.004]
    series = {"qpoases": before + after, "steady": steady}
    found = noise.established_steps(series, floor={"qpoases": 0.07, "steady": 0.01})
    assert set(found) == {"steady"}
    # without the floor the three tight nights alone would have made it a step
    assert "qpoases" in noise.established_steps({"qpoases": before + after})


def test_a_backend_that_works_off_thread_pools_its_noise_with_its_own_cases():
    """Measured between two nightlies of unchanged code: qpalm's 33 cases (each solve on a
    thread it starts) moved with a spread of 0.094 in log, the 1,550 on-thread cases 0.022.
    Pooled together, qpalm's × 1.3 is "significant"; pooled apart it is its noise, while an
    on-thread case's × 1.3 is still flagged."""
    rng = np.random.default_rng(7)
    cases = {}
    for i in range(600):
        y = math.log(1e-3) + rng.normal(0, 0.5)
        cases[("on", i)] = noise.CaseTiming(y, y + rng.normal(0, 0.022), 0.0, 0.0)
    for i in range(33):
        y = math.log(1e-3) + rng.normal(0, 0.5)
        cases[("qpalm", i)] = noise.CaseTiming(
            y, y + rng.normal(0, 0.094), 0.0, 0.0, group="off-thread qpsolvers:qpalm"
        )
    for k in (("on", 0), ("qpalm", 0)):
        c = cases[k]
        cases[k] = noise.CaseTiming(c.y_base, c.y_base + math.log(1.3), 0.0, 0.0, group=c.group)
    _, v = noise.judge(cases, fdr=noise.SCREEN_FDR)
    assert v[("on", 0)].severity == "regression"
    assert v[("qpalm", 0)].severity == ""
    assert v[("qpalm", 0)].sigma > 3 * v[("on", 0)].sigma
    flat = {k: noise.CaseTiming(c.y_base, c.y_new, 0.0, 0.0) for k, c in cases.items()}
    assert noise.judge(flat, fdr=noise.SCREEN_FDR)[1][("qpalm", 0)].severity == "regression"
