"""Change points of a series (the one module that touches ``ruptures``, pinned to 1.1.10).

PELT (Killick et al. 2012, through ruptures) with the least-squares cost on the series scaled
by its noise σ, and a penalty of :data:`PENALTY_K` · log(n) per change (a BIC-like choice:
under pure noise a spurious change is rare, a step of several σ is kept). Only where a step
happened is decided here; whether it is large and certain enough to report is bench/gate/noise.py's.
"""

from __future__ import annotations

import math

import numpy as np

PENALTY_K = 3.0


def change_points(y, sigma: float) -> list[int]:
    """Indices where a new segment starts (each in 1..n-1), oldest first."""
    import ruptures as rpt

    y = np.asarray(y, float)
    n = len(y)
    if n < 3 or not (math.isfinite(sigma) and sigma > 0):
        return []
    algo = rpt.Pelt(model="l2", min_size=1, jump=1).fit((y / sigma).reshape(-1, 1))
    ends = algo.predict(pen=PENALTY_K * math.log(n))
    return [e for e in ends if 0 < e < n]


def last_change_point(y, sigma: float) -> int | None:
    """The start of the last segment, or None when the series has a single level."""
    cps = change_points(y, sigma)
    return cps[-1] if cps else None
