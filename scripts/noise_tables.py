"""The small-sample constants of bench/gate/robust.py, by Monte Carlo (4·10⁵ samples per n, a
fixed seed): MEDIAN_VAR, Var(median of n standard normal points), n = 1..30, and MAD_MEAN,
E[1.4826 · MAD] / σ, n = 2..30. tests/test_noise.py checks the first against the order-statistic
density and the second with another seed.

    .venv/bin/python scripts/noise_tables.py
"""

from __future__ import annotations

import numpy as np


def main() -> None:
    rng = np.random.default_rng(20260)
    n_samples = 400_000
    median_var, mad_mean = [], []
    for n in range(1, 31):
        x = rng.standard_normal((n_samples, n))
        med = np.median(x, axis=1)
        median_var.append(round(float(med.var()), 4))
        if n >= 2:
            mad = 1.4826 * np.median(np.abs(x - med[:, None]), axis=1)
            mad_mean.append(round(float(mad.mean()), 4))
    print("MEDIAN_VAR =", tuple(median_var))
    print("MAD_MEAN =", tuple(mad_mean))


if __name__ == "__main__":
    main()
