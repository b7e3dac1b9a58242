"""Method ``exact`` of the ``synthesis`` family: three precision points, k = H/Δ in closed form
(seed 4.65), checked against the numeric solve of the 3×3 system 4.62."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.registry import Ctx
from problems.synthesis import fourbar as fb
from problems.synthesis.instance import (
    RANK_TOL,
    SynthesisInstance,
    SynthesisOutput,
    singular_message,
)


def prepare_exact(ctx: Ctx) -> Callable[[], SynthesisOutput]:
    task: SynthesisInstance = ctx.instance

    def solve() -> SynthesisOutput:
        if task.m != 3:
            return SynthesisOutput(
                None,
                f"exact synthesis needs m = 3 pairs, this task has m = {task.m}",
                problem="exact",
            )
        k, delta = fb.exact_closed_form(task.psi, task.phi)
        scale = max(1.0, float(np.abs(task.T).max())) ** 2
        if task.singular or abs(delta) <= RANK_TOL * scale or not np.isfinite(k).all():
            return SynthesisOutput(
                None, singular_message(task) + f" (Δ = {delta:.3g})", problem="exact"
            )
        k_num = np.linalg.solve(task.T, task.b)  # the numeric solve of 4.62, beside 4.65
        diff = float(np.abs(k - k_num).max())
        return SynthesisOutput(
            k,
            solver_status="closed form 4.65",
            problem="exact",
            notes=[f"closed form 4.65 vs numeric solve of 4.62: max|Δk| = {diff:.2e}"],
        )

    return solve
