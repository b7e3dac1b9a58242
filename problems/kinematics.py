"""The kinematics kernel: the one copy of the arithmetic that every family's loops run.

Everything works on the 6×n geometric Jacobian of the tool-frame origin in the base frame,
rows ``[v; ω]`` (seed 2.58, see docs/references.md), and on 4×4 homogeneous poses:

* task rows: which rows of J a task uses (:data:`TASK_ROWS`, :func:`task_rows`);
* pose error ``e = [p_d − p; log(R_d Rᵀ)]``: the error x_d − x(q) of seed §5.6.1 with its
  orientation part an angle-axis vector (pinocchio's log3), so that ė = v_d − J q̇ on those rows;
* the fast FK + Jacobian path: ``q -> (T, J)`` in one pinocchio pass, without argument checks;
* manipulability ``w = sqrt(det(J_r J_rᵀ))`` (seed 2.76) and its analytic gradient ∂w/∂q;
* the damped-least-squares step ``δ = J_rᵀ (J_r J_rᵀ + λ1)⁻¹ e`` (seed 5.16–5.17) and the
  closed-loop IK of a sampled path with it (:func:`clik_path`);
* the same quantities as casadi SX expressions for the compiled paths (``sx_*``): the pose
  error with pinocchio's log3, w by an unrolled Cholesky factorisation, its gradient and
  Hessian, and the drift J̇q̇ of a step (casadi is imported inside those functions only).

The numeric functions are lean on purpose (no validation, preallocated buffers): they sit inside
per-step control loops and per-iteration IK loops. :class:`problems.robots.Robot` wraps
them with argument checks for everyone else.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv as _dposv
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dpotrs as _dpotrs

__all__ = [
    "PLANAR_POSE",
    "TASK_ROWS",
    "ClikPath",
    "FKJacobian",
    "ManipulabilityGradient",
    "StepKinematicsSX",
    "clik_path",
    "dls_step",
    "error_norms",
    "fk_function",
    "fk_jacobian_function",
    "manipulability",
    "orientation_error",
    "pose_error",
    "rows_of",
    "sx_log3",
    "sx_manipulability",
    "sx_pose_error",
    "sx_step_kinematics",
    "task_jacobian",
    "task_rows",
]

# ---------------------------------------------------------------- task rows

#: Row selections of the 6×n Jacobian ``[vx, vy, vz, ωx, ωy, ωz]`` (and of the pose error)
#: by task name. Planar arms move in the base x–y plane: their tasks use x, y (and ω_z).
TASK_ROWS: dict[str, tuple[int, ...]] = {
    "all": (0, 1, 2, 3, 4, 5),
    "pose": (0, 1, 2, 3, 4, 5),
    "position": (0, 1, 2),
    "orientation": (3, 4, 5),
    "planar_position": (0, 1),
    "planar_pose": (0, 1, 5),
}
#: x, y and the rotation about z: the pose task of a planar arm.
PLANAR_POSE = TASK_ROWS["planar_pose"]


def rows_of(rows: str | Sequence[int]) -> tuple[int, ...]:
    """Row indices of a task name in :data:`TASK_ROWS` or of an explicit index sequence."""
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


def task_rows(task: str, planar: bool) -> tuple[int, ...]:
    """Rows of ``task`` ("position" | "pose" | a :data:`TASK_ROWS` name) for a spatial or a
    planar arm: a planar arm's position is (x, y), its pose (x, y, φ about z)."""
    if planar and task in ("position", "pose"):
        task = "planar_" + task
    return rows_of(task)


def task_jacobian(J: np.ndarray, task: str | Sequence[int]) -> np.ndarray:
    """Rows of a 6×n Jacobian ``[v; ω]`` for a task: ``"position"`` (x, y, z), ``"pose"``
    (all six), ``"orientation"``, ``"planar_position"`` (x, y), ``"planar_pose"``
    (x, y, ω_z), or explicit row indices."""
    J = np.asarray(J)
    if J.ndim != 2 or J.shape[0] != 6:
        raise ValueError(f"task_jacobian expects a 6×n Jacobian, got shape {J.shape}.")
    return J[list(rows_of(task))]


def _row_take(rows: tuple[int, ...]) -> slice | list[int]:
    """A view (slice) where the rows are one contiguous ascending run, else a row list."""
    r0 = rows[0]
    return slice(r0, r0 + len(rows)) if rows == tuple(range(r0, r0 + len(rows))) else list(rows)


# ---------------------------------------------------------------- pose error

_log3 = pin.log3


def orientation_error(R_d: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Angle-axis error ``log(R_d Rᵀ)`` (rad, base frame): ω = K e_O drives R to R_d."""
    return _log3(R_d @ R.T)


def pose_error(
    T: np.ndarray, p_d: np.ndarray, R_d: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """6-vector ``e = [p_d − p; log(R_d Rᵀ)]`` (m, rad; base frame) of pose T against the
    desired position ``p_d`` and orientation ``R_d``; written into ``out`` when given."""
    e = np.empty(6) if out is None else out
    np.subtract(p_d, T[:3, 3], out=e[:3])
    e[3:] = _log3(R_d @ T[:3, :3].T)
    return e


def error_norms(
    T: np.ndarray, p_d: np.ndarray, R_d: np.ndarray, planar: bool
) -> tuple[float, float]:
    """(position error in m, orientation error in rad) of pose T against (p_d, R_d); a planar
    arm's on its task rows: (x, y) and the rotation about z."""
    e = pose_error(T, p_d, R_d)
    if planar:
        return float(np.hypot(e[0], e[1])), float(abs(e[5]))
    return float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))


# ---------------------------------------------------------------- fast forward kinematics

FKJacobian = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def fk_jacobian_function(
    model: pin.Model, frame: str = "tool", data: pin.Data | None = None
) -> FKJacobian:
    """``q -> (T, J)``: 4×4 pose of ``frame`` in the base frame and its 6×n geometric
    Jacobian (rows [v; ω], seed 2.58) from one pinocchio pass, with no argument checks.

    ``data`` defaults to a Data of its own, so that loops never share state with others."""
    m = model
    d = m.createData() if data is None else data
    fid = m.getFrameId(frame)
    lwa = pin.LOCAL_WORLD_ALIGNED
    cjj, ufp, gfj = pin.computeJointJacobians, pin.updateFramePlacement, pin.getFrameJacobian

    def fkj(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cjj(m, d, q)  # forward kinematics included
        T = ufp(m, d, fid).homogeneous
        return T, gfj(m, d, fid, lwa)

    return fkj


def fk_function(
    model: pin.Model, frame: str = "tool", data: pin.Data | None = None
) -> Callable[[np.ndarray], np.ndarray]:
    """``q -> T``: 4×4 pose of ``frame`` in the base frame (seed 2.40), no argument checks."""
    m = model
    d = m.createData() if data is None else data
    fid = m.getFrameId(frame)
    fwd, ufp = pin.forwardKinematics, pin.updateFramePlacement

    def fk(q: np.ndarray) -> np.ndarray:
        fwd(m, d, q)
        return ufp(m, d, fid).homogeneous

    return fk


# ---------------------------------------------------------------- manipulability


def manipulability(J: np.ndarray, rows: tuple[int, ...] | None = None) -> float:
    """w = sqrt(det(J_r J_rᵀ)) (seed 2.76) of the rows ``rows`` of J (all of J when None), as
    the product of the diagonal of the Cholesky factor of J_r J_rᵀ; 0 when J_r loses rank."""
    Jr = J if rows is None or rows == TASK_ROWS["all"] else J[list(rows)]
    c, info = _dpotrf(Jr @ Jr.T, lower=1, clean=0)
    return max(math.prod(c.diagonal().tolist()), 0.0) if info == 0 else 0.0


class ManipulabilityGradient:
    """``(w, ∂w/∂q) = grad(J)`` for the rows ``rows`` of an n-joint arm, buffers kept.

    ∂w/∂q_i = w · tr((J_r J_rᵀ)⁻¹ ∂J_r/∂q_i J_rᵀ) = w · Σ (∂J/∂q_i ∘ K) with K = A⁻¹ J_r
    (A = J_r J_rᵀ, zero-padded to 6 rows). The kinematic Hessian (Haviland & Corke 2023,
    Part I; docs/references.md) is ∂J_vj/∂q_i = J_ω,min(i,j) × J_v,max(i,j) and
    ∂J_ωj/∂q_i = J_ω,i × J_ω,j for i < j (else 0), valid for revolute and prismatic joints
    (a prismatic joint's J_ω column is 0). With triple products the sum over j collapses to
    cumulative sums, so one call costs O(n). At a singularity (A not positive definite)
    w = 0 and the gradient returned is zero."""

    def __init__(self, n: int, rows: str | Sequence[int] = "all") -> None:
        self.n = int(n)
        self.rows = rows_of(rows)
        self._take = _row_take(self.rows)
        # E rows: [Jv, Kv, Jw, Kw], each 3 rows extended cyclically to 5 (x y z x y) so that
        # one broadcast expression gives the three column-wise cross products. Row r of K
        # (0..5) goes to E[1 + 2 (r // 3), r % 3]; the rows of K a task does not use stay 0.
        self._E = np.zeros((4, 5, self.n))
        self._ki = np.array([1 + 2 * (r // 3) for r in self.rows])
        self._kj = np.array([r % 3 for r in self.rows])

    def __call__(self, J: np.ndarray) -> tuple[float, np.ndarray]:
        Jr = J[self._take]
        c, info = _dpotrf(Jr @ Jr.T, lower=1, clean=0)  # A = L Lᵀ, so w = Π diag(L)
        if info != 0:
            return 0.0, np.zeros(self.n)
        w = math.prod(c.diagonal().tolist())
        if not w > 0.0:
            return 0.0, np.zeros(self.n)
        K, _ = _dpotrs(c, Jr, lower=1)  # K = A⁻¹ J_r
        E = self._E
        E[0::2, :3] = J.reshape(2, 3, self.n)
        E[self._ki, self._kj] = K
        E[:, 3:] = E[:, :2]
        X = E[0:3, 1:4] * E[1:4, 2:5] - E[0:3, 2:5] * E[1:4, 1:4]
        # X[0] = u = Jv×Kv, X[1] = s = Kv×Jw, X[2] = t = Jw×Kw (columns j)
        RC = np.cumsum(X[:, :, ::-1], axis=2)[:, :, ::-1]  # Σ_{j≥i}
        rc = RC[0] + RC[2] - X[2]  # Σ_{j≥i} u_j + Σ_{j>i} t_j  (pairs with Jw_i)
        cs = RC[1][:, :1] - RC[1]  # Σ_{j<i} s_j                 (pairs with Jv_i)
        grad = (J[3:] * rc + J[:3] * cs).sum(axis=0)
        return w, w * grad


# ---------------------------------------------------------------- damped least squares


def dls_step(J: np.ndarray, e: np.ndarray, lam: float) -> np.ndarray | None:
    """The damped-least-squares step δ = Jᵀ (J Jᵀ + λ1)⁻¹ e = (JᵀJ + λ1)⁻¹ Jᵀ e (seed
    5.16–5.17 with λ = k²), by a Cholesky solve (LAPACK dposv) of the m×m system; None when
    J Jᵀ + λ1 is not positive definite (λ = 0 at a singularity): the caller decides."""
    M = J.dot(J.T)
    if lam != 0.0:
        diag = M.ravel()[:: M.shape[0] + 1]  # a view of M's diagonal (M is C-contiguous)
        diag += lam
    _, x, info = _dposv(M, e, overwrite_a=1)  # M is ours to overwrite
    return J.T.dot(x) if info == 0 else None


@dataclass
class ClikPath:
    """:func:`clik_path`'s answer: the joint samples reached, the largest task-row residual of
    each (m or rad) and the first sample that did not converge (None when all did)."""

    q: np.ndarray  # (K, n), rows after ``failed_at`` unset (the start repeated)
    residual: np.ndarray  # (K,)
    failed_at: int | None


def clik_path(
    model: pin.Model,
    rows: tuple[int, ...],
    p: np.ndarray,
    R: np.ndarray,
    q0: np.ndarray,
    tol: float,
    iters: int = 50,
    damping: float = 1e-4,
) -> ClikPath:
    """Closed-loop IK along sampled poses (p_k, R_k) on the task rows (seed §5.6.1): from q0,
    each sample converged with damped-least-squares steps (λ = ``damping``², 5.16–5.17) to
    ``tol`` in every row, started at the previous sample's answer; it stops at the first sample
    that does not converge within ``iters`` steps (out of reach, or through a singularity).
    Joint limits are not imposed: this asks whether the path lies in the workspace."""
    fkj = fk_jacobian_function(model)
    rl = list(rows)
    K = len(p)
    Q = np.repeat(np.asarray(q0, float)[None, :], K, axis=0)
    res = np.full(K, np.inf)
    q = Q[0].copy()
    e6 = np.empty(6)
    for k in range(K):
        for _ in range(iters + 1):
            T, J = fkj(q)
            e = pose_error(T, p[k], R[k], e6)[rl]
            res[k] = float(np.max(np.abs(e)))
            if res[k] <= tol:
                break
            d = dls_step(J[rl], e, damping**2)
            if d is None or not np.all(np.isfinite(d)):
                break
            q = q + d
        if not res[k] <= tol:
            return ClikPath(Q, res, k)
        Q[k] = q
    return ClikPath(Q, res, None)


# ---------------------------------------------------------------- symbolic (casadi SX)

_EPS = float(np.finfo(float).eps)
_PREC2 = _EPS ** (1.0 / 3.0)  # pinocchio TaylorSeriesExpansion<double>::precision<2>()


def sx_log3(R):
    """pinocchio's ``log3`` as casadi SX, branch for branch (the same branches as its C++)."""
    import casadi as ca

    ite, eps, prec = ca.if_else, _EPS, _PREC2
    c0 = R[:, 0] / ca.norm_2(R[:, 0])
    c1 = R[:, 1] / ca.norm_2(R[:, 1])
    c2 = ca.cross(c0, c1)
    c0 = ca.cross(c1, c2)
    Rn = ca.horzcat(c0, c1, c2)
    tr = Rn[0, 0] + Rn[1, 1] + Rn[2, 2]
    cos_v = (tr - 1.0) / 2.0
    # singular case θ ≈ π: axis from the largest diagonal entry
    val = [2.0 * Rn[i, i] - tr + 1.0 for i in range(3)]
    thetas, axes = [], []
    for i0 in range(3):
        i1, i2 = (i0 + 1) % 3, (i0 + 2) % 3
        s = ca.sqrt(val[i0] + eps + eps * eps) * ite(Rn[i2, i1] >= Rn[i1, i2], 1.0, -1.0)
        ax = [None, None, None]
        ax[i0] = s / 2.0
        ax[i1] = 1.0 / (2.0 * s) * (Rn[i1, i0] + Rn[i0, i1])
        ax[i2] = 1.0 / (2.0 * s) * (Rn[i2, i0] + Rn[i0, i2])
        w = 1.0 / (2.0 * s) * (Rn[i2, i1] - Rn[i1, i2])
        nrm = ca.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
        thetas.append(2.0 * ca.atan2(nrm, w))
        axes.append([a / nrm for a in ax])

    def pick(x0, x1, x2):
        return ite(val[0] >= val[1], ite(val[0] >= val[2], x0, x2), ite(val[1] >= val[2], x1, x2))

    th_s = pick(*thetas)
    ax_s = [pick(axes[0][k], axes[1][k], axes[2][k]) for k in range(3)]
    acos_exp = ca.sqrt(2.0 * (1.0 - cos_v) + eps * eps)
    th_n = ite(tr <= 3.0 - prec, ite(tr >= -1.0 + prec, ca.acos(cos_v), np.pi - acos_exp), acos_exp)
    asym = [0.5 * (Rn[2, 1] - Rn[1, 2]), 0.5 * (Rn[0, 2] - Rn[2, 0]), 0.5 * (Rn[1, 0] - Rn[0, 1])]
    n2 = asym[0] * asym[0] + asym[1] * asym[1] + asym[2] * asym[2]
    t = ite(th_n >= prec, th_n / ca.sin(th_n), 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0)
    nominal = cos_v >= -1.0 + prec
    return ca.vertcat(*[ite(nominal, t * asym[k], th_s * ax_s[k]) for k in range(3)])


def sx_pose_error(T, P):
    """:func:`pose_error` as casadi SX: ``[p_d − p; log3(R_d Rᵀ)]`` of the 4×4 pose T against
    the target ``P = [p_d; R_d row-major]`` (12)."""
    import casadi as ca

    Rd = ca.reshape(P[3:], 3, 3).T  # row-major
    return ca.vertcat(P[:3] - T[:3, 3], sx_log3(Rd @ T[:3, :3].T))


def sx_manipulability(Jr):
    """w = sqrt(det(J_r J_rᵀ)) (seed 2.76) as casadi SX, by an unrolled Cholesky factorisation
    J_r J_rᵀ = L Lᵀ, w = Π L_jj (as :func:`manipulability`): far fewer operations than
    ``casadi.det`` and its derivatives (6 rows: ~600 against ~2,600 instructions; its
    Hessian ~16k against ~106k)."""
    import casadi as ca

    A = Jr @ Jr.T
    m = A.shape[0]
    L = [[None] * m for _ in range(m)]
    w = ca.SX(1.0)
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = ca.sqrt(s)
        w = w * L[j][j]
        for i in range(j + 1, m):
            t = A[i, j]
            for k in range(j):
                t = t - L[i][k] * L[j][k]
            L[i][j] = t / L[j][j]
    return w


@dataclass
class StepKinematicsSX:
    """The kinematics of one velocity-level step at q as casadi SX (:func:`sx_step_kinematics`)."""

    e: Any  # (r,) pose error to the target P on the task rows
    Jr: Any  # (r, n) task rows of the geometric Jacobian [v; ω] (seed 2.58)
    w: Any  # manipulability of J_r (2.76)
    grad: Any  # (n,) ∇w
    hess: Any  # (n, n) ∇²w, or None
    drift: Any  # (r,) (∂(J q̇_p)/∂q) q̇_p on the task rows


def sx_step_kinematics(robot, rows: tuple[int, ...], q, qdp, P, hessian: bool):
    """Pose error, Jacobian rows, w, ∇w (reverse-mode AD of the Cholesky product), ∇²w (forward
    over reverse, when ``hessian``) and the drift a = (∂(J q̇_p)/∂q) q̇_p — the classical
    acceleration of the tool at q̈ = 0 (pinocchio's ``getFrameClassicalAcceleration``), so
    that x(q + Δt q̇) ≈ x + Δt J q̇ + ½Δt² a for q̇ near q̇_p — from the robot's casadi FK and
    Jacobian (problems/robots/symbolic.py)."""
    import casadi as ca

    T = robot.casadi_fk()(q)
    J = robot.casadi_jacobian()(q)
    rl = list(rows)
    Jr = J[rl, :]
    w = sx_manipulability(Jr)
    if hessian:
        H, g = ca.hessian(w, q)
    else:
        H, g = None, ca.gradient(w, q)
    e6 = sx_pose_error(T, P)
    a6 = ca.jtimes(J @ qdp, q, qdp)
    return StepKinematicsSX(e6[rl], Jr, w, g, H, a6[rl])
