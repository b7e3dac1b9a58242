"""Method ``toppra`` of the ``min_time`` family: TOPP-RA (toppra 0.6.10, behind
bench/backends/toppra_backend.py), Interpolation discretisation, ParametrizeConstAccel output;
the constraints are evaluated on the grid in ``prepare`` (inside toppra's solver wrapper).
With ``normalise`` (default) toppra sees the problem in O(1) units (instance.toppra_problem)
and the result is scaled back; ``normalise=false`` is the raw call toppra's users make."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.backends import toppra_backend
from bench.registry import Choice, Ctx, Param
from problems.min_time.instance import (
    DEFAULT_GRIDPOINTS,
    MinTimeInstance,
    MinTimeOutput,
    cannot_honour,
    grid_param,
    method_grid,
    toppra_problem,
)

TOPPRA_BACKENDS = tuple(f"toppra:{w}" for w in toppra_backend.WRAPPERS)

#: the grid parameter of the path-domain methods (toppra, convex)
GRID = grid_param(
    DEFAULT_GRIDPOINTS,
    "number of uniform path grid points (every limit imposed at N points of s ∈ [0, 1]; a "
    "count on the normalised path, the same on every instance: within 0.3 % of the "
    "4000-point optimum on the generated paths, README)",
)

PARAMS = (
    GRID,
    Param(
        "normalise",
        "bool",
        True,
        "give toppra the problem in O(1) units (time unit 1/√B, joints by their extent) and "
        "scale the result back; false: the raw problem",
        space=Choice(True, False),
    ),
)


def prepare_toppra(ctx: Ctx) -> Callable[[], MinTimeOutput]:
    inst: MinTimeInstance = ctx.instance
    skip = cannot_honour(inst, "toppra")
    if skip:
        return skip
    mp = ctx.method_params
    grid = method_grid(inst, mp.get("gridpoints", DEFAULT_GRIDPOINTS))
    prob = toppra_problem(inst, grid, ctx.backend, mp.get("normalise", True))

    def solve():
        r = prob.solve()
        if not r.ok:
            st = "infeasible" if r.controllable_empty else "failed"
            return MinTimeOutput(st, r.return_code, "toppra: " + r.return_code)
        return MinTimeOutput(
            "ok", r.return_code, "", r.duration, r.sample, np.column_stack([r.gridpoints, r.sd])
        )

    return solve
