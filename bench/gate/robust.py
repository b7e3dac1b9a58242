"""Robust scale estimators for few points, and the variance of a median of few points: the
small-sample constants the gate's statistics rest on (docs/gate.md)."""

from __future__ import annotations

import math

import numpy as np

MAD_K = 1.4826  # MAD → σ for normal data (large samples)
MAD_EFFICIENCY = 0.37  # the MAD's asymptotic efficiency at the normal (its df ≈ 0.37 (n − 1))

#: Var(median of n standard normal points), n = 1..30 (Monte Carlo, 4·10⁵ samples each,
#: scripts/noise_tables.py; tests/test_noise.py checks it against order statistics)
MEDIAN_VAR = (
    1.0, 0.5, 0.4493, 0.2975, 0.2875, 0.215, 0.2102, 0.1679, 0.166, 0.1385,
    0.1375, 0.117, 0.1171, 0.1024, 0.1016, 0.09, 0.09, 0.0809, 0.0807, 0.0735,
    0.0736, 0.0672, 0.067, 0.062, 0.0619, 0.0574, 0.0573, 0.0534, 0.0532, 0.05,
)  # fmt: skip
#: E[1.4826 · MAD] / σ for n = 2..30 standard normal points (same source): the MAD of a few
#: points understates σ (by a third at n = 3)
MAD_MEAN = (
    0.8368, 0.671, 0.7349, 0.8228, 0.84, 0.8793, 0.8857, 0.9083, 0.9125, 0.9267,
    0.928, 0.9383, 0.9399, 0.9474, 0.9481, 0.9536, 0.9549, 0.9585, 0.9587, 0.9622,
    0.9635, 0.9662, 0.9654, 0.9687, 0.9687, 0.971, 0.9712, 0.9729, 0.9731,
)  # fmt: skip


def median_var(n: int) -> float:
    """Var(median of n standard normal points): :data:`MEDIAN_VAR`, π/(2n) beyond 30."""
    n = int(n)
    if n < 1:
        return math.inf
    return MEDIAN_VAR[n - 1] if n <= len(MEDIAN_VAR) else math.pi / (2.0 * n)


def robust_sigma(x) -> float:
    """1.4826 · median absolute deviation (NaN for fewer than two values): σ for many points."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return math.nan
    return float(MAD_K * np.median(np.abs(x - np.median(x))))


def mad_sigma(x) -> float:
    """:func:`robust_sigma` made unbiased at the normal for n points (:data:`MAD_MEAN`)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n < 2:
        return math.nan
    bias = MAD_MEAN[n - 2] if n - 2 < len(MAD_MEAN) else n / (n + 0.8)
    return robust_sigma(x) / bias


def mad_df(n: int) -> float:
    """Degrees of freedom of a MAD-based σ from n points: 0.37 (n − 1) (its efficiency)."""
    return max(MAD_EFFICIENCY * (n - 1), 0.5)
