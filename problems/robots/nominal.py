"""A robot's default start configuration ``q_nominal`` when nothing gives one (a URDF robot
without a ``q_nominal`` in its ``[[robot]]`` table): a seeded, deterministic search for the
best-conditioned configuration away from the joint limits.

Criterion (docs/architecture.md, "A robot's default start"): maximise

    c̃(q) − λ ‖(q − q_mid) ⊘ span‖²    subject to   q_min + m·span ≤ q ≤ q_max − m·span,

where c̃ = σ_min / σ_max is the inverse condition number (seed 2.61) of the *scaled* Jacobian
J̃ = diag(I₃ / L, I₃) · J(q) · diag(s), L the chain's length (the sum of the distances between
successive joint origins and the tool at mid-range, m), s_j = 1 for a revolute joint and L for
a prismatic one, so that J̃ is dimensionless and a length unit does not change the answer; the
rows are the six of a spatial arm and (x, y, ωz) of a planar one ((x, y) below three joints).
m = :data:`MARGIN` (10 % of each range), λ = :data:`PULL` keeps the joints that do not change c̃
(a base yaw, a last roll) at the middle of their ranges. The search: the middle of the ranges
and :data:`SAMPLES` seeded uniform samples in the box, the :data:`STARTS` best refined by
Powell's method (scipy; derivative-free, as c̃ has kinks where singular values cross), the best
rounded to 1e-3 rad (m) and kept in the box. Deterministic: the same model always gets the same
configuration; the Robot keeps it (computed once per process, on first use).

A well-conditioned configuration is not a stretched-out or folded one (those are singular,
c̃ = 0), so a task written from it (a line of a few decimetres) stays in reach.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize

__all__ = ["MARGIN", "Nominal", "conditioning", "search_nominal"]

#: distance kept from every joint limit, as a share of the joint's range
MARGIN = 0.1
#: weight of the pull towards the middle of the ranges (c̃ is at most 1)
PULL = 0.01
#: seeded samples of the box and how many of the best are refined
SAMPLES = 256
STARTS = 4
SEED = 0


@dataclass(frozen=True)
class Nominal:
    """The configuration found, its scaled inverse condition number c̃, the chain length L
    used to scale it (m) and its smallest distance from a limit (a share of the range)."""

    q: np.ndarray
    conditioning: float
    length: float
    margin: float

    def describe(self) -> str:
        return (
            f"the best-conditioned configuration at least {MARGIN:.0%} of each range from the "
            f"limits (seeded search: c̃ = {self.conditioning:.3f} with L = {self.length:.3g} m, "
            f"closest limit {self.margin:.0%} of its range away)"
        )


class _Scaled:
    """c̃(q) of one model (module doc), reusing one Data."""

    def __init__(self, model: pin.Model, joint_types: Sequence[str], planar: bool) -> None:
        self.model, self.data = model, model.createData()
        self.fid = model.getFrameId("tool")
        n = model.nq
        q_mid = 0.5 * (model.lowerPositionLimit + model.upperPositionLimit)
        pin.forwardKinematics(model, self.data, q_mid)
        pts = [self.data.oMi[i].translation for i in range(1, model.njoints)]
        pts.append(pin.updateFramePlacement(model, self.data, self.fid).translation)
        self.length = float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(pts))) or 1.0
        self.rows = ([0, 1, 5] if n >= 3 else [0, 1]) if planar else list(range(6))
        self.row_scale = np.array([1.0 / self.length] * 3 + [1.0] * 3)[self.rows]
        self.col_scale = np.array([self.length if t == "P" else 1.0 for t in joint_types])

    def __call__(self, q: np.ndarray) -> float:
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        J = pin.getFrameJacobian(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED)
        Js = self.row_scale[:, None] * J[self.rows] * self.col_scale[None, :]
        s = np.linalg.svd(Js, compute_uv=False)
        return float(s[-1] / s[0]) if s[0] > 0.0 else 0.0


def conditioning(model: pin.Model, joint_types: Sequence[str], planar: bool, q) -> float:
    """c̃(q), the scaled inverse condition number of the module doc (dimensionless, in [0, 1])."""
    return _Scaled(model, joint_types, planar)(np.asarray(q, float))


def search_nominal(model: pin.Model, joint_types: Sequence[str], planar: bool) -> Nominal:
    """The default start configuration of the module doc (needs the model's ``tool`` frame and
    finite position limits)."""
    lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    span = hi - lo
    a, b = lo + MARGIN * span, hi - MARGIN * span
    mid = 0.5 * (lo + hi)
    c = _Scaled(model, joint_types, planar)

    def cost(q: np.ndarray) -> float:
        return -c(q) + PULL * float(np.sum(((q - mid) / span) ** 2))

    rng = np.random.default_rng(SEED)
    starts = np.vstack([mid, rng.uniform(a, b, (SAMPLES, len(lo)))])
    costs = np.array([cost(q) for q in starts])
    best_q, best = mid, cost(mid)
    for q0 in starts[np.argsort(costs, kind="stable")[:STARTS]]:
        res = minimize(cost, q0, method="Powell", bounds=list(zip(a, b)))
        if res.fun < best:
            best_q, best = np.asarray(res.x, float), float(res.fun)
    q = np.clip(np.round(best_q, 3), a, b)
    edge = float(np.min(np.minimum(q - lo, hi - q) / span))
    return Nominal(q, c(q), c.length, edge)
