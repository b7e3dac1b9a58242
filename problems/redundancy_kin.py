"""Kernels of the ``redundancy`` family: task Jacobian, manipulability and its analytic gradient,
task-space error and the per-step velocity laws (seed 2.4, eqs 2.64–2.76).

Everything here is plain numpy on a 6×n geometric Jacobian ``[v; ω]`` in the base frame (seed
2.58) so that the control loops in :mod:`problems.redundancy` stay lean (one pinocchio pass per
step, no Python-level loops over joints).
"""

from __future__ import annotations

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


def manipulability_and_gradient(J: np.ndarray, rows: tuple[int, ...]) -> tuple[float, np.ndarray]:
    """w = sqrt(det(J_r J_rᵀ)) (2.76) and ∂w/∂q from the kinematic Hessian (revolute joints).

    ∂w/∂q_i = w · Σ_{ρ,j} (A⁻¹J_r)_{ρj} (∂J_r/∂q_i)_{ρj} with A = J_r J_rᵀ, and the geometric
    Jacobian's Hessian (Haviland & Corke, Part I) ∂J_vj/∂q_i = J_ω,a × J_v,b (a = min(i, j),
    b = max(i, j)), ∂J_ωj/∂q_i = J_ω,i × J_ω,j for i < j (else 0).  Zero at a singularity.
    """
    n = J.shape[1]
    Jr = J[rows, :]
    A = Jr @ Jr.T
    det = np.linalg.det(A)
    if not det > 0.0:
        return 0.0, np.zeros(n)
    w = float(np.sqrt(det))
    K = np.zeros((6, n))
    K[rows, :] = np.linalg.solve(A, Jr)
    Jv, Jw = J[:3], J[3:]
    # C[:, a, b] = J_ω,a × J_v,b and D[:, a, b] = J_ω,a × J_ω,b, both 3×n×n
    wa = Jw[:, :, None]
    C = np.cross(wa, Jv[:, None, :], axis=0)
    D = np.cross(wa, Jw[:, None, :], axis=0)
    # linear part: H_v[i, j] = C[min, max] -> Σ_j K_v[:, j]·C[:, i, j] (j ≥ i) + K_v[:, j]·C[:, j, i] (j < i)
    G1 = np.einsum("rj,rij->ij", K[:3], C)  # K_vj · C[i, j]
    G2 = np.einsum("rj,rji->ij", K[:3], C)  # K_vj · C[j, i]
    up = np.triu(np.ones((n, n), dtype=bool))
    g = np.where(up, G1, G2).sum(axis=1)
    # angular part: Σ_{j>i} K_ωj · (J_ω,i × J_ω,j)
    G3 = np.einsum("rj,rij->ij", K[3:], D)
    g += np.triu(G3, 1).sum(axis=1)
    return w, w * g


def manipulability(J: np.ndarray, rows: tuple[int, ...]) -> float:
    """w = sqrt(det(J_r J_rᵀ)) (seed 2.76); 0 when J_r loses rank."""
    Jr = J[rows, :]
    det = float(np.linalg.det(Jr @ Jr.T))
    return float(np.sqrt(det)) if det > 0.0 else 0.0


def task_error(M: pin.SE3, p_des: np.ndarray, R_des: np.ndarray, rows: tuple[int, ...]) -> np.ndarray:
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


def damper_bounds(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, qd_max: np.ndarray,
                  eta: float, rho_i: float, rho_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocity bounds with position limits as velocity dampers (Haviland & Corke 2020):
    q̇ ≤ η (ρ − ρs)/(ρi − ρs) where ρ = q_max − q < ρi (and the mirror image at q_min)."""
    s = eta / (rho_i - rho_s)
    up = q_max - q
    lo = q - q_min
    ub = np.where(up < rho_i, np.minimum(qd_max, s * (up - rho_s)), qd_max)
    lb = np.where(lo < rho_i, np.maximum(-qd_max, -s * (lo - rho_s)), -qd_max)
    return lb, ub
