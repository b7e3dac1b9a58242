"""The instance's own scales and the scale-free default gains of the ``redundancy`` methods.

An instance describes the task only (robot, path, limits, tolerances); a method's gain is a
property of the method, and its default must mean the same thing on a planar arm (w ≈ 1) and
on an iiwa (w ≈ 0.1), at a 1 ms and at a 10 ms period. So every default gain here is a
dimensionless number times a combination of the instance's own scales:

* w₀ = w(q₀) and ∇w₀ = ∇w(q₀) at the start (task rows, seed 2.76);
* the control period Δt and the path's duration T;
* the joint speed limits q̇max (the instance's, qd_scale applied).

The closed-loop gain K of the resolved-rate laws (v = ẋ_d + K e, seed 2.71) is a method
parameter, not a task one: it is how a law corrects its own integration error, and the
dead-beat methods (``qp_tube``, pink's FrameTask at gain 1) have none. Its default is a share
of the control rate, K = CLIK_SHARE / Δt: the error of one step shrinks by that share at the
next (the discrete loop e_{k+1} = (1 − K Δt) e_k is stable for K Δt < 2, monotone below 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from problems.kinematics import ManipulabilityGradient

#: K Δt of the resolved-rate laws' error loop at their defaults (pinv, gradient_projection, qp)
CLIK_SHARE = 0.2


@dataclass(frozen=True)
class Scales:
    """The scales one instance's default gains are normalised by (module doc)."""

    w0: float  # w(q₀) on the task rows
    grad0: np.ndarray  # ∇w(q₀)
    dt: float  # control period (s)
    duration: float  # path duration (s)
    qd_max: np.ndarray  # joint speed limits in force (rad/s, m/s)

    @property
    def speed_per_gradient(self) -> float:
        """min_i q̇max_i / |∂w/∂q_i(q₀)| (rad/s per unit of w/rad): the gain at which the
        gradient term k ∇w₀ alone brings the first joint to its speed limit; inf when
        ∇w₀ = 0 (then no finite gain moves the arm there)."""
        g = np.abs(self.grad0)
        on = g > 1e-12 * max(float(g.max(initial=0.0)), 1e-300)
        if not on.any():
            return math.inf
        return float(np.min(self.qd_max[on] / g[on]))


def scales(inst) -> Scales:
    """The :class:`Scales` of a built instance (computed once, kept on the instance)."""
    if inst.scales is None:
        J = inst.robot.fk_jacobian(inst.q0)[1]
        w0, g0 = ManipulabilityGradient(inst.robot.n, inst.rows)(J)
        inst.scales = Scales(
            w0=float(w0),
            grad0=np.asarray(g0, float).copy(),
            dt=inst.dt,
            duration=float(inst.params["duration"]),
            qd_max=np.asarray(inst.qd_max, float).copy(),
        )
    return inst.scales


def clik_gain(inst, K: float | None) -> float:
    """The error gain K (1/s) of the resolved-rate laws: ``K``, or CLIK_SHARE / Δt."""
    return CLIK_SHARE / inst.dt if K is None else float(K)


def speed_gain(inst, share: float) -> float:
    """A gradient gain k (q̇ = k ∇w) normalised by the joint speed limits: ``share`` ×
    :attr:`Scales.speed_per_gradient`, so that at the start the term k ∇w₀ moves the
    fastest-pushed joint at ``share`` × its speed limit, whatever w's magnitude; 0 when
    ∇w₀ = 0 (a start where w is stationary gives no scale and no push)."""
    s = scales(inst).speed_per_gradient
    return 0.0 if not math.isfinite(s) else float(share) * s
