"""Methods ``pinv`` and ``gradient_projection`` of the ``redundancy`` family: closed-form
resolved-rate laws, q̇ = J⁺(ẋ_d + K e) (seed 2.71) and q̇ = J⁺v + k_w (1 − J⁺J) ∇w (seed
2.75), on the shared control loop; neither enforces a limit."""

from __future__ import annotations

from collections.abc import Callable

from bench.registry import Ctx, LogRange, Param
from problems.redundancy.instance import RedundancyOutput
from problems.redundancy.scales import CLIK_SHARE, speed_gain
from problems.redundancy.steps import run_steps

#: gradient_projection's default gain: the share of the joint speed limits that k_w ∇w(q₀)
#: reaches at the start (scales.speed_gain)
GP_GAIN = 1.0

K_PARAM = Param(
    "K",
    "float",
    None,
    f"closed-loop error gain (1/s), v = ẋ_d + K e; default {CLIK_SHARE:g}/Δt (the error of "
    "one step shrinks by that share at the next, at any control period)",
    min=0.0,
)
PINV_PARAMS = (K_PARAM,)
GP_PARAMS = (
    K_PARAM,
    Param(
        "gain",
        "float",
        GP_GAIN,
        "null-space gain as a share of the joint speed limits: k_w = gain × min_i "
        "q̇max_i / |∂w/∂q_i(q₀)|, so that k_w ∇w at the start moves the fastest-pushed joint "
        "at that share of its limit (scale-free: w's magnitude cancels); the front's parameter",
        min=0.0,
        space=LogRange(0.01, 100.0),
    ),
    Param(
        "k_w",
        "float",
        None,
        "the null-space gain itself (rad²/s per unit of w), replacing the normalised default",
        min=0.0,
    ),
)


def null_gain(ctx: Ctx) -> float:
    """k_w of gradient_projection: its ``k_w``, else ``gain`` × the instance's speed scale."""
    mp = ctx.method_params
    return float(mp["k_w"]) if mp.get("k_w") is not None else speed_gain(ctx.instance, mp["gain"])


def prepare_pinv(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    inst, K = ctx.instance, ctx.method_params.get("K")
    return lambda: run_steps(inst, "pinv", K=K)


def prepare_gradient_projection(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    inst, K, k_w = ctx.instance, ctx.method_params["K"], null_gain(ctx)
    return lambda: run_steps(inst, "gradient_projection", k_w=k_w, K=K)
