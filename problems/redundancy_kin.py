"""Kernels of the ``redundancy`` family: task Jacobian, manipulability and its analytic gradient,
task-space error and the per-step velocity laws (seed 2.4, eqs 2.64–2.76).

Everything here is plain numpy on a 6×n geometric Jacobian ``[v; ω]`` in the base frame (seed
2.58) so that the control loops in :mod:`problems.redundancy` stay lean (one pinocchio pass per
step, no Python-level loops over joints).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from problems.paths import orientation_error

#: task name -> rows of the 6×n Jacobian, for spatial and planar robots
TASK_ROWS_SPATIAL = {"position": (0, 1, 2), "pose": (0, 1, 2, 3, 4, 5)}
TASK_ROWS_PLANAR = {"position": (0, 1), "pose": (0, 1, 5)}


def task_rows(task: str, planar: bool) -> tuple[int, ...]:
    """Jacobian rows of ``task`` ("position" | "pose"); planar arms use x, y (and ω_z)."""
    return (TASK_ROWS_PLANAR if planar else TASK_ROWS_SPATIAL)[task]


class Kin:
    """One pinocchio Model/Data pair for the tool frame: ``T, J = kin(q)`` in one pass."""

    def __init__(self, model: pin.Model, frame: str = "tool") -> None:
        self.model = model
        self.data = model.createData()
        self.fid = model.getFrameId(frame)
        self._lwa = pin.LOCAL_WORLD_ALIGNED

    def __call__(self, q: np.ndarray) -> tuple[pin.SE3, np.ndarray]:
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)  # forward kinematics included
        M = pin.updateFramePlacement(m, d, self.fid)
        return M, pin.getFrameJacobian(m, d, self.fid, self._lwa)


class ManipGrad:
    """w = sqrt(det(J_r J_rᵀ)) (2.76) and its analytic gradient ∂w/∂q, lean (buffers kept).

    ∂w/∂q_i = w · Σ_{ρ,j} K_{ρj} (∂J/∂q_i)_{ρj} with K = (J_r J_rᵀ)⁻¹ J_r zero-padded to 6
    rows, and the geometric Jacobian's Hessian (Haviland & Corke, Part I, revolute joints):
    ∂J_vj/∂q_i = J_ω,a × J_v,b (a = min(i, j), b = max(i, j)), ∂J_ωj/∂q_i = J_ω,i × J_ω,j for
    i < j (else 0).  With triple products, K_vj·(J_ωi × J_vj) = J_ωi·(J_vj × K_vj) etc., the sum
    over j becomes three (3×n)·(n×n) triangular products, so one call is ~20 numpy ops.
    Returns (0, 0) at a singularity."""

    def __init__(self, n: int, rows: tuple[int, ...]) -> None:
        self.n, self.rows = n, tuple(rows)
        r = self.rows
        self._sl = slice(0, len(r)) if r == tuple(range(len(r))) else list(r)
        self.K = np.zeros((6, n))
        # X = [u | s | t] with u = J_v × K_v, s = K_v × J_ω, t = J_ω × K_ω (columns j); t = 0
        # for position-only tasks (K_ω = 0) and is then left out.
        # Z[:, :n] = Σ_{j<i} s_j,  Z[:, n:] = Σ_{j≥i} u_j + Σ_{j>i} t_j
        self.has_w = any(i >= 3 for i in r)
        m = 3 if self.has_w else 2
        self.a = np.empty((3, m * n))
        self.b = np.empty((3, m * n))
        self.X = np.empty((3, m * n))
        self.Z = np.empty((3, 2 * n))
        one = np.ones((n, n))
        T = np.zeros((m * n, 2 * n))
        T[n : 2 * n, :n] = np.triu(one, 1)
        T[:n, n:] = np.tril(one)
        if self.has_w:
            T[2 * n :, n:] = np.tril(one, -1)
        self.T = T

    def __call__(self, J: np.ndarray) -> tuple[float, np.ndarray]:
        n = self.n
        Jr = J[self._sl]
        A = Jr @ Jr.T
        det = np.linalg.det(A)
        if not det > 0.0:
            return 0.0, np.zeros(n)
        w = math.sqrt(det)
        K = self.K
        K[self._sl] = np.linalg.solve(A, Jr)
        a, b, X = self.a, self.b, self.X
        a[:, :n] = J[:3]
        a[:, n : 2 * n] = K[:3]
        b[:, :n] = K[:3]
        b[:, n : 2 * n] = J[3:]
        if self.has_w:
            a[:, 2 * n :] = J[3:]
            b[:, 2 * n :] = K[3:]
        np.multiply(a[1], b[2], out=X[0])
        X[0] -= a[2] * b[1]
        np.multiply(a[2], b[0], out=X[1])
        X[1] -= a[0] * b[2]
        np.multiply(a[0], b[1], out=X[2])
        X[2] -= a[1] * b[0]
        Z = np.matmul(X, self.T, out=self.Z)
        g = (J[:3] * Z[:, :n]).sum(axis=0)
        g += (J[3:] * Z[:, n:]).sum(axis=0)
        return w, w * g


def manipulability(J: np.ndarray, rows: tuple[int, ...]) -> float:
    """w = sqrt(det(J_r J_rᵀ)) (seed 2.76); 0 when J_r loses rank."""
    Jr = J[rows, :]
    det = float(np.linalg.det(Jr @ Jr.T))
    return float(np.sqrt(det)) if det > 0.0 else 0.0


def task_error(
    M: pin.SE3, p_des: np.ndarray, R_des: np.ndarray, rows: tuple[int, ...]
) -> np.ndarray:
    """Task-space error e (r,) on the selected rows: position, and orientation (angle-axis)."""
    if len(rows) <= 3 and max(rows) < 3:
        return (p_des - M.translation)[list(rows)]
    e6 = np.empty(6)
    e6[:3] = p_des - M.translation
    e6[3:] = orientation_error(R_des, M.rotation)
    return e6[list(rows)]


def pinv_velocity(Jr: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Minimum-norm q̇ = J⁺ v = Jᵀ (J Jᵀ)⁻¹ v (seed 2.71)."""
    return Jr.T @ np.linalg.solve(Jr @ Jr.T, v)


def null_space_projection(Jr: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """(1 − J⁺J) q̇₀ (seed 2.65): a joint velocity that leaves the task velocity unchanged."""
    return q0 - Jr.T @ np.linalg.solve(Jr @ Jr.T, Jr @ q0)


def gradient_projection_velocity(Jr: np.ndarray, v: np.ndarray, g: np.ndarray) -> np.ndarray:
    """q̇ = J⁺ v + (1 − J⁺J) g with g = k_w ∇w (seed 2.75 for the criterion −w, so that w is
    maximised); written as g + J⁺(v − J g) so that it costs one r×r solve."""
    return g + Jr.T @ np.linalg.solve(Jr @ Jr.T, v - Jr @ g)


def damper_bounds(
    q: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    qd_max: np.ndarray,
    eta: float,
    rho_i: float,
    rho_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocity bounds with position limits as velocity dampers (Haviland & Corke 2020):
    q̇ ≤ η (ρ − ρs)/(ρi − ρs) where ρ = q_max − q < ρi (and the mirror image at q_min)."""
    s = eta / (rho_i - rho_s)
    up = q_max - q
    lo = q - q_min
    ub = np.where(up < rho_i, np.minimum(qd_max, s * (up - rho_s)), qd_max)
    lb = np.where(lo < rho_i, np.maximum(-qd_max, -s * (lo - rho_s)), -qd_max)
    return lb, ub


class DamperBounds:
    """:func:`damper_bounds` with its constants folded and its buffers kept (the QP loop's)."""

    def __init__(self, q_min, q_max, qd_max, eta: float, rho_i: float, rho_s: float) -> None:
        self.s = eta / (rho_i - rho_s)
        self.c_up, self.c_lo = q_max - rho_s, q_min + rho_s
        self.on_up, self.on_lo = q_max - rho_i, q_min + rho_i  # damper acts beyond these
        self.qd, self.nqd = np.array(qd_max, float), -np.array(qd_max, float)
        n = len(self.qd)
        self.lb, self.ub = np.empty(n), np.empty(n)
        self.m = np.empty(n, dtype=bool)

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lb, ub, m = self.lb, self.ub, self.m
        np.subtract(self.c_up, q, out=ub)
        ub *= self.s
        np.minimum(ub, self.qd, out=ub)
        np.less_equal(q, self.on_up, out=m)
        np.copyto(ub, self.qd, where=m)
        np.subtract(self.c_lo, q, out=lb)
        lb *= self.s
        np.maximum(lb, self.nqd, out=lb)
        np.greater_equal(q, self.on_lo, out=m)
        np.copyto(lb, self.nqd, where=m)
        return lb, ub
