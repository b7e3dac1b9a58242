"""Methods ``jacobian_inverse``, ``dls`` and ``dls_adaptive`` of the ``ik_tracking`` family: the
inverse J^# of the closed loop — J⁻¹ (5.15), damped least squares (5.16–5.17) with a constant
factor k, or with k raised near a singularity (Chiaverini: from σ_min; Nakamura & Hanafusa:
from the manipulability w)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.registry import Choice, Ctx, LogRange, Param
from problems.ik.common import chiaverini_damping, nakamura_damping
from problems.ik.tracking.instance import IkTrackingOutput
from problems.ik.tracking.loop import closed_loop
from problems.kinematics import dls_step, manipulability

DLS_PARAMS = (Param("k", "float", 0.05, "damping factor k", min=0.0, space=LogRange(1e-3, 1.0)),)
ADAPTIVE_PARAMS = (
    Param(
        "schedule",
        "str",
        "chiaverini",
        "damping schedule",
        choices=("chiaverini", "nakamura"),
        space=Choice("chiaverini", "nakamura"),
    ),
    Param("lam_max", "float", 0.05, "largest damping factor", min=0.0, space=LogRange(1e-3, 1.0)),
    Param(
        "sigma0",
        "float",
        0.1,
        "Chiaverini: σ_min threshold",
        min=1e-12,
        space=LogRange(1e-3, 1.0),
    ),
    Param(
        "w0",
        "float",
        0.1,
        "Nakamura: manipulability threshold",
        min=1e-12,
        space=LogRange(1e-3, 1.0),
    ),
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
    return lambda: closed_loop(ctx.instance, lambda J, u, q: exact_inverse(J, u))


def prepare_dls(ctx: Ctx) -> Callable[[], IkTrackingOutput]:
    k = ctx.method_params["k"]
    return lambda: closed_loop(ctx.instance, lambda J, u, q: dls_inverse(J, u, k))


def prepare_dls_adaptive(ctx: Ctx) -> Callable[[], IkTrackingOutput]:
    mp = ctx.method_params
    lam, sched = mp["lam_max"], mp["schedule"]
    if sched == "chiaverini":
        s0 = mp["sigma0"]

        def inv(J, u, q):
            sig = np.linalg.svd(J, compute_uv=False)[-1]
            return dls_inverse(J, u, chiaverini_damping(sig, s0, lam))
    else:
        w0 = mp["w0"]

        def inv(J, u, q):
            return dls_inverse(J, u, nakamura_damping(manipulability(J), w0, lam))

    return lambda: closed_loop(ctx.instance, inv)
