"""Methods ``jacobian_inverse``, ``dls`` and ``dls_adaptive`` of the ``ik_tracking`` family: the
inverse J^# of the closed loop — J⁻¹ (5.15), damped least squares (5.16–5.17) with a constant
factor k, or with k raised near a singularity (Chiaverini: from σ_min; Nakamura & Hanafusa:
from the manipulability w).

Defaults are the same method on every instance: the gain is relative to the path's speed and
the position tolerance, the damping values (units of J) are given in units of the length
ℓ = 100 × tol_pos the task's tolerance sets (:func:`scales`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bench.registry import Choice, Ctx, LogRange, Param
from problems.ik.common import chiaverini_damping, nakamura_damping
from problems.ik.tracking.instance import IkTrackingInstance, IkTrackingOutput
from problems.ik.tracking.loop import closed_loop
from problems.kinematics import dls_step, manipulability

#: every method's closed-loop gain, relative to the instance's own scales
GAIN = Param(
    "gain",
    "float",
    0.8,
    "closed-loop gain G of eq. 5.15 as G = gain × speed / tol_pos (1/s; the error a ramp "
    "would leave without feed-forward, speed/G, is tol_pos/gain), capped at 0.5/dt for the "
    "Euler loop's stability: 20 /s on the built-in instances",
    min=0.0,
    space=LogRange(0.1, 5.0),
)
DLS_PARAMS = (
    GAIN,
    Param(
        "k",
        "float",
        0.05,
        "damping factor, in units of ℓ = 100 × tol_pos (the length the task's tolerance "
        "sets; 1 m at the built-ins' 1 cm): k ℓ (m, the units of J's position rows)",
        min=0.0,
        space=LogRange(1e-3, 1.0),
    ),
)
ADAPTIVE_PARAMS = (
    GAIN,
    Param(
        "schedule",
        "str",
        "chiaverini",
        "damping schedule",
        choices=("chiaverini", "nakamura"),
        space=Choice("chiaverini", "nakamura"),
    ),
    Param(
        "lam_max",
        "float",
        0.05,
        "largest damping factor, in units of ℓ (as k)",
        min=0.0,
        space=LogRange(1e-3, 1.0),
    ),
    Param(
        "sigma0",
        "float",
        0.1,
        "Chiaverini: σ_min threshold, in units of ℓ",
        min=1e-12,
        space=LogRange(1e-3, 1.0),
    ),
    Param(
        "w0",
        "float",
        0.1,
        "Nakamura: manipulability threshold, in units of ℓ^p (p = the task's position rows, "
        "the length dimension of w)",
        min=1e-12,
        space=LogRange(1e-3, 1.0),
    ),
)


@dataclass(frozen=True)
class Scales:
    """A method's parameters in the instance's units: G (1/s) and the damping values in the
    units of J (the evaluation re-derives each step's problem from these)."""

    gain: float
    k: float
    lam_max: float
    sigma0: float
    w0: float


def scales(inst: IkTrackingInstance, mp: dict) -> Scales:
    """The method parameters ``mp`` (relative, as the Params say) in the instance's units."""
    ell = inst.length_unit
    p = sum(1 for r in inst.rows if r < 3)
    G = mp.get("gain", GAIN.default) * inst.speed / inst.tol_pos if inst.tol_pos > 0 else 0.0
    return Scales(
        gain=min(G, 0.5 / inst.dt),
        k=mp.get("k", 0.0) * ell,
        lam_max=mp.get("lam_max", 0.0) * ell,
        sigma0=mp.get("sigma0", 0.0) * ell,
        w0=mp.get("w0", 0.0) * ell**p,
    )


def exact_inverse(J: np.ndarray, u: np.ndarray) -> np.ndarray:
    """5.15: J⁻¹ u when J is square (least squares if exactly singular), else J⁺ u."""
    if J.shape[0] == J.shape[1]:
        try:
            return np.linalg.solve(J, u)
        except np.linalg.LinAlgError:
            return np.linalg.lstsq(J, u, rcond=None)[0]
    return np.linalg.pinv(J) @ u


def dls_inverse(J: np.ndarray, u: np.ndarray, k: float) -> np.ndarray:
    """5.16–5.17: (JᵀJ + k²1)⁻¹Jᵀu (the kernel's DLS step, λ = k²); J⁻¹ u when k = 0."""
    if k <= 0.0:
        return exact_inverse(J, u)
    qd = dls_step(J, u, k * k)
    return qd if qd is not None else np.full(J.shape[1], np.nan)  # non-finite J: diverged


def prepare_jacobian_inverse(ctx: Ctx) -> Callable[[], IkTrackingOutput]:
    G = scales(ctx.instance, ctx.method_params).gain
    return lambda: closed_loop(ctx.instance, lambda J, u, q: exact_inverse(J, u), G)


def prepare_dls(ctx: Ctx) -> Callable[[], IkTrackingOutput]:
    sc = scales(ctx.instance, ctx.method_params)
    k = sc.k
    return lambda: closed_loop(ctx.instance, lambda J, u, q: dls_inverse(J, u, k), sc.gain)


def prepare_dls_adaptive(ctx: Ctx) -> Callable[[], IkTrackingOutput]:
    mp = ctx.method_params
    sc = scales(ctx.instance, mp)
    lam, sched = sc.lam_max, mp["schedule"]
    if sched == "chiaverini":
        s0 = sc.sigma0

        def inv(J, u, q):
            sig = np.linalg.svd(J, compute_uv=False)[-1]
            return dls_inverse(J, u, chiaverini_damping(sig, s0, lam))
    else:
        w0 = sc.w0

        def inv(J, u, q):
            return dls_inverse(J, u, nakamura_damping(manipulability(J), w0, lam))

    return lambda: closed_loop(ctx.instance, inv, sc.gain)
