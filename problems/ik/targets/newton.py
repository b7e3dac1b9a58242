"""Methods ``newton_pinv``, ``dls`` and ``lm`` of the ``ik_targets`` family: Newton-type
iterations on the angle-axis pose error, δ = J⁺e (Newton–Raphson) or the kernel's damped
least-squares step δ = Jᵀ(JJᵀ + λ1)⁻¹e (seed 5.17) with a constant λ (``dls``) or a damping
schedule (``lm``: Wampler constant, Chan λ = kE, Sugihara λ = E + k). ``lm`` also runs
compiled to C (backend casadi:codegen, problems/ik/codegen.py): the same algorithm."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from bench.registry import Choice, Ctx, LogRange, Param
from problems.ik import codegen
from problems.ik.common import LM_DEFAULT_K, LM_SCHEDULES, lm_coefficients, lm_schedule
from problems.ik.targets.attempts import (
    Attempt,
    Step,
    iterative_attempt,
    run_targets,
    solve_target,
)
from problems.ik.targets.instance import IkTargetsOutput
from problems.kinematics import dls_step

DLS_PARAMS = (Param("lam", "float", 0.05, "damping λ", min=0.0, space=LogRange(1e-3, 1.0)),)
#: the damping gain of an LM schedule (0 = that schedule's default)
LM_K = Param(
    "k",
    "float",
    0.0,
    "damping gain of the schedule (0 = the schedule's default: "
    "wampler 1e-3, chan 0.1, sugihara 1e-3)",
    min=0.0,
    space=LogRange(1e-4, 1.0),
)
LM_SCHEDULE = Param(
    "schedule",
    "str",
    "chan",
    "damping schedule",
    choices=LM_SCHEDULES,
    space=Choice(*LM_SCHEDULES),
)
LM_PARAMS = (LM_SCHEDULE, LM_K)


def damped_step(lam_of_E: Callable[[float], float]) -> Step:
    """The DLS / LM step with λ from the schedule ``lam_of_E(E)``; least squares (lstsq)
    where λ = 0 or the Cholesky factorisation fails."""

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


def lm_gain(mp: dict) -> float:
    """The schedule's gain k (its default when the parameter is 0)."""
    return mp["k"] if mp["k"] > 0 else LM_DEFAULT_K[mp["schedule"]]


def lm_attempt(ctx: Ctx) -> Attempt:
    """The numpy LM attempt of method ``lm`` (schedule and k from the method parameters)."""
    sched, k = ctx.method_params["schedule"], lm_gain(ctx.method_params)
    return iterative_attempt(ctx.instance, damped_step(lm_schedule(sched, k)))


def prepare_lm(ctx: Ctx) -> Callable[[], IkTargetsOutput]:
    inst = ctx.instance
    att = lm_attempt(ctx)
    if ctx.backend == codegen.BACKEND:
        return _prepare_lm_codegen(ctx, att)
    return lambda: run_targets(inst, att)


def _prepare_lm_codegen(ctx: Ctx, numpy_attempt: Attempt) -> Callable[[], IkTargetsOutput]:
    """``lm`` compiled (problems/ik/codegen.py): the same algorithm, one C call per target;
    a target whose Cholesky factorisation fails is solved by the numpy path (``fallbacks``
    in solver_status).  Generating and compiling (or loading the cached .so) is setup, in
    ``build_time_s``; the timed call per target runs all its attempts in C."""
    inst = ctx.instance
    lib = codegen.load(inst.robot, inst.planar)
    N, n = inst.n_targets, inst.robot.n
    R = inst.q_restart.shape[1]
    a, b = lm_coefficients(ctx.method_params["schedule"], lm_gain(ctx.method_params))
    c = np.array([a, b, inst.tol_pos**2, inst.tol_rot**2, float(inst.combined_stop)])
    T = np.ascontiguousarray(inst.targets, float)
    q0 = np.ascontiguousarray(inst.q0, float)
    qr = np.ascontiguousarray(inst.q_restart, float)
    qmin = np.ascontiguousarray(inst.robot.q_min, float)
    qmax = np.ascontiguousarray(inst.robot.q_max, float)
    rev = inst.revolute.astype(float)
    q_out = np.zeros((N, n))
    info = np.zeros((N, 3), np.intc)
    # raw addresses: the timed loop does integer arithmetic and one ctypes call per target
    pT, pq0, pqr, pc = T.ctypes.data, q0.ctypes.data, qr.ctypes.data, c.ctypes.data
    pmin, pmax, prev = qmin.ctypes.data, qmax.ctypes.data, rev.ctypes.data
    pout, pinfo = q_out.ctypes.data, info.ctypes.data
    sT, sq, sr, si = 16 * 8, n * 8, R * n * 8, 3 * info.itemsize
    fn, max_iter, budget = lib._target, inst.max_iter, inst.budget_ns
    keep = (lib, T, q0, qr, c, qmin, qmax, rev, q_out, info)  # the raw addresses' owners

    def solve(_keep=keep):
        t_out = np.zeros(N)
        fallback = []
        clock = time.perf_counter_ns
        for i in range(N):
            t0 = clock()
            if (
                fn(
                    pT + i * sT,
                    pq0 + i * sq,
                    pqr + i * sr,
                    R,
                    pc,
                    max_iter,
                    pmin,
                    pmax,
                    prev,
                    pout + i * sq,
                    pinfo + i * si,
                    budget,
                )
                == 2
            ):
                q, its, rs, ok = solve_target(inst, numpy_attempt, i, t0 + budget)
                q_out[i] = q
                info[i] = its, rs, ok
                fallback.append(i)
            t_out[i] = (clock() - t0) * 1e-9
        out = IkTargetsOutput(
            q_out.copy(),
            t_out,
            info[:, 0].astype(int),
            info[:, 1].astype(int),
            info[:, 2].astype(bool),
        )
        out.solver_status = ("C library from the cache" if lib.cached else "C library compiled") + (
            f"; {len(fallback)} targets fell back to numpy" if fallback else ""
        )
        out.build_time_s = lib.gen_time_s + lib.compile_time_s
        return out

    return solve
