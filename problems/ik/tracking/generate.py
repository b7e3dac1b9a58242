"""The generator of held-out ``ik_tracking`` instances (issue 24 §1): a line at fixed
orientation through (or ending at) a singular configuration of the robot, found from its own
Jacobian.

1. *The singularity.* The inverse condition c(q) = σ_min/σ_max of the task Jacobian (seed
   2.61; scale-free) over seeded configurations inside the joint limits (a margin of 5 % of
   each range), then minimised locally (L-BFGS-B inside the same box) from the best few:
   q_s with c(q_s) ≈ 0.
2. *The direction.* Candidates: the translational part of J's lost task direction at q_s (the
   left singular vector of σ_min, where it has one) and seeded random directions (in the
   plane for a planar arm). Each is followed from fk(q_s) both ways at fixed orientation by
   closed-loop IK (problems/kinematics.py ``clik_path``); of those whose samples stay inside
   the joint limits (if none does: whose start does), the one whose line needs the largest
   joint speed of J⁻¹ (max_i |q̇_i|/q̇_max,i of J⁺ẋ_d, sampled off the singular point) is
   kept: it excites the singular direction most.
3. *The line.* Through fk(q_s) at its middle when both halves are reachable, else ending at
   it (a workspace-boundary singularity); its start configuration is the IK continuation's
   end, inside the limits (validate's check). Length 20–40 % of the robot's reach, duration
   1.5–3 s, tolerances 1 % of the reach and 0.01 rad.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from problems.ik.tracking.instance import PARAMS
from problems.kinematics import PLANAR_POSE, clik_path, fk_jacobian_function
from problems.robots import Robot, load_robot

SEARCH = 128  # seeded configurations of the σ_min search
LOCAL = 2  # local minimisations from the best of them
MARGIN = 0.05  # share of each joint range kept clear of the limits
DIRECTIONS = 4  # seeded random candidate directions besides J's own
SAMPLES = 24  # IK samples per half line
ATTEMPTS = 3  # singular configurations tried before giving up


def _cond(fkj, rows, q: np.ndarray) -> tuple[float, np.ndarray]:
    """(σ_min/σ_max of the task Jacobian at q, its left singular vector of σ_min)."""
    U, s, _ = np.linalg.svd(fkj(q)[1][rows])
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0, U[:, -1]


def _cond_and_gradient(fkj, rows, q: np.ndarray, h: float = 1e-7) -> tuple[float, np.ndarray]:
    """c = σ_min/σ_max and ∂c/∂q, with ∂σ_i/∂q_j = u_iᵀ (∂J/∂q_j) v_i (∂J/∂q_j by forward
    differences of J: n Jacobians, one SVD)."""
    J = fkj(q)[1][rows].copy()
    U, s, Vt = np.linalg.svd(J)
    m = len(s) - 1
    g = np.empty(len(q))
    for j in range(len(q)):
        dq = q.copy()
        dq[j] += h
        dJ = (fkj(dq)[1][rows] - J) / h
        ds_min = U[:, m] @ dJ @ Vt[m]
        ds_max = U[:, 0] @ dJ @ Vt[0]
        g[j] = (ds_min * s[0] - s[m] * ds_max) / s[0] ** 2
    return float(s[m] / s[0]), g


def singular_configuration(r: Robot, rows: list[int], rng: np.random.Generator) -> np.ndarray:
    """q_s inside the limits (the MARGIN box) where the task Jacobian is (nearly) singular."""
    fkj = fk_jacobian_function(r.model)
    span = r.q_max - r.q_min
    lo, hi = r.q_min + MARGIN * span, r.q_max - MARGIN * span
    Q = rng.uniform(lo, hi, size=(SEARCH, r.n))
    c = np.array([_cond(fkj, rows, q)[0] for q in Q])
    best = None
    for q in Q[np.argsort(c)[:LOCAL]]:
        res = minimize(
            lambda x: _cond_and_gradient(fkj, rows, x),
            q,
            jac=True,
            method="L-BFGS-B",
            bounds=list(zip(lo, hi)),
            options={"maxiter": 200},
        )
        if best is None or res.fun < best.fun:
            best = res
    return np.clip(best.x, lo, hi)


def _half(r: Robot, rows, qs, Rs, ps, d, length: float) -> np.ndarray | None:
    """Joint samples from q_s along ps + σ d, σ ∈ [0, length] (fixed orientation Rs), or None
    when IK does not follow it."""
    sig = np.linspace(0.0, length, SAMPLES + 1)
    P = ps + sig[:, None] * d
    R = np.repeat(Rs[None], len(P), axis=0)
    res = clik_path(r.model, tuple(rows), P, R, qs, 1e-10, iters=100, damping=1e-3)
    return res.q if res.failed_at is None else None


def _excitation(r: Robot, rows, Q: np.ndarray, d: np.ndarray) -> float:
    """max over the samples (the singular one excluded) of max_i |q̇_i|/q̇_max,i for
    q̇ = J⁺ẋ_d, ẋ_d the unit-speed line velocity."""
    fkj = fk_jacobian_function(r.model)
    xd = np.zeros(6)
    xd[:3] = d
    xd = xd[rows]
    qdm = np.where(np.isfinite(r.qd_max), r.qd_max, 1.0)
    return max(float(np.max(np.abs(np.linalg.pinv(fkj(q)[1][rows]) @ xd) / qdm)) for q in Q[1:])


def _line(r: Robot, rows, qs, length: float, rng: np.random.Generator):
    """((inside, excitation), start q, direction) of the best candidate line through fk(q_s)
    — one whose IK samples all stay inside the joint limits first, else one whose start does
    (the family does not impose position limits along the path) — or None when IK follows
    no candidate from a start inside the limits."""
    Ts = r.fk(qs)
    ps, Rs = Ts[:3, 3].copy(), Ts[:3, :3].copy()
    u = _cond(fk_jacobian_function(r.model), rows, qs)[1]
    k = 2 if r.planar else 3
    lin = np.zeros(3)
    lin[:k] = u[:k]
    cands = [lin / np.linalg.norm(lin)] if np.linalg.norm(lin) > 0.2 else []
    for _ in range(DIRECTIONS):
        v = rng.standard_normal(3)
        if r.planar:
            v[2] = 0.0
        cands.append(v / np.linalg.norm(v))
    best = None
    for d in cands:
        for dd in (d, -d):  # the start on the −d side (or on the +d side: d flipped)
            back = _half(r, rows, qs, Rs, ps, -dd, length)
            if back is None:
                continue
            ahead = _half(r, rows, qs, Rs, ps, dd, length / 2)
            if ahead is not None:  # through q_s: start at −L/2
                q0, Q = back[SAMPLES // 2], np.vstack([back[: SAMPLES // 2 + 1], ahead])
            else:  # ending at q_s (a boundary singularity)
                q0, Q = back[-1], back
            if not r.within_limits(q0):
                continue
            inside = all(r.within_limits(q) for q in Q)
            score = (inside, _excitation(r, rows, Q, dd))
            if best is None or score > best[0]:
                best = (score, q0, dd)
    return best


def generate(rng: np.random.Generator, robot: str | dict) -> dict:
    """One ``line`` instance through a singular configuration of ``robot`` (module docstring).
    ValueError when the robot has no full task (fewer than 6 joints; planar: 3) or when no
    line through ATTEMPTS singular configurations starts inside the limits."""
    r = load_robot(robot)
    need = 3 if r.planar else 6
    if r.n < need:
        raise ValueError(
            f"{r.n} joints: the tracked line is a {'x, y, φ' if r.planar else '6-D'} pose task "
            f"(at least {need} joints)"
        )
    rows = list(PLANAR_POSE) if r.planar else list(range(6))
    length = float(rng.uniform(0.2, 0.4)) * r.reach
    dt = next(p.default for p in PARAMS if p.name == "dt")
    # an even number of steps: the samples hit fk(q_s) exactly, at the middle or the end
    duration = 2 * round(float(rng.uniform(1.5, 3.0)) / (2 * dt)) * dt
    best = None
    for _ in range(ATTEMPTS):
        best = _line(r, rows, singular_configuration(r, rows, rng), length, rng)
        if best is not None:
            break
    if best is None:
        raise ValueError(
            f"no line through {ATTEMPTS} singular configurations found starts inside the joint "
            "limits (IK along each candidate direction leaves them or does not converge)"
        )
    _, q0, d = best
    p = {prm.name: prm.default for prm in PARAMS}
    p.update(
        robot=robot,
        path="line",
        speed=length / duration,
        duration=duration,
        dt=dt,
        tol_pos=0.01 * r.reach,
        tol_rot=0.01,
        start_q=[float(x) for x in q0],
        direction=[float(x) for x in d],
    )
    return p
