"""The generator of held-out ``synthesis`` instances (issue 24 §1): a function-generation task
a designer could ask — a target function of the suite's table (problems/synthesis/fourbar.py
``FUNCTIONS``) over a random part of its classic range, mapped to random input and output
ranges, with a random number of precision points and a structural-error tolerance of
0.5°–5° (log-uniform). Three points are placed at Chebyshev spacing (the exact synthesis,
seed 4.65), more uniformly or at Chebyshev spacing. A task whose synthesis matrix is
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
        "psi_range_deg": [float(rng.uniform(0.0, 180.0)), float(rng.uniform(40.0, 120.0))],
        "phi_range_deg": [
            float(rng.uniform(0.0, 180.0)),
            float(rng.choice([-1.0, 1.0]) * rng.uniform(40.0, 120.0)),
        ],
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
