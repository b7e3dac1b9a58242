"""Method ``qp`` of the ``ik_targets`` family: each Newton step a QP,
min ½‖Jδ − e‖² + ½λ‖δ‖²  s.t.  q_min ≤ q + δ ≤ q_max, with Chan's damping λ = kE (+1e-6)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.backends import make_qp
from bench.backends.qp import QP
from bench.registry import Ctx, LogRange, Param
from problems.ik.targets.attempts import iterative_attempt, run_targets
from problems.ik.targets.instance import IkTargetsOutput

QP_PARAMS = (Param("k", "float", 0.1, "Chan damping gain", min=0.0, space=LogRange(1e-3, 1.0)),)


def prepare_qp(ctx: Ctx) -> Callable[[], IkTargetsOutput]:
    """The backend object (setup); ``solve`` runs every target, one QP per iteration."""
    inst = ctx.instance
    backend = make_qp(ctx.backend, ctx.settings, ctx.time_limit)
    k = ctx.method_params["k"]
    qmin, qmax = inst.robot.q_min, inst.robot.q_max
    acc = {"solver": 0.0, "call": 0.0, "fail": 0, "status": ""}
    eye = np.eye(inst.robot.n)

    def step(J, e, E, q):
        lam = k * E + 1e-6
        res = backend.solve(
            QP(P=J.T @ J + lam * eye, q=-(J.T @ e), lb=qmin - q, ub=qmax - q), residuals=False
        )
        acc["solver"] += res.solve_time_s if res.solve_time_s == res.solve_time_s else 0.0
        acc["call"] += res.call_time_s
        if not res.found or res.x is None:
            acc["fail"] += 1
            acc["status"] = res.status
            return None
        return np.clip(q + res.x, qmin, qmax) - q  # solver tolerance: stay inside the box

    att = iterative_attempt(inst, step)

    def solve():
        acc.update(solver=0.0, call=0.0, fail=0, status="")
        out = run_targets(inst, att)
        out.qp_solver_time_s, out.qp_call_time_s = acc["solver"], acc["call"]
        out.solver_status = f"{acc['fail']} QP failures" + (
            f" (last: {acc['status']})" if acc["fail"] else ""
        )
        return out

    return solve
