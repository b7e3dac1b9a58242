"""The step-wise control loop shared by ``pinv``, ``gradient_projection`` and ``qp``.

Each step: one pinocchio pass for (T, J) (problems/kinematics.py), the task error e on the
task rows, v = ẋ_d + K e, q̇ from the method's law, q_{k+1} = q_k + Δt q̇_k on the path's own
time grid; ``perf_counter_ns`` around every step. A leaf module: the methods import it.
"""

from __future__ import annotations

from time import perf_counter_ns

import numpy as np

from problems.kinematics import ManipulabilityGradient, fk_jacobian_function, pose_error
from problems.redundancy.instance import RedundancyInstance, RedundancyOutput
from problems.redundancy.laws import gradient_projection_velocity, pinv_velocity
from problems.redundancy.scales import clik_gain


def run_steps(
    inst: RedundancyInstance,
    law: str,
    k_w: float = 0.0,
    qp_step=None,
    K: float | None = None,
) -> RedundancyOutput:
    """Integrate the law ``law`` ("pinv" | "gradient_projection" | "qp") along the path, with
    the error gain ``K`` (1/s; None: the default of scales.clik_gain) and, for
    gradient_projection, the null-space gain ``k_w``.

    For "qp", ``qp_step(q, J_r, v, ∇w) -> q̇`` (None when the step fails) with ``reset()`` and
    ``output(t, Q, step_ns, failed_at=None)`` (problems/redundancy/qp.py)."""
    sp, rows, dt = inst.path, inst.rows, inst.dt
    n, T = inst.robot.n, sp.steps
    fkj = fk_jacobian_function(inst.robot.model)
    K = clik_gain(inst, K)
    kw = float(k_w)
    mg = ManipulabilityGradient(n, rows) if law != "pinv" else None
    sl = slice(0, len(rows)) if rows == tuple(range(len(rows))) else list(rows)
    pos_rows = [i for i in rows if i < 3]
    # a slice where the position rows are (0, 1[, 2]): fancy indexing costs a microsecond a step
    pos = slice(0, len(pos_rows)) if pos_rows == list(range(len(pos_rows))) else pos_rows
    orient = inst.orient
    xd = np.ascontiguousarray(sp.p[:, pos_rows])
    vd = inst.v_des
    Rd = sp.R
    Q = np.empty((T, n))
    ns = np.empty(T - 1, dtype=np.int64)
    e6 = np.empty(6)
    q = inst.q0.copy()
    Q[0] = q
    if law == "qp":
        qp_step.reset()
    clock = perf_counter_ns
    for k in range(T - 1):
        t0 = clock()
        Tk, J = fkj(q)
        Jr = J[sl]
        if orient:
            e = pose_error(Tk, sp.p[k], Rd[k], e6)[sl]
        else:
            e = xd[k] - Tk[pos, 3]
        v = vd[k] + K * e
        if law == "pinv":
            qd = pinv_velocity(Jr, v)  # 2.71
        elif law == "gradient_projection":
            _, g = mg(J)
            qd = gradient_projection_velocity(Jr, v, kw * g)  # 2.75
        else:
            _, g = mg(J)
            qd = qp_step(q, Jr, v, g)
            if qd is None:
                ns[k] = clock() - t0
                return qp_step.output(sp.t[: k + 1], Q[: k + 1], ns[:k], failed_at=k)
        q = q + dt * qd
        ns[k] = clock() - t0
        Q[k + 1] = q
    if law == "qp":
        return qp_step.output(sp.t, Q, ns)
    return RedundancyOutput(sp.t, Q, ns)
