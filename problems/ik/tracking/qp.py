"""Method ``qp`` of the ``ik_tracking`` family: the DLS objective with joint velocity bounds,
min ½‖J q̇ − u‖² + ½k²‖q̇‖²  s.t.  −q̇_max ≤ q̇ ≤ q̇_max, one QP per step (warm-started)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.backends import make_qp
from bench.backends.qp import QP
from bench.registry import Ctx, LogRange, Param
from problems.ik.tracking.instance import IkTrackingOutput
from problems.ik.tracking.loop import closed_loop

QP_PARAMS = (Param("k", "float", 0.05, "damping factor k", min=0.0, space=LogRange(1e-3, 1.0)),)


def prepare_qp(ctx: Ctx) -> Callable[[], IkTrackingOutput]:
    """The backend object (setup); ``solve`` runs the closed loop with one QP per step."""
    inst = ctx.instance
    backend = make_qp(ctx.backend, ctx.settings, ctx.time_limit)
    k2 = ctx.method_params["k"] ** 2
    qdm = inst.robot.qd_max
    eye = np.eye(inst.robot.n)
    acc = {"solver": 0.0, "call": 0.0, "fail": 0}
    prev = {"x": None}

    def inv(J, u, q):
        res = backend.solve(
            QP(P=J.T @ J + k2 * eye, q=-(J.T @ u), lb=-qdm, ub=qdm),
            initvals=prev["x"],
            residuals=False,
        )
        acc["solver"] += res.solve_time_s if res.solve_time_s == res.solve_time_s else 0.0
        acc["call"] += res.call_time_s
        if not res.found or res.x is None:
            acc["fail"] += 1
            x = np.zeros(len(q))  # a failed step holds still
        else:
            x = np.clip(res.x, -qdm, qdm)
        prev["x"] = x
        return x

    def solve():
        acc.update(solver=0.0, call=0.0, fail=0)
        prev["x"] = None
        out = closed_loop(inst, inv)
        out.qp_solver_time_s, out.qp_call_time_s, out.qp_failures = (
            acc["solver"],
            acc["call"],
            acc["fail"],
        )
        return out

    return solve
