"""Method ``nlp`` of the ``ik_targets`` family: a casadi NLP on the pose error with joint
bounds, built once with the target as parameter p (position and rotation matrix):
min ‖p_d − p(q)‖² + ½‖R_d − R(q)‖²_F (≈ ‖Δp‖² + θ²); success re-checked by FK."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.backends.nlp import nlp_backend
from bench.registry import Ctx
from problems.ik.targets.attempts import run_targets
from problems.ik.targets.instance import IkTargetsOutput
from problems.kinematics import error_norms, fk_function


def nlp_options(backend: str, max_iter: int) -> dict:
    """Ipopt's budget for one attempt (3 × max_iter, at least 50) and a tight tolerance."""
    if backend == "casadi:ipopt":
        return {
            "ipopt": {
                "max_iter": max(3 * max_iter, 50),
                "print_level": 0,
                "tol": 1e-14,
                "acceptable_iter": 0,
            }
        }
    return {}


def prepare_nlp(ctx: Ctx) -> Callable[[], IkTargetsOutput]:
    """Build the NLP once (setup); ``solve`` solves it from every start of every target."""
    import casadi as ca

    inst = ctx.instance
    r = inst.robot
    fk = r.casadi_fk()
    q = ca.SX.sym("q", r.n)
    p = ca.SX.sym("p", 12)
    T = fk(q)
    pd, Rd = p[:3], ca.reshape(p[3:], 3, 3)
    if inst.planar:
        dp = pd[:2] - T[:2, 3]
        dR = Rd[:2, :2] - T[:2, :2]
    else:
        dp = pd - T[:3, 3]
        dR = Rd - T[:3, :3]
    f = ca.sumsqr(dp) + 0.5 * ca.sumsqr(dR)
    nb = nlp_backend(
        ctx.backend,
        ctx.settings,
        ctx.time_limit,
        options=nlp_options(ctx.backend, inst.max_iter),
    )
    h = nb.build({"x": q, "f": f, "p": p})
    lbx, ubx = r.q_min, r.q_max
    fkn = fk_function(r.model)
    acc = {"solver": 0.0, "call": 0.0}

    def attempt(Td, q_start, deadline_ns=0):  # one Ipopt solve cannot stop at the deadline
        pv = np.concatenate([Td[:3, 3], Td[:3, :3].ravel(order="F")])
        res = nb.solve(h, q_start, lbx, ubx, p=pv)
        acc["solver"] += res.solve_time_s
        acc["call"] += res.call_time_s
        if res.x is None:
            return q_start.copy(), False, res.iterations or 0
        qx = np.clip(res.x, lbx, ubx)
        ep, er = error_norms(fkn(qx), Td[:3, 3], Td[:3, :3], inst.planar)
        return qx, bool(ep <= inst.tol_pos and er <= inst.tol_rot), res.iterations or 0

    def solve():
        acc.update(solver=0.0, call=0.0)
        out = run_targets(inst, attempt)
        out.qp_solver_time_s, out.qp_call_time_s = acc["solver"], acc["call"]
        return out

    return solve
