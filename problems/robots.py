"""The robot catalog and the numeric kinematics/dynamics engine (pinocchio).

``list_robots()`` names the models; ``load_robot(name)`` returns a cached :class:`Robot`.
Every model is a pinocchio Model, built either from a standard-DH table
(:mod:`problems.dh`, seed 2.2.1) or from a URDF shipped by ``example-robot-data``
(found on disk; nothing is downloaded).  The casadi functions of
:mod:`problems.symbolic` are generated from the same Model, so one source of model data
feeds both engines.

Conventions (all robots):

* Jacobians are 6×n geometric Jacobians of the tool-frame origin, expressed in the base
  frame, rows ``[v; ω]`` (seed 2.58) — pinocchio's ``LOCAL_WORLD_ALIGNED``.
* ``tool`` is the tool transform relative to the *flange* frame: DH frame n for DH robots,
  the last joint's (child link's) frame for URDF robots.  The pinocchio model carries the
  operational frames ``flange`` and ``tool``.
* Planar arms (``planar2r``, ``planar3r``) move in the base x–y plane, which is taken to
  be *vertical*: gravity is (0, −9.81, 0) m/s².  Their 6×n Jacobian has zero rows z, ωx,
  ωy, so ``manipulability(q)`` with the default ``rows="all"`` is 0: callers pick rows
  themselves, e.g. ``rows="planar_position"`` (x, y) or ``"planar_pose"`` (x, y, ωz), or
  use :func:`task_jacobian`.
* Manipulability ``w = sqrt(det(J_r J_rᵀ))`` (seed 2.76) of the selected rows; its gradient
  is analytic, from the kinematic Hessian; the inverse condition number is σ_min/σ_max
  (seed 2.61).
"""

from __future__ import annotations

import math
import os
import sys
import sysconfig
from collections.abc import Callable, Sequence
from functools import cache

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dpotrs as _dpotrs

from problems.dh import DHRow, DHTable, dh_to_model

__all__ = ["TASK_ROWS", "Robot", "erd_robots_dir", "list_robots", "load_robot", "task_jacobian"]

DEG = math.pi / 180.0
INCH = 0.0254

#: Row selections of the 6×n Jacobian ``[vx, vy, vz, ωx, ωy, ωz]`` by task name.
TASK_ROWS: dict[str, tuple[int, ...]] = {
    "all": (0, 1, 2, 3, 4, 5),
    "pose": (0, 1, 2, 3, 4, 5),
    "position": (0, 1, 2),
    "orientation": (3, 4, 5),
    "planar_position": (0, 1),
    "planar_pose": (0, 1, 5),
}


def _rows_index(rows: str | Sequence[int]) -> tuple[int, ...]:
    if isinstance(rows, str):
        try:
            return TASK_ROWS[rows]
        except KeyError:
            raise ValueError(
                f"Unknown rows/task {rows!r}; expected one of {sorted(TASK_ROWS)} "
                "or a sequence of row indices in 0..5."
            ) from None
    idx = tuple(int(r) for r in rows)
    if not idx or len(set(idx)) != len(idx) or any(r < 0 or r > 5 for r in idx):
        raise ValueError(f"Row indices must be distinct integers in 0..5, got {rows!r}.")
    return idx


def task_jacobian(J: np.ndarray, task: str | Sequence[int]) -> np.ndarray:
    """Rows of a 6×n Jacobian ``[v; ω]`` for a task: ``"position"`` (x, y, z), ``"pose"``
    (all six), ``"orientation"``, ``"planar_position"`` (x, y), ``"planar_pose"``
    (x, y, ω_z), or explicit row indices."""
    J = np.asarray(J)
    if J.ndim != 2 or J.shape[0] != 6:
        raise ValueError(f"task_jacobian expects a 6×n Jacobian, got shape {J.shape}.")
    return J[list(_rows_index(task))]


class _KSlots(dict):
    """Row r of K (0..5) goes to E[1 + 2 (r // 3), r % 3] (see _manip_grad_from_J)."""

    def __missing__(self, idx):
        ii = np.array([1 + 2 * (r // 3) for r in idx])
        jj = np.array([r % 3 for r in idx])
        self[idx] = (ii, jj)
        return ii, jj


_K_SLOTS = _KSlots()


class Robot:
    """A serial arm: pinocchio Model/Data plus limits, nominal pose and metadata.

    ``limits_source`` states where each limit value comes from; ``source`` where the
    model data comes from.  Hot paths call pinocchio directly; the public methods validate
    q (length and finiteness) and raise ValueError on bad input."""

    def __init__(
        self,
        name: str,
        model: pin.Model,
        *,
        joint_types: Sequence[str],
        q_nominal: Sequence[float],
        has_dynamics: bool,
        planar: bool,
        source: str,
        limits_source: str,
        description: str = "",
        dh: DHTable | None = None,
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
        self.q_nominal = np.array(q_nominal, dtype=float)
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
        self._zero = np.zeros(self.n)
        self._tril = np.tril_indices(self.n, -1)
        self._sym: dict[str, object] = {}
        self._reach: float | None = None
        if self.q_nominal.shape != (self.n,) or not self.within_limits(self.q_nominal):
            raise ValueError(f"{name}: q_nominal is not within the joint limits.")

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
    def _fk_jacobian_unchecked(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m, d, f = self.model, self.data, self._fid
        pin.computeJointJacobians(m, d, q)  # runs forwardKinematics too
        T = pin.updateFramePlacement(m, d, f).homogeneous
        J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)
        return T, J

    def fk(self, q) -> np.ndarray:
        """4×4 pose of the tool frame in the base frame (seed 2.40)."""
        q = self._check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self._fid).homogeneous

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
        """Inverse dynamics τ = M(q) q̈ + V(q, q̇) + G(q) (seed 3.3, 3.59)."""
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
        idx = _rows_index(rows)
        J = self._fk_jacobian_unchecked(self._check_q(q))[1]
        Jr = J if len(idx) == 6 else J[list(idx)]
        c, info = _dpotrf(Jr @ Jr.T, lower=1, clean=0)  # w = Π diag(chol(J_r J_rᵀ))
        return max(math.prod(c.diagonal().tolist()), 0.0) if info == 0 else 0.0

    def manipulability_gradient(self, q, rows="all") -> np.ndarray:
        """Analytic ∂w/∂q from the kinematic Hessian (see manipulability_and_gradient)."""
        return self.manipulability_and_gradient(q, rows)[1]

    def manipulability_and_gradient(self, q, rows="all") -> tuple[float, np.ndarray]:
        """w and ∂w/∂q in one pass.

        ∂w/∂q_i = w · tr((J_r J_rᵀ)⁻¹ ∂J_r/∂q_i J_rᵀ) = w · Σ (∂J/∂q_i ∘ K), K = A⁻¹ J_r
        (zero-padded to 6 rows).  The kinematic Hessian (Haviland & Corke, Part I) is
        ∂J_vj/∂q_i = J_ω,min(i,j) × J_v,max(i,j) and ∂J_ωj/∂q_i = J_ω,i × J_ω,j (i < j,
        else 0), valid for revolute and prismatic joints.  With triple products the sum
        over j collapses to cumulative sums, so the cost is O(n).  At a singularity
        (J_r J_rᵀ not positive definite) w = 0 and the gradient returned is zero."""
        idx = _rows_index(rows)
        J = self._fk_jacobian_unchecked(self._check_q(q))[1]
        return self._manip_grad_from_J(J, idx)

    def _manip_grad_from_J(self, J: np.ndarray, idx: tuple[int, ...]) -> tuple[float, np.ndarray]:
        n = self.n
        Jr = J if len(idx) == 6 else J[list(idx)]
        A = Jr @ Jr.T
        c, info = _dpotrf(A, lower=1, clean=0)  # Cholesky A = L Lᵀ, so w = Π diag(L)
        if info != 0:
            return 0.0, np.zeros(n)
        w = math.prod(c.diagonal().tolist())
        if not w > 0.0:
            return 0.0, np.zeros(n)
        K, info = _dpotrs(c, Jr, lower=1)  # K = A⁻¹ J_r
        # E rows: [Jv, Kv, Jw, Kw], each 3 rows extended cyclically to 5 (x y z x y) so
        # that one broadcasted expression gives the three column-wise cross products.
        E = np.zeros((4, 5, n))
        E[0::2, :3] = J.reshape(2, 3, n)
        ii, jj = _K_SLOTS[idx]
        E[ii, jj] = K
        E[:, 3:] = E[:, :2]
        X = E[0:3, 1:4] * E[1:4, 2:5] - E[0:3, 2:5] * E[1:4, 1:4]
        # X[0] = u = Jv×Kv, X[1] = s = Kv×Jw, X[2] = t = Jw×Kw (columns j)
        RC = np.cumsum(X[:, :, ::-1], axis=2)[:, :, ::-1]  # Σ_{j≥i}
        rc = RC[0] + RC[2] - X[2]  # Σ_{j≥i} u_j + Σ_{j>i} t_j  (pairs with Jw_i)
        cs = RC[1][:, :1] - RC[1]  # Σ_{j<i} s_j                 (pairs with Jv_i)
        grad = (J[3:] * rc + J[:3] * cs).sum(axis=0)
        return w, w * grad

    def inverse_condition(self, q, rows="all") -> float:
        """c₂ = σ_min/σ_max of the selected Jacobian rows (seed 2.61); 0 at a singularity."""
        idx = _rows_index(rows)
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

    # ------------------------------------------------------------------ symbolic
    def casadi_fk(self):
        """casadi SX Function ``q -> 4×4`` tool pose (seed 2.38–2.40 recursion)."""
        if "fk" not in self._sym:
            from problems.symbolic import build_fk

            self._sym["fk"] = build_fk(self.model, self._fid, name=f"{self.name}_fk")
        return self._sym["fk"]

    def casadi_jacobian(self):
        """casadi SX Function ``q -> 6×n`` Jacobian [v; ω] (seed 2.58)."""
        if "jac" not in self._sym:
            from problems.symbolic import build_jacobian

            self._sym["jac"] = build_jacobian(self.model, self._fid, name=f"{self.name}_jac")
        return self._sym["jac"]

    def casadi_rnea(self):
        """casadi SX Function ``(q, qd, qdd) -> τ`` (recursive Newton–Euler, seed 3.3)."""
        self._require_dynamics()
        if "rnea" not in self._sym:
            from problems.symbolic import build_rnea

            self._sym["rnea"] = build_rnea(self.model, name=f"{self.name}_rnea")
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
            "tau_max": ", ".join(f"{v:.4g}" for v in self.tau_max),
            "reach_m": round(self.reach, 4),
            "dynamics": "yes" if self.has_dynamics else "no",
            "planar": self.planar,
            "source": self.source,
        }

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, joints={''.join(self.joint_types)!r})"


# ====================================================================== DH robots


def _dh_robot(name, table: DHTable, *, tool=None, **kw) -> Robot:
    model = dh_to_model(table, name, tool=tool)
    return Robot(name, model, joint_types=table.joint_types, dh=table, **kw)


def _rod_rows(n: int, a: float = 1.0, m: float = 1.0, radius: float = 0.02) -> tuple[DHRow, ...]:
    """Uniform rods: COM at the midpoint (−a/2 along x_i of DH frame i, at the distal end),
    I_zz = I_yy = m a²/12, I_xx = m r²/2 (thin cylinder, radius 2 cm) so I is physical."""
    I = (m * radius**2 / 2.0, m * a**2 / 12.0, m * a**2 / 12.0, 0.0, 0.0, 0.0)
    return tuple(DHRow(a=a, m=m, r=(-a / 2.0, 0.0, 0.0), I=I) for _ in range(n))


_PLANAR_LIMITS = (
    "chosen by the suite: q ∈ [−2.8, 2.8] rad (±160°, so the links never fold onto each "
    "other), |q̇| ≤ 2 rad/s; torques {tau} N·m, each ≥ 1.5× the largest static gravity "
    "torque of that joint (rods of 1 kg, g = 9.81 along −y)."
)


def _planar2r() -> Robot:
    table = DHTable(
        rows=_rod_rows(2),
        q_min=(-2.8,) * 2, q_max=(2.8,) * 2, qd_max=(2.0,) * 2, tau_max=(30.0, 30.0),
        gravity=(0.0, -9.81, 0.0),
    )  # fmt: skip
    return _dh_robot(
        "planar2r", table,
        q_nominal=(0.5, 1.2), has_dynamics=True, planar=True,
        source="seed 2.3.4 planar 2R (a = 1 m), uniform-rod dynamics (robots.md 6.0)",
        limits_source=_PLANAR_LIMITS.format(tau="[30, 30]"),
        description="Planar 2R arm in the vertical x–y plane; gravity (0, −9.81, 0).",
    )  # fmt: skip


def _planar3r() -> Robot:
    table = DHTable(
        rows=_rod_rows(3),
        q_min=(-2.8,) * 3, q_max=(2.8,) * 3, qd_max=(2.0,) * 3, tau_max=(80.0, 40.0, 15.0),
        gravity=(0.0, -9.81, 0.0),
    )  # fmt: skip
    return _dh_robot(
        "planar3r", table,
        q_nominal=(0.3, 0.9, 0.9), has_dynamics=True, planar=True,
        source="seed 2.3.4 planar 3R (a = 1 m), uniform-rod dynamics (robots.md 6.0)",
        limits_source=_PLANAR_LIMITS.format(tau="[80, 40, 15] (static max 44.1, 19.6, 4.9)"),
        description="Planar 3R arm in the vertical x–y plane; gravity (0, −9.81, 0).",
    )  # fmt: skip


def _puma560() -> Robot:
    """Puma 560, standard DH, kinematics + dynamics of Corke & Armstrong-Hélouvry (1994),
    exactly as roboticstoolbox-python 1.5.0 ``models.DH.Puma560`` (so it can be
    cross-checked): d1 = 26.45 in = 0.67183 m (the pedestal; rtb-python includes it, the
    MATLAB RTB uses d1 = 0 — it only shifts the pose by Tz(d1), J and τ are unchanged).
    Link 1 has m = 0 and I = (0, 0.35, 0) (Armstrong: only the inertia about the joint-1
    axis is identifiable); pinocchio accepts the zero mass.  Motor inertia (Jm G²),
    viscous and Coulomb friction are *not* in the rigid-body model."""
    pi = math.pi
    rows = (
        DHRow(d=26.45 * INCH, a=0.0, alpha=pi / 2, m=0.0, r=(0, 0, 0), I=(0, 0.35, 0, 0, 0, 0)),
        DHRow(d=0.0, a=0.4318, alpha=0.0, m=17.4, r=(-0.3638, 0.006, 0.2275),
              I=(0.13, 0.524, 0.539, 0, 0, 0)),
        DHRow(d=0.15005, a=0.0203, alpha=-pi / 2, m=4.8, r=(-0.0203, -0.0141, 0.070),
              I=(0.066, 0.086, 0.0125, 0, 0, 0)),
        DHRow(d=0.4318, a=0.0, alpha=pi / 2, m=0.82, r=(0, 0.019, 0),
              I=(1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0)),
        DHRow(d=0.0, a=0.0, alpha=-pi / 2, m=0.34, r=(0, 0, 0), I=(0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0)),
        DHRow(d=0.0, a=0.0, alpha=0.0, m=0.09, r=(0, 0, 0.032),
              I=(0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0)),
    )  # fmt: skip
    lim = ((-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266))
    table = DHTable(
        rows=rows,
        q_min=tuple(lo * DEG for lo, _ in lim),
        q_max=tuple(hi * DEG for _, hi in lim),
        qd_max=(2.0, 2.0, 2.0, 4.0, 4.0, 4.0),
        tau_max=(97.6, 186.4, 89.4, 24.2, 20.1, 21.3),
    )
    return _dh_robot(
        "puma560", table,
        q_nominal=(0.0, pi / 4, -pi, 0.0, pi / 4, 0.0), has_dynamics=True, planar=False,
        source="standard DH + dynamics: Corke & Armstrong-Hélouvry ICRA 1994, as in "
               "roboticstoolbox-python 1.5.0 models.DH.Puma560 (d1 = 0.6718 m pedestal)",
        limits_source=(
            "q: roboticstoolbox-python 1.5.0 qlim [−160,160], [−45,225], [−225,45], "
            "[−110,170], [−100,100], [−266,266] deg (robots.md 6.6); τ: the often-quoted peak "
            "joint torques [97.6, 186.4, 89.4, 24.2, 20.1, 21.3] N·m (robots.md 6.6, flagged "
            "'check'; they exceed the model's static gravity load); q̇: no published source "
            "found — suite assumption 2 rad/s (joints 1–3) and 4 rad/s (wrist 4–6)."
        ),
        description="Unimation Puma 560, 6R with spherical wrist.",
    )  # fmt: skip


def _stanford() -> Robot:
    """Stanford arm (AIM-177), standard DH with prismatic joint 3; kinematics only
    (the Paul 1981 inertials in robots.md 6.2 have implausible COM values)."""
    pi = math.pi
    rows = (
        DHRow(d=0.412, alpha=-pi / 2),
        DHRow(d=0.154, alpha=pi / 2),
        DHRow(theta=-pi / 2, a=0.0203, alpha=0.0, joint="P"),
        DHRow(alpha=-pi / 2),
        DHRow(alpha=pi / 2),
        DHRow(alpha=0.0),
    )
    table = DHTable(
        rows=rows,
        q_min=(-170 * DEG, -170 * DEG, 12 * INCH, -170 * DEG, -90 * DEG, -170 * DEG),
        q_max=(170 * DEG, 170 * DEG, 50 * INCH, 170 * DEG, 90 * DEG, 170 * DEG),
        qd_max=(1.0, 1.0, 0.5, 2.0, 2.0, 2.0),
        tau_max=(math.inf,) * 6,
    )
    return _dh_robot(
        "stanford", table,
        q_nominal=(0.0, 0.8, 0.6, 0.0, 0.6, 0.0), has_dynamics=False, planar=False,
        source="standard DH, Stanford AIM-177 as in roboticstoolbox-python models.DH.Stanford "
               "(robots.md 6.2); kinematics only",
        limits_source=(
            "q: roboticstoolbox-python DH.Stanford qlim (±170°, ±170°, 12–50 in, ±170°, ±90°, "
            "±170°); q̇: suite assumption 1, 1 rad/s, 0.5 m/s, 2, 2, 2 rad/s; τ: none (inf), "
            "kinematics-only model."
        ),
        description="Stanford arm, RRPRRR, spherical wrist.",
    )  # fmt: skip


def _iiwa14() -> Robot:
    """KUKA LBR iiwa 14 R820, standard DH (all a = 0; d = 0.36, 0.42, 0.40, 0.126),
    kinematics only.  The α signs are chosen so each DH axis equals the URDF axis
    (rtb-data ``lbr_iiwa_14_r820.urdf``: z, y, z, −y, z, y, z); at q = 0 the arm is straight
    up.  The URDF has ±0.436 mm x offsets at joints 2 and 4 that the DH table ignores."""
    pi = math.pi
    d = (0.36, 0.0, 0.42, 0.0, 0.40, 0.0, 0.126)
    alpha = (-pi / 2, pi / 2, pi / 2, -pi / 2, -pi / 2, pi / 2, 0.0)
    lim = (170, 120, 170, 120, 170, 120, 175)
    vel = (85, 85, 100, 75, 130, 135, 135)
    table = DHTable(
        rows=tuple(DHRow(d=di, alpha=ai) for di, ai in zip(d, alpha)),
        q_min=tuple(-v * DEG for v in lim),
        q_max=tuple(v * DEG for v in lim),
        qd_max=tuple(v * DEG for v in vel),
        tau_max=(320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0),
    )
    return _dh_robot(
        "iiwa14", table,
        q_nominal=(0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0), has_dynamics=False, planar=False,
        source="standard DH from the RTB kuka_lbr_iiwa xacro origins (robots.md 6.5); "
               "kinematics only",
        limits_source=(
            "q: ±170, ±120, ±170, ±120, ±170, ±120, ±175 deg; q̇: 85, 85, 100, 75, 130, 135, "
            "135 deg/s (KUKA spec, robots.md 6.5; same as the rtb-data URDF); τ: 320, 320, 176, "
            "176, 110, 40, 40 N·m (Drake README citing the KUKA brochure)."
        ),
        description="KUKA LBR iiwa 14 R820, 7R redundant.",
    )  # fmt: skip


# ====================================================================== URDF robots


def erd_robots_dir() -> str:
    """The ``robots/`` folder of the installed example-robot-data package (cmeel layout)."""
    rel = os.path.join("cmeel.prefix", "share", "example-robot-data", "robots")
    cands = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path]
    for base in cands:
        if base:
            d = os.path.join(base, rel)
            if os.path.isdir(d):
                return d
    raise ValueError(
        "example-robot-data is not installed: no cmeel.prefix/share/example-robot-data/robots "
        "folder on sys.path (pip install example-robot-data)."
    )


def _joint_types_of(model: pin.Model) -> tuple[str, ...]:
    from problems.symbolic import joint_axes

    return tuple(t for t, _ in joint_axes(model))


def _add_tool_frames(model: pin.Model, tool_frame_name: str) -> None:
    """Add 'flange' (= last joint's frame) and 'tool' (= the URDF frame) as OP frames."""
    last = model.njoints - 1
    fid = model.getFrameId(tool_frame_name)
    if fid >= len(model.frames):
        raise ValueError(f"URDF frame {tool_frame_name!r} not found.")
    fr = model.frames[fid]
    if fr.parentJoint != last:
        raise ValueError(f"Frame {tool_frame_name!r} is not attached to the last joint.")
    model.addFrame(pin.Frame("flange", last, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("tool", last, 0, fr.placement, pin.FrameType.OP_FRAME))


def _panda() -> Robot:
    path = os.path.join(erd_robots_dir(), "panda_description", "urdf", "panda.urdf")
    full = pin.buildModelFromUrdf(path)
    lock = [full.getJointId(nm) for nm in ("panda_finger_joint1", "panda_finger_joint2")]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    model.name = "panda"
    _add_tool_frames(model, "panda_hand_tcp")
    return Robot(
        "panda", model,
        joint_types=_joint_types_of(model),
        q_nominal=(0.0, -0.3, 0.0, -2.2, 0.0, 2.0, math.pi / 4), has_dynamics=True, planar=False,
        source="example-robot-data 6.0.0 panda_description/urdf/panda.urdf (fingers locked "
               "at 0, hand+finger inertia merged into link 7); tool = panda_hand_tcp",
        limits_source=(
            "all from the URDF (robots.md 6.3/6.6): q [−2.8973, 2.8973], [−1.7628, 1.7628], "
            "[−2.8973, 2.8973], [−3.0718, −0.0698], [−2.8973, 2.8973], [−0.0175, 3.7525], "
            "[−2.8973, 2.8973] rad; q̇ 2.175 (1–4), 2.61 (5–7) rad/s; τ 87 (1–4), 12 (5–7) N·m."
        ),
        description="Franka Emika Panda, 7R redundant; flange = panda_link7 frame, tool = "
                    "hand TCP (Tz(0.107) Rz(−π/4) Tz(0.1034)).",
    )  # fmt: skip


def _ur5() -> Robot:
    path = os.path.join(erd_robots_dir(), "ur_description", "urdf", "ur5_robot.urdf")
    model = pin.buildModelFromUrdf(path)
    model.name = "ur5"
    _add_tool_frames(model, "tool0")
    pi = math.pi
    return Robot(
        "ur5", model,
        joint_types=_joint_types_of(model),
        q_nominal=(0.0, -pi / 2, pi / 2, -pi / 2, -pi / 2, 0.0), has_dynamics=True,
        planar=False,
        source="example-robot-data 6.0.0 ur_description/urdf/ur5_robot.urdf; base = base_link, "
               "tool = tool0",
        limits_source=(
            "all from the URDF (robots.md 6.6): q ±2π (elbow ±π) rad; q̇ 3.15 (1–3), 3.2 (4–6) "
            "rad/s; τ 150 (1–3), 28 (4–6) N·m."
        ),
        description="Universal Robots UR5, 6R; flange = wrist_3_link frame, tool = tool0.",
    )  # fmt: skip


_BUILDERS: dict[str, Callable[[], Robot]] = {
    "planar2r": _planar2r,
    "planar3r": _planar3r,
    "puma560": _puma560,
    "stanford": _stanford,
    "iiwa14": _iiwa14,
    "panda": _panda,
    "ur5": _ur5,
}


def list_robots() -> list[str]:
    """Names accepted by :func:`load_robot`."""
    return list(_BUILDERS)


@cache
def _load(name: str) -> Robot:
    return _BUILDERS[name]()


def load_robot(name: str) -> Robot:
    """The cached :class:`Robot` called ``name`` (one object per process)."""
    if name not in _BUILDERS:
        raise ValueError(f"Unknown robot {name!r}; available: {', '.join(_BUILDERS)}.")
    return _load(name)
