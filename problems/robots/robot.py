"""The :class:`Robot`: a serial arm's pinocchio Model and Data, limits, nominal pose and metadata.

Conventions (all robots):

* Jacobians are 6×n geometric Jacobians of the tool-frame origin, expressed in the base
  frame, rows ``[v; ω]`` (seed 2.58, see docs/references.md) — pinocchio's
  ``LOCAL_WORLD_ALIGNED``.
* ``tool`` is the tool transform relative to the *flange* frame: DH frame n for DH robots,
  the last joint's (child link's) frame for URDF robots.  The pinocchio model carries the
  operational frames ``flange`` and ``tool``.
* Planar arms (``planar2r``, ``planar3r``) move in the base x–y plane, which is taken to
  be *vertical*: gravity is (0, −9.81, 0) m/s².  Their 6×n Jacobian has zero rows z, ωx,
  ωy, so ``manipulability(q)`` with the default ``rows="all"`` is 0: callers pick rows
  themselves, e.g. ``rows="planar_position"`` (x, y) or ``"planar_pose"`` (x, y, ωz), or
  use :func:`problems.kinematics.task_jacobian`.
* Manipulability ``w = sqrt(det(J_r J_rᵀ))`` (seed 2.76) of the selected rows; its gradient
  is analytic, from the kinematic Hessian; the inverse condition number is σ_min/σ_max
  (seed 2.61).

The kinematics go through :mod:`problems.kinematics` (one copy of the fast paths); this
class adds argument checks and the dynamics.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from problems.kinematics import (
    ManipulabilityGradient,
    fk_function,
    fk_jacobian_function,
    manipulability,
    rows_of,
)
from problems.robots.dh import DHTable
from problems.robots.urdf import UrdfSource

__all__ = ["Robot"]


class Robot:
    """A serial arm: pinocchio Model/Data plus limits, nominal pose and metadata.

    ``limits_source`` states where each limit value comes from; ``source`` where the
    model data comes from.  Hot loops use :mod:`problems.kinematics` directly; the public
    methods validate q (length and finiteness) and raise ValueError on bad input.

    Limits: ``q_min``/``q_max`` (rad or m, finite), ``qd_max`` (rad/s or m/s), ``qdd_max``
    (rad/s² or m/s²) and ``tau_max`` (N·m or N), one per joint; ``inf`` where the robot has
    no such limit (``has_velocity_limits`` etc. say whether every joint has a finite one).
    ``qdd_max`` is given only where a published value exists (Panda: Franka's datasheet)."""

    def __init__(
        self,
        name: str,
        model: pin.Model,
        *,
        joint_types: Sequence[str],
        q_nominal: Sequence[float] | None,
        has_dynamics: bool,
        planar: bool,
        source: str,
        limits_source: str,
        description: str = "",
        dh: DHTable | None = None,
        qdd_max: Sequence[float] | None = None,
        q_nominal_source: str = "",
        urdf: UrdfSource | None = None,
    ) -> None:
        if model.nq != model.nv:
            raise ValueError(f"{name}: nq != nv ({model.nq} vs {model.nv}); only 1-dof joints.")
        self.name = name
        self.model = model
        self.data = model.createData()
        self.n = int(model.nq)
        self.joint_types = tuple(joint_types)
        if len(self.joint_types) != self.n:
            raise ValueError(f"{name}: {len(self.joint_types)} joint types for n = {self.n}.")
        self.q_min = np.array(model.lowerPositionLimit, dtype=float)
        self.q_max = np.array(model.upperPositionLimit, dtype=float)
        self.qd_max = np.array(model.velocityLimit, dtype=float)
        self.tau_max = np.array(model.effortLimit, dtype=float)
        self.qdd_max = np.full(self.n, np.inf) if qdd_max is None else np.array(qdd_max, float)
        if self.qdd_max.shape != (self.n,) or np.any(self.qdd_max <= 0):
            raise ValueError(f"{name}: qdd_max must be {self.n} positive values.")
        self.joint_names = tuple(model.names[1:])
        self._q_nominal = None if q_nominal is None else np.array(q_nominal, dtype=float)
        self._nominal_source = q_nominal_source
        self.urdf = urdf
        self.has_dynamics = bool(has_dynamics)
        self.planar = bool(planar)
        self.source = source
        self.limits_source = limits_source
        self.description = description
        self.dh = dh
        self._fid = model.getFrameId("tool")
        self._flange_fid = model.getFrameId("flange")
        if self._fid >= len(model.frames) or self._flange_fid >= len(model.frames):
            raise ValueError(f"{name}: model lacks the 'tool'/'flange' frames.")
        fl = model.frames[self._flange_fid].placement
        tl = model.frames[self._fid].placement
        self.tool = (fl.inverse() * tl).homogeneous
        # the kernel's lean paths, sharing this robot's Data (so link_positions etc. agree)
        self._fk_jacobian_unchecked = fk_jacobian_function(model, "tool", self.data)
        self._fk = fk_function(model, "tool", self.data)
        self._grads: dict[tuple[int, ...], ManipulabilityGradient] = {}
        self._tril = np.tril_indices(self.n, -1)
        self._sym: dict[str, object] = {}
        self._reach: float | None = None
        if self._q_nominal is not None and (
            self._q_nominal.shape != (self.n,) or not self.within_limits(self._q_nominal)
        ):
            raise ValueError(f"{name}: q_nominal is not within the joint limits.")

    # ------------------------------------------------------------------ default start
    @property
    def q_nominal(self) -> np.ndarray:
        """The default start configuration (an instance without q0 starts here): the one the
        robot was given, else the seeded best-conditioned search of
        :mod:`problems.robots.nominal`, run once on first use."""
        if self._q_nominal is None:
            from problems.robots.nominal import search_nominal

            nom = search_nominal(self.model, self.joint_types, self.planar)
            self._q_nominal, self._nominal_source = nom.q, nom.describe()
        return self._q_nominal

    @property
    def q_nominal_source(self) -> str:
        """Where :attr:`q_nominal` comes from (searched on first use when none was given)."""
        _ = self.q_nominal
        return self._nominal_source

    # ------------------------------------------------------------------ validation
    def _check_q(self, q, what: str = "q") -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ValueError(
                f"{what} must have shape ({self.n},) for robot {self.name!r}, got {q.shape}."
            )
        # cheap screen: a sum of floats is finite iff all are (unless it overflows)
        if not math.isfinite(sum(q.tolist())) and not np.isfinite(q).all():
            raise ValueError(f"{what} must be finite for robot {self.name!r}, got {q}.")
        return q

    def _check_3(self, q, qd, qdd):
        """Validate (q, q̇, q̈) together: one shape test each, one finiteness screen."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        qdd = np.asarray(qdd, dtype=float)
        s = (self.n,)
        if (
            q.shape != s
            or qd.shape != s
            or qdd.shape != s
            or not math.isfinite(sum(q.tolist()) + sum(qd.tolist()) + sum(qdd.tolist()))
        ):
            return self._check_q(q), self._check_q(qd, "qd"), self._check_q(qdd, "qdd")
        return q, qd, qdd

    def _require_dynamics(self) -> None:
        if not self.has_dynamics:
            raise ValueError(
                f"Robot {self.name!r} is kinematics-only (has_dynamics=False): no dynamics."
            )

    # ------------------------------------------------------------------ kinematics
    def fk(self, q) -> np.ndarray:
        """4×4 pose of the tool frame in the base frame (seed 2.40)."""
        return self._fk(self._check_q(q))

    def jacobian(self, q) -> np.ndarray:
        """6×n geometric Jacobian of the tool origin in the base frame, rows [v; ω] (2.58)."""
        return self._fk_jacobian_unchecked(self._check_q(q))[1]

    def fk_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``(fk(q), jacobian(q))`` from one pinocchio pass (the control-loop fast path)."""
        return self._fk_jacobian_unchecked(self._check_q(q))

    def link_positions(self, q) -> np.ndarray:
        """(n+2)×3 skeleton: base origin, each joint origin, tool origin."""
        q = self._check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        tool = pin.updateFramePlacement(self.model, self.data, self._fid).translation
        pts = [np.zeros(3)] + [self.data.oMi[i].translation.copy() for i in range(1, self.n + 1)]
        pts.append(tool.copy())
        return np.array(pts)

    # ------------------------------------------------------------------ dynamics
    def rnea(self, q, qd, qdd) -> np.ndarray:
        """Inverse dynamics τ = M(q) q̈ + V(q, q̇) + G(q) (seed §3.3, 3.59)."""
        if not self.has_dynamics:
            self._require_dynamics()
        q, qd, qdd = self._check_3(q, qd, qdd)
        return pin.rnea(self.model, self.data, q, qd, qdd).copy()

    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix M(q) (seed 3.54), full and symmetric (CRBA)."""
        self._require_dynamics()
        q = self._check_q(q)
        M = pin.crba(self.model, self.data, q).copy()  # upper triangle filled
        M[self._tril] = M.T[self._tril]
        return M

    def gravity(self, q) -> np.ndarray:
        """Gravity torques G(q) of seed 3.59."""
        self._require_dynamics()
        q = self._check_q(q)
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def coriolis(self, q, qd) -> np.ndarray:
        """Velocity coupling vector V = C(q, q̇) q̇ of seed 3.59 (Coriolis + centrifugal)."""
        self._require_dynamics()
        q = self._check_q(q)
        qd = self._check_q(qd, "qd")
        return (pin.nonLinearEffects(self.model, self.data, q, qd) - self.gravity(q)).copy()

    # ------------------------------------------------------------------ manipulability
    def manipulability(self, q, rows="all") -> float:
        """w = sqrt(det(J_r J_rᵀ)) (seed 2.76) for the selected Jacobian rows."""
        idx = rows_of(rows)
        return manipulability(self._fk_jacobian_unchecked(self._check_q(q))[1], idx)

    def manipulability_gradient(self, q, rows="all") -> np.ndarray:
        """Analytic ∂w/∂q from the kinematic Hessian (see manipulability_and_gradient)."""
        return self.manipulability_and_gradient(q, rows)[1]

    def manipulability_and_gradient(self, q, rows="all") -> tuple[float, np.ndarray]:
        """w and ∂w/∂q in one pass (:class:`problems.kinematics.ManipulabilityGradient`);
        at a singularity w = 0 and the gradient returned is zero."""
        idx = rows_of(rows)
        grad = self._grads.get(idx)
        if grad is None:
            grad = self._grads[idx] = ManipulabilityGradient(self.n, idx)
        return grad(self._fk_jacobian_unchecked(self._check_q(q))[1])

    def inverse_condition(self, q, rows="all") -> float:
        """c₂ = σ_min/σ_max of the selected Jacobian rows (seed 2.61); 0 at a singularity."""
        idx = rows_of(rows)
        J = self._fk_jacobian_unchecked(self._check_q(q))[1]
        Jr = J if len(idx) == 6 else J[list(idx)]
        s = np.linalg.svd(Jr, compute_uv=False)
        return float(s[-1] / s[0]) if s[0] > 0.0 else 0.0

    # ------------------------------------------------------------------ limits
    def random_q(self, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        """Uniform q within the limits, each interval shrunk by ``margin`` × its width at
        both ends (0 ≤ margin < 0.5)."""
        if not 0.0 <= margin < 0.5:
            raise ValueError(f"margin must be in [0, 0.5), got {margin}.")
        span = self.q_max - self.q_min
        return rng.uniform(self.q_min + margin * span, self.q_max - margin * span)

    def within_limits(self, q, tol: float = 1e-9) -> bool:
        q = self._check_q(q)
        return bool(np.all(q >= self.q_min - tol) and np.all(q <= self.q_max + tol))

    def limit_violation(self, q, tol: float = 1e-9) -> str:
        """ "" if q is within the position limits, else which joint is outside and its range,
        e.g. "joint 3 (elbow_joint) = 3.5 is outside [-3.142, 3.142] rad"."""
        q = self._check_q(q)
        bad = np.flatnonzero((q < self.q_min - tol) | (q > self.q_max + tol))
        if not len(bad):
            return ""
        parts = []
        for j in bad:
            unit = "rad" if self.joint_types[j] == "R" else "m"
            parts.append(
                f"joint {j + 1} ({self.joint_names[j]}) = {q[j]:.6g} is outside "
                f"[{self.q_min[j]:.6g}, {self.q_max[j]:.6g}] {unit}"
            )
        return "; ".join(parts)

    @property
    def has_velocity_limits(self) -> bool:
        """Every joint has a finite velocity limit."""
        return bool(np.isfinite(self.qd_max).all())

    @property
    def has_acceleration_limits(self) -> bool:
        """Every joint has a finite (published or user-given) acceleration limit."""
        return bool(np.isfinite(self.qdd_max).all())

    @property
    def has_torque_limits(self) -> bool:
        """Every joint has a finite torque (force) limit."""
        return bool(np.isfinite(self.tau_max).all())

    # ------------------------------------------------------------------ symbolic
    @property
    def _ca_name(self) -> str:
        """The robot's name as casadi accepts a function name (a letter, then letters, digits
        and single underscores): ``b1-z1`` → ``b1_z1``, ``anymal_b_simple/anymal`` → …"""
        s = "_".join(w for w in re.split(r"[^A-Za-z0-9]+", self.name) if w)
        return s if s[:1].isalpha() else f"robot_{s}"

    def casadi_fk(self):
        """casadi SX Function ``q -> 4×4`` tool pose (seed 2.38–2.40 recursion)."""
        if "fk" not in self._sym:
            from problems.robots.symbolic import build_fk

            self._sym["fk"] = build_fk(self.model, self._fid, name=f"{self._ca_name}_fk")
        return self._sym["fk"]

    def casadi_jacobian(self):
        """casadi SX Function ``q -> 6×n`` Jacobian [v; ω] (seed 2.58)."""
        if "jac" not in self._sym:
            from problems.robots.symbolic import build_jacobian

            self._sym["jac"] = build_jacobian(self.model, self._fid, name=f"{self._ca_name}_jac")
        return self._sym["jac"]

    def casadi_rnea(self):
        """casadi SX Function ``(q, qd, qdd) -> τ`` (recursive Newton–Euler, seed §3.3)."""
        self._require_dynamics()
        if "rnea" not in self._sym:
            from problems.robots.symbolic import build_rnea

            self._sym["rnea"] = build_rnea(self.model, name=f"{self._ca_name}_rnea")
        return self._sym["rnea"]

    # ------------------------------------------------------------------ catalog
    @property
    def reach(self) -> float:
        """Max distance (m) from joint 1's origin to the tool over 4096 seeded samples."""
        if self._reach is None:
            rng = np.random.default_rng(0)
            m, d = self.model, self.data
            best = 0.0
            for _ in range(4096):
                q = rng.uniform(self.q_min, self.q_max)
                pin.forwardKinematics(m, d, q)
                p = pin.updateFramePlacement(m, d, self._fid).translation
                best = max(best, float(np.linalg.norm(p - d.oMi[1].translation)))
            self._reach = best
        return self._reach

    def catalog_row(self) -> dict:
        def rng_txt(lo, hi):
            return "; ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(lo, hi))

        return {
            "name": self.name,
            "n": self.n,
            "joints": "".join(self.joint_types),
            "q_limits": rng_txt(self.q_min, self.q_max),
            "qd_max": ", ".join(f"{v:.4g}" for v in self.qd_max),
            "qdd_max": ", ".join(f"{v:.4g}" for v in self.qdd_max),
            "tau_max": ", ".join(f"{v:.4g}" for v in self.tau_max),
            "reach_m": round(self.reach, 4),
            "dynamics": "yes" if self.has_dynamics else "no",
            "planar": self.planar,
            "source": self.source,
            "limits_source": self.limits_source,
        }

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, joints={''.join(self.joint_types)!r})"
