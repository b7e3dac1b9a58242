"""Method ``lm`` of the ``ik_targets`` family: Levenberg–Marquardt on the angle-axis pose error,
with the joint limits inside the iteration, on a scale-free error, and an attempt that gives up
when it stalls.  Backend numpy (this module) and casadi:codegen (the same algorithm compiled
to C, problems/ik/codegen.py; the tests compare their iterates to 1e-9).

One attempt from ``q`` (at most ``max_iter`` steps, the stop test checked before each):

1. ``T, J = FK(q)``; ``e = [p_d − p; log3(R_d Rᵀ)]`` (planar arms: rows x, y, ω_z); stop when
   ‖e_p‖ ≤ tol_p and ‖e_o‖ ≤ tol_o (or the instance's combined test);
2. scale-free error and Jacobian: ``e_w = W e``, ``J_w = W J S`` with W = 1/L on the position
   rows and S = L on the prismatic joints' columns (L = the robot's reach with ``scale =
   reach``, 1 m with ``scale = none``): position errors and prismatic travel in units of the
   reach, so that a robot scaled by s runs the same iterates and ``E = ½ e_wᵀe_w`` is
   dimensionless whatever the robot's size;
3. damping λ = a·E + b (the schedule: Chan λ = kE, Wampler λ = k, Sugihara λ = E + k) and the
   step ``u = (J_wᵀJ_w + λ1)⁻¹ J_wᵀ e_w`` — solved as ``J_wᵀ(J_wJ_wᵀ + λ1)⁻¹e_w`` when n ≥ m,
   the smaller Cholesky factorisation (LAPACK dposv; least squares where it fails); δ = S u;
4. joint limits (``limits = active``, a one-pass active set): revolute joints that the step
   takes out of their range are first shifted by 2π where that brings them in; the joints still
   outside are moved to their limit (δ_j = clip(q_j + δ_j) − q_j) and held there, and the step
   is solved again for the other joints on the error that is left (``e_w − J_w S⁻¹δ_fixed``);
   the result is wrapped and clipped into the limits.  ``limits = reject`` takes the free step
   (as rtb's ik_LM does; a converged answer outside the limits is rejected by the restart loop);
5. stall: with ``stall = s > 0`` the attempt gives up when E has not halved over the last s
   iterations (a restart is cheaper than crawling along a limit or into a local minimum; E
   may rise for a step or two on the way to an answer, hence a window, not a step);
6. no iteration starts once the target's time budget is spent (an answer after it is no
   success, evaluate.py).

Why (issue 24, measured on example-robot-data arms outside the catalog, 1,000 targets, seed 1,
restarts capped at the instance's 100, no time limit; the chains as they were before the
default chains moved to the flange: z1 with its gripper joint, Baxter with its finger): with
free steps most failing attempts converged *outside* the joint limits and were rejected (z1:
87 of 101 attempts on one target); with the active set most attempts converge inside.
Attempts per target, free steps (rtb's way, Chan k = 0.1 on errors in m and rad) → this lm:
z1 6.8 → 2.2 (9 → 0 targets missed), tiago_no_hand 13.6 → 1.7 (21 → 0), Baxter, whose chain
ended in a 2 cm finger slide, 57 → 1.6 (322 → 0), panda 3.4 → 1.8 (1 → 0).  The defaults
(k = 0.003, stall = 8) were chosen on develop seeds 0–7 of 15 robots (120,000 targets): no
target missed, where k = 0.01 with stall = 5 missed 2 (a target at a corner of z1's joint box
needs the smaller damping; one of Panda's the longer stall window).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv as _dposv

from bench.registry import Choice, Ctx, IntRange, LogRange, Param
from problems.ik import codegen
from problems.ik.common import LM_SCHEDULES, lm_coefficients
from problems.ik.targets.attempts import Attempt, run_targets, solve_target
from problems.ik.targets.instance import IkTargetsInstance, IkTargetsOutput
from problems.kinematics import PLANAR_POSE, fk_jacobian_function, pose_error

#: default gain k of each schedule on the scale-free error E (position in units of the reach)
LM_DEFAULT_K = {"wampler": 1e-3, "chan": 0.003, "sugihara": 1e-3}
LM_PARAMS = (
    Param(
        "schedule",
        "str",
        "chan",
        "damping schedule",
        choices=LM_SCHEDULES,
        space=Choice(*LM_SCHEDULES),
    ),
    Param(
        "k",
        "float",
        0.0,
        "damping gain of the schedule on the scale-free E = ½‖e_w‖² (position error in units "
        "of the length `scale`; 0 = the schedule's default: chan 0.003, wampler 1e-3, "
        "sugihara 1e-3)",
        min=0.0,
        space=LogRange(1e-4, 1.0),
    ),
    Param(
        "limits",
        "str",
        "active",
        "joint limits in the iteration: active = a step's joints that leave their range are "
        "held at the limit and the step re-solved for the others; reject = free steps, an "
        "answer outside the limits is rejected (rtb ik_LM's way)",
        choices=("active", "reject"),
        space=Choice("active", "reject"),
    ),
    Param(
        "stall",
        "int",
        8,
        "give an attempt up when E has not halved over this many iterations (0 = never): a "
        "count of iterations, the same for every robot",
        min=0,
        max=64,
        space=IntRange(0, 32),
    ),
    Param(
        "scale",
        "str",
        "reach",
        "length L that normalises position errors and prismatic joints: the robot's reach "
        "(max distance from joint 1 to the tool, so a robot scaled by s runs the same "
        "iterates) or 1 m (none)",
        choices=("reach", "none"),
    ),
)


@dataclass(frozen=True)
class LmConfig:
    """The numbers one LM attempt runs on (the compiled path gets the same, :meth:`vector`)."""

    a: float  # λ = a·E + b
    b: float
    length: float  # L, m
    stall: int
    active: bool

    def vector(self, inst: IkTargetsInstance) -> np.ndarray:
        """``c`` of the compiled attempt: [a, b, tol_p², tol_o², combined, L, stall, active]."""
        return np.array(
            [
                self.a,
                self.b,
                inst.tol_pos**2,
                inst.tol_rot**2,
                float(inst.combined_stop),
                self.length,
                float(self.stall),
                float(self.active),
            ]
        )


def lm_config(inst: IkTargetsInstance, mp: dict) -> LmConfig:
    """The attempt's numbers from the method parameters (k = 0: the schedule's default)."""
    k = mp["k"] if mp["k"] > 0 else LM_DEFAULT_K[mp["schedule"]]
    a, b = lm_coefficients(mp["schedule"], k)
    length = float(inst.robot.reach) if mp["scale"] == "reach" else 1.0
    return LmConfig(a, b, length, int(mp["stall"]), mp["limits"] == "active")


def lm_solve(J: np.ndarray, e: np.ndarray, lam: float) -> np.ndarray:
    """u = (JᵀJ + λ1)⁻¹ Jᵀ e by the smaller Cholesky system (m×m when n ≥ m), least squares
    where the factorisation fails."""
    m, n = J.shape
    if n >= m:
        M = J.dot(J.T)
        M.ravel()[:: m + 1] += lam
        _, x, info = _dposv(M, e, overwrite_a=1)
        if info == 0:
            return J.T.dot(x)
    else:
        M = J.T.dot(J)
        M.ravel()[:: n + 1] += lam
        _, x, info = _dposv(M, J.T.dot(e), overwrite_a=1)
        if info == 0:
            return x
    return np.linalg.lstsq(J, e, rcond=None)[0]


def lm_attempt(inst: IkTargetsInstance, cfg: LmConfig) -> Attempt:
    """The numpy attempt (module doc, steps 1–6): ``(T_d, q_start, deadline_ns) -> (q,
    converged, iterations)``."""
    r = inst.robot
    fkj = fk_jacobian_function(r.model)
    planar, combined = inst.planar, inst.combined_stop
    tp2, tr2 = inst.tol_pos**2, inst.tol_rot**2
    tmin2 = min(tp2, tr2)
    rows = list(PLANAR_POSE)
    w = np.array([1.0 / cfg.length] * (2 if planar else 3) + [1.0] * (1 if planar else 3))
    wcol = w[:, None]
    rev = inst.revolute
    s = np.where(rev, 1.0, cfg.length)
    qmin, qmax = r.q_min, r.q_max
    a, b, stall, active, max_iter = cfg.a, cfg.b, cfg.stall, cfg.active, inst.max_iter
    clock = time.perf_counter_ns
    hist = np.zeros(max(stall, 1))
    two_pi = 2.0 * math.pi

    def inside(q: np.ndarray) -> np.ndarray | None:
        """q wrapped by 2π where that brings a revolute joint into its range (common.py's
        wrap_into_limits, the same arithmetic), and the joints still outside; None when every
        joint is inside (then q is unchanged: the common case costs two comparisons)."""
        out = (q < qmin) | (q > qmax)
        if not out.any():
            return None
        bad = out & rev
        if bad.any():
            qb = q[bad]
            c = qb + np.ceil((qmin[bad] - qb) / two_pi) * two_pi
            q[bad] = np.where(c <= qmax[bad], c, qb)
            out = (q < qmin) | (q > qmax)
        return out

    def attempt(Td, q_start, deadline_ns=0):
        Rd, pd = Td[:3, :3], Td[:3, 3]
        q = q_start.copy()
        e6 = np.empty(6)
        for it in range(max_iter + 1):
            T, J = fkj(q)
            pose_error(T, pd, Rd, e6)
            if planar:
                ee, J = e6[rows], J[rows]
                conv = ee[0] * ee[0] + ee[1] * ee[1] <= tp2 and ee[2] * ee[2] <= tr2
            else:
                ee = e6
                conv = ee[:3].dot(ee[:3]) <= tp2 and ee[3:].dot(ee[3:]) <= tr2
            if combined:
                conv = ee.dot(ee) < tmin2
            if conv:
                return q, True, it
            if it == max_iter or (deadline_ns and clock() >= deadline_ns):
                return q, False, it
            ew = ee * w
            Jw = J * wcol * s
            E = 0.5 * ew.dot(ew)
            if stall:
                if it >= stall and E > 0.5 * hist[it % stall]:
                    return q, False, it
                hist[it % stall] = E
            lam = a * E + b
            d = s * lm_solve(Jw, ew, lam)
            qn = q + d
            if active:
                out = inside(qn)
                if out is not None:
                    if out.any():
                        keep = ~out
                        fixed = np.where(out, np.minimum(np.maximum(qn, qmin), qmax) - q, 0.0)
                        u = lm_solve(Jw * keep, ew - Jw.dot(fixed / s), lam)
                        d = np.where(keep, s * u, fixed)
                        qn = q + d
                        inside(qn)
                    qn = np.minimum(np.maximum(qn, qmin), qmax)
            if not np.isfinite(qn).all():
                return q_start.copy(), False, it + 1
            q = qn
        return q, False, max_iter  # not reached: the loop returns at it == max_iter

    return attempt


def prepare_lm(ctx: Ctx) -> Callable[[], IkTargetsOutput]:
    """numpy: the attempt loop in Python; casadi:codegen: :func:`_prepare_lm_codegen`."""
    inst = ctx.instance
    cfg = lm_config(inst, ctx.method_params)
    att = lm_attempt(inst, cfg)
    if ctx.backend == codegen.BACKEND:
        return _prepare_lm_codegen(ctx, cfg, att)
    return lambda: run_targets(inst, att)


def _prepare_lm_codegen(
    ctx: Ctx, cfg: LmConfig, numpy_attempt: Attempt
) -> Callable[[], IkTargetsOutput]:
    """``lm`` compiled (problems/ik/codegen.py): the same algorithm, one C call per target
    with the target's deadline (``perf_counter_ns`` and the C loop read the same monotonic
    clock); a target whose Cholesky factorisation fails is solved by the numpy path
    (``fallbacks`` in solver_status).  Generating and compiling (or loading the cached .so) is
    setup, in ``build_time_s``; the timed call per target runs all its attempts in C."""
    inst = ctx.instance
    lib = codegen.load(inst.robot, inst.planar)
    N, n = inst.n_targets, inst.robot.n
    R = inst.q_restart.shape[1]
    c = cfg.vector(inst)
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
    fn, max_iter, budget, same_clock = lib._target, inst.max_iter, inst.budget_ns, lib.same_clock
    keep = (lib, T, q0, qr, c, qmin, qmax, rev, q_out, info)  # the raw addresses' owners

    def solve(_keep=keep):
        t_out = np.zeros(N)
        fallback = []
        clock = time.perf_counter_ns
        for i in range(N):
            t0 = clock()
            st = fn(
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
                t0 + budget if same_clock else -budget,
            )
            if st == 2:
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
