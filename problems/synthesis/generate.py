"""The generator of held-out ``synthesis`` instances (issue 24 §1): a function-generation task
a designer could ask — a target function of the suite's table (problems/synthesis/fourbar.py
``FUNCTIONS``) over a random part (≥ 40 %) of its classic range, mapped to an input range
starting at 15°–75° and spanning 60°–120° and an output range starting at 90°–180° and
spanning 60°–120° (around the classic 45° + 90° and 135° + 90°), with 3–200 precision points
(log-uniform above 3) and a structural-error tolerance of 0.5°–5° (log-uniform). About half
of such tasks are met by some method at their tolerance (measured: 17 of 30, seed 101).
Three points are placed at Chebyshev spacing (the exact synthesis, seed 4.65), more
uniformly or at Chebyshev spacing. A task whose synthesis matrix is
(nearly) singular is drawn again. The family has no robot: ``robot`` is not used."""

from __future__ import annotations

import math

import numpy as np

from problems.synthesis import fourbar as fb
from problems.synthesis.instance import PARAMS

COND_MAX = 1e8  # largest condition number of T accepted (else the task is drawn again)
DRAWS = 20


def _task(rng: np.random.Generator) -> dict:
    name = str(rng.choice(sorted(fb.FUNCTIONS)))
    x0, x1 = fb.FUNCTIONS[name][1]
    span = x1 - x0
    w = rng.uniform(0.4, 1.0) * span  # at least 40 % of the classic range
    a = x0 + rng.uniform(0.0, span - w)
    m = 3 if rng.random() < 0.2 else round(math.exp(rng.uniform(math.log(4), math.log(200))))
    spacing = "chebyshev" if m == 3 or rng.random() < 0.3 else "uniform"
    return {
        "function": name,
        "x_range": [float(a), float(a + w)],
        "psi_range_deg": [float(rng.uniform(15.0, 75.0)), float(rng.uniform(60.0, 120.0))],
        "phi_range_deg": [float(rng.uniform(90.0, 180.0)), float(rng.uniform(60.0, 120.0))],
        "points": m,
        "spacing": spacing,
        "tolerance_deg": float(math.exp(rng.uniform(math.log(0.5), math.log(5.0)))),
    }


def _cond(t: dict) -> float:
    """Condition number of the task's synthesis matrix T (eq 4.61)."""
    psi_of, phi_of, _ = fb.function_map(
        t["function"], t["x_range"], t["psi_range_deg"], t["phi_range_deg"]
    )
    x = fb.spacing_points(*t["x_range"], t["points"], t["spacing"])
    s = np.linalg.svd(fb.synthesis_matrix(psi_of(x), phi_of(x))[0], compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def generate(rng: np.random.Generator, robot=None) -> dict:
    """One function-generation task (module docstring), every family parameter written out."""
    for _ in range(DRAWS):
        t = _task(rng)
        if _cond(t) <= COND_MAX:
            break
    else:
        raise ValueError(f"no task of {DRAWS} drawn has cond(T) ≤ {COND_MAX:g}")
    p = {prm.name: prm.default for prm in PARAMS}
    p.update(t)
    return p
