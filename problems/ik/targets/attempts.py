"""The outer loops every ``ik_targets`` method shares: per target, an attempt from the initial
guess and then from the restart configurations until one converges inside the joint limits (a
converged answer outside them is first wrapped by 2π, otherwise rejected) while the target's
time budget lasts (no attempt starts after it is spent, and an iterative attempt starts no
iteration after it: an answer after the budget is no success, evaluate.py); and the
Newton-type attempt ``q ← q + step(J, e, E, q)`` of the numpy baselines. ``perf_counter_ns``
per target."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from problems.ik.common import within, wrap_into_limits
from problems.ik.targets.instance import IkTargetsInstance, IkTargetsOutput
from problems.kinematics import PLANAR_POSE, fk_jacobian_function, pose_error

#: ``attempt(T_d, q_start, deadline_ns) -> (q, converged, iterations)``; an attempt that can
#: stop between iterations starts none once ``perf_counter_ns() ≥ deadline_ns`` (0: none)
Attempt = Callable[[np.ndarray, np.ndarray, int], tuple[np.ndarray, bool, int]]
#: ``step(J, e, E, q) -> δ`` (None: give up this attempt), E = ½ eᵀe
Step = Callable[[np.ndarray, np.ndarray, float, np.ndarray], np.ndarray | None]


def run_targets(inst: IkTargetsInstance, attempt: Attempt) -> IkTargetsOutput:
    """Every target in turn (the timed loop of most methods)."""
    N, n = inst.n_targets, inst.robot.n
    q_out = np.zeros((N, n))
    t_out = np.zeros(N)
    it_out = np.zeros(N, dtype=int)
    rs_out = np.zeros(N, dtype=int)
    ok_out = np.zeros(N, dtype=bool)
    clock = time.perf_counter_ns
    budget = inst.budget_ns
    for i in range(N):
        t0 = clock()
        q, its, a, ok = solve_target(inst, attempt, i, t0 + budget)
        t_out[i] = (clock() - t0) * 1e-9
        q_out[i], it_out[i], rs_out[i], ok_out[i] = q, its, a, ok
    return IkTargetsOutput(q_out, t_out, it_out, rs_out, ok_out)


def solve_target(inst: IkTargetsInstance, attempt: Attempt, i: int, deadline_ns: int = 0):
    """One target: attempts from q0 then the restarts -> (q, iterations, restarts, ok); no
    restart starts once ``perf_counter_ns() ≥ deadline_ns`` (0: no deadline)."""
    R = inst.q_restart.shape[1]
    qmin, qmax, rev = inst.robot.q_min, inst.robot.q_max, inst.revolute
    Td = inst.targets[i]
    its = 0
    q = inst.q0[i]
    a = 0
    ok = False
    while True:
        q_start = inst.q0[i] if a == 0 else inst.q_restart[i, a - 1]
        q, conv, k = attempt(Td, q_start, deadline_ns)
        its += k
        if conv:
            q = wrap_into_limits(q, qmin, qmax, rev)
            if within(q, qmin, qmax, 0.0):
                ok = True
                break
        if a >= R or (deadline_ns and time.perf_counter_ns() >= deadline_ns):
            break
        a += 1
    return q, its, a, ok


def iterative_attempt(inst: IkTargetsInstance, step: Step) -> Attempt:
    """Newton-type attempt: ``q ← q + step(J, e, E, q)`` until the error is within tolerance
    (checked before each step), ``max_iter`` steps or the deadline; a planar arm on the rows
    (x, y, ω_z). The test is per component (‖e_p‖² ≤ tol_p², ‖e_o‖² ≤ tol_o²), or with
    ``stop_test = combined`` rtb ik_LM's ½‖e‖² < ½·min(tol)² (strict)."""
    fkj = fk_jacobian_function(inst.robot.model)
    tp2, tr2, max_iter = inst.tol_pos**2, inst.tol_rot**2, inst.max_iter
    tmin2 = min(tp2, tr2)
    planar, combined = inst.planar, inst.combined_stop
    rows = list(PLANAR_POSE)
    clock = time.perf_counter_ns

    def attempt(Td, q_start, deadline_ns=0):
        Rd, pd = Td[:3, :3], Td[:3, 3]
        q = q_start.copy()
        e = np.empty(6)
        ep, eo = e[:3], e[3:]
        for it in range(max_iter + 1):
            T, J = fkj(q)
            pose_error(T, pd, Rd, e)
            if planar:
                ee, JJ = e[rows], J[rows]
                if combined:
                    if ee.dot(ee) < tmin2:
                        return q, True, it
                elif ee[0] * ee[0] + ee[1] * ee[1] <= tp2 and ee[2] * ee[2] <= tr2:
                    return q, True, it
            else:
                ee, JJ = e, J
                if combined:
                    if e.dot(e) < tmin2:
                        return q, True, it
                elif ep.dot(ep) <= tp2 and eo.dot(eo) <= tr2:
                    return q, True, it
            if it == max_iter or (deadline_ns and clock() >= deadline_ns):
                return q, False, it
            d = step(JJ, ee, 0.5 * ee.dot(ee), q)
            if d is None:
                return q, False, it + 1
            q = q + d
            if not np.isfinite(q).all():
                return q_start.copy(), False, it + 1
        return q, False, max_iter  # not reached: the loop returns at it == max_iter

    return attempt
