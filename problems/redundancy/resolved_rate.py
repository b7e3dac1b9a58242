"""Methods ``pinv`` and ``gradient_projection`` of the ``redundancy`` family: closed-form
resolved-rate laws, q̇ = J⁺(ẋ_d + K e) (seed 2.71) and q̇ = J⁺v + k_w (1 − J⁺J) ∇w (seed
2.75), on the shared control loop; neither enforces a limit."""

from __future__ import annotations

from collections.abc import Callable

from bench.registry import Ctx, LogRange, Param
from problems.redundancy.instance import RedundancyOutput
from problems.redundancy.steps import run_steps

GP_PARAMS = (
    Param(
        "k_w",
        "float",
        None,
        "null-space gain (default: the instance's k_w); the sweep parameter of the front",
        min=0.0,
        space=LogRange(1e-2, 1e3),
    ),
)


def prepare_pinv(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    inst = ctx.instance
    return lambda: run_steps(inst, "pinv")


def prepare_gradient_projection(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    inst, k_w = ctx.instance, ctx.method_params["k_w"]
    return lambda: run_steps(inst, "gradient_projection", k_w=k_w)
