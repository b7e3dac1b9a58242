"""The closed-loop IK integration shared by every ``ik_tracking`` method (seed §5.6.1, eqs
5.14–5.17): e = x_d − x(q) (angle-axis orientation error), u = ẋ_d + G e, q̇ = J^#(q) u,
q ← q + q̇ Δt (Euler), with J^# the method's inverse; ``perf_counter_ns`` per step. Position
limits are not enforced (the planar shoulder case needs q₂ ≈ π)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from problems.ik.tracking.instance import IkTrackingInstance, IkTrackingOutput
from problems.kinematics import fk_jacobian_function, pose_error

#: ``inverse(J_task, u, q) -> q̇``: a method's generalised inverse applied to u
Inverse = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def closed_loop(inst: IkTrackingInstance, inverse: Inverse, G: float) -> IkTrackingOutput:
    """Closed-loop IK (5.15/5.16) with ``q̇ = inverse(J, u, q)`` and gain ``G`` (1/s); stops
    at a non-finite q."""
    fkj = fk_jacobian_function(inst.robot.model)
    rows, dt, Rd = inst.rows, inst.dt, inst.R
    T_, n = len(inst.t), inst.robot.n
    Q = np.zeros((T_, n))
    QD = np.zeros((T_, n))
    ns = np.zeros(T_, dtype=np.int64)
    vel = np.zeros((T_, 6))
    vel[:, :3] = inst.v
    vel = vel[:, rows]
    q = inst.q0.copy()
    e = np.empty(6)
    clock = time.perf_counter_ns
    finite = True
    for k in range(T_):
        t0 = clock()
        Q[k] = q
        T, J = fkj(q)
        pose_error(T, inst.p[k], Rd, e)
        u = vel[k] + G * e[rows]
        qd = inverse(J[rows], u, q)
        QD[k] = qd
        q = q + qd * dt
        ns[k] = clock() - t0
        if not np.isfinite(q).all():
            finite = False
            Q, QD, ns = Q[: k + 1], QD[: k + 1], ns[: k + 1]
            break
    return IkTrackingOutput(Q, QD, ns, finite)
