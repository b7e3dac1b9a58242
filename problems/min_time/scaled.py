"""Methods ``poly345`` and ``cycloidal`` of the ``min_time`` family: the seed's normal forms
(§5.2–§5.3), the path scaled uniformly in time; T from the peak-ratio formulas (5.3–5.6, exact
for a straight line, peaks sampled for a curved path) for the kinematic limits (jerk: q⃛ T³ =
q' σ‴ + 3 q'' σ' σ'' + q‴ σ'³, the seed's σ‴ of §5.2.1 / §5.3), then a bisection on T for
torque."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from bench.registry import Ctx
from problems.min_time.instance import MinTimeInstance, MinTimeOutput, on_path
from problems.min_time.trajectory import (
    JERKS,
    NORMAL_FORMS,
    ScaledTimeLaw,
    min_duration_straight,
)


def scaled_duration(inst: MinTimeInstance, form: str, samples: int = 2001):
    """(status, T, message, bisection iterations) for the normal form ``form`` scaled to the
    path: kinematic T from peak ratios (exact 5.3–5.6 on a straight line), then bisection on T
    until the sampled torques hold (τ(T) = g + (m σ'' + c σ'²)/T², monotone in T)."""
    tau_ = np.linspace(0.0, 1.0, samples)
    s, ds, dds = NORMAL_FORMS[form](tau_)
    qs, qss = inst.path(s, 1), inst.path(s, 2)
    if inst.straight:
        dq = inst.path(np.array([1.0]))[0] - inst.path(np.array([0.0]))[0]
        T = min_duration_straight(dq, inst.qd_max, inst.qdd_max, form, inst.qddd_max)
    else:
        T = 0.0
        if inst.qd_max is not None:
            T = max(T, float(np.max(np.abs(qs * ds[:, None]) / inst.qd_max)))
        if inst.qdd_max is not None:
            acc = np.abs(qss * (ds**2)[:, None] + qs * dds[:, None])
            T = max(T, math.sqrt(float(np.max(acc / inst.qdd_max))))
        if inst.qddd_max is not None:  # q⃛ T³ = q' σ‴ + 3 q'' σ' σ'' + q‴ σ'³ (sampled)
            d3 = JERKS[form](tau_)
            jk = np.abs(
                qs * d3[:, None]
                + 3 * qss * (ds * dds)[:, None]
                + inst.path(s, 3) * (ds**3)[:, None]
            )
            T = max(T, float(np.cbrt(np.max(jk / inst.qddd_max))))
    if inst.tau_max is None:
        return "ok", T, "", 0
    m, c, g = inst.path_dynamics(s)
    h = m * dds[:, None] + c * (ds**2)[:, None]
    if np.any(np.abs(g) > inst.tau_max):
        k, j = np.unravel_index(np.argmax(np.abs(g) / inst.tau_max), g.shape)
        return (
            "infeasible",
            math.nan,
            f"gravity load {abs(g[k, j]):.3g} N·m at s = {s[k]:.3g} exceeds joint {j + 1}'s "
            f"torque limit {inst.tau_max[j]:.3g} N·m at any time scaling",
            0,
        )

    def ok(T_):
        return bool(np.all(np.abs(g + h / T_**2) <= inst.tau_max))

    lo = max(T, 1e-9)
    if ok(lo):
        return "ok", lo, "", 0
    hi = 2 * lo
    while not ok(hi):
        lo, hi = hi, 2 * hi
    it = 0
    while hi - lo > 1e-10 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
        it += 1
    return "ok", hi, "", it


def _prepare_scaled(ctx: Ctx, form: str) -> Callable[[], MinTimeOutput]:
    inst: MinTimeInstance = ctx.instance
    samples = max(2001, len(inst.grid))

    def solve():
        st, T, msg, it = scaled_duration(inst, form, samples)
        if st != "ok":
            return MinTimeOutput(st, st, msg, iterations=it)
        law = ScaledTimeLaw(form, T)
        tt = np.linspace(0.0, T, 401)
        sv, sdv, _ = law(tt)
        return MinTimeOutput(
            "ok",
            "closed form" if it == 0 else "bisection",
            "",
            T,
            on_path(inst, law),
            np.column_stack([sv, sdv]),
            it,
            T,
        )

    return solve


def prepare_poly345(ctx: Ctx) -> Callable[[], MinTimeOutput]:
    return _prepare_scaled(ctx, "poly345")


def prepare_cycloidal(ctx: Ctx) -> Callable[[], MinTimeOutput]:
    return _prepare_scaled(ctx, "cycloidal")
