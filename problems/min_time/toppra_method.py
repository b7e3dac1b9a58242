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
    MinTimeInstance,
    MinTimeOutput,
    cannot_honour,
    toppra_problem,
)

TOPPRA_BACKENDS = tuple(f"toppra:{w}" for w in toppra_backend.WRAPPERS)

PARAMS = (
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
    prob = toppra_problem(inst, inst.grid, ctx.backend, ctx.method_params.get("normalise", True))

    def solve():
        r = prob.solve()
        if not r.ok:
            st = "infeasible" if r.controllable_empty else "failed"
            return MinTimeOutput(st, r.return_code, "toppra: " + r.return_code)
        return MinTimeOutput(
            "ok", r.return_code, "", r.duration, r.sample, np.column_stack([r.gridpoints, r.sd])
        )

    return solve
