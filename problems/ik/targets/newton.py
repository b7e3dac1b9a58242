"""Methods ``newton_pinv`` and ``dls`` of the ``ik_targets`` family, the baselines: Newton
iterations on the angle-axis pose error, δ = J⁺e (Newton–Raphson) or the kernel's damped
least-squares step δ = Jᵀ(JJᵀ + λ1)⁻¹e (seed 5.17) with a constant λ; free steps, an answer
outside the joint limits rejected by the restart loop.  Method ``lm`` is problems/ik/targets/lm.py."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.registry import Ctx, LogRange, Param
from problems.ik.targets.attempts import Step, iterative_attempt, run_targets
from problems.ik.targets.instance import IkTargetsOutput
from problems.kinematics import dls_step

DLS_PARAMS = (Param("lam", "float", 0.05, "damping λ", min=0.0, space=LogRange(1e-3, 1.0)),)


def damped_step(lam_of_E: Callable[[float], float]) -> Step:
    """The DLS step with λ from ``lam_of_E(E)``; least squares (lstsq) where λ = 0 or the
    Cholesky factorisation fails."""

    def step(J, e, E, q):
        lam = lam_of_E(E)
        if lam > 0.0:
            d = dls_step(J, e, lam)
            if d is not None:
                return d
        return np.linalg.lstsq(J, e, rcond=None)[0]

    return step


def prepare_newton_pinv(ctx: Ctx) -> Callable[[], IkTargetsOutput]:
    inst = ctx.instance
    att = iterative_attempt(inst, lambda J, e, E, q: np.linalg.pinv(J).dot(e))
    return lambda: run_targets(inst, att)


def prepare_dls(ctx: Ctx) -> Callable[[], IkTargetsOutput]:
    inst = ctx.instance
    lam2 = ctx.method_params["lam"] ** 2  # seed eq. 5.17: k² added to JᵀJ
    att = iterative_attempt(inst, damped_step(lambda E: lam2))
    return lambda: run_targets(inst, att)
