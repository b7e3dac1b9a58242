"""Trajectory primitives of seed chapter 5: the 3-4-5 polynomial (§5.2), the cycloidal motion
(§5.3) and the natural cubic spline through via points (§5.5), plus the time laws that the
min_time family uses to turn a geometric path q(s), s ∈ [0, 1], into a motion q(t).

Conventions
- Normal forms σ(τ), τ = t/T ∈ [0, 1], with σ(0) = 0, σ(1) = 1 and σ' = σ'' = 0 at both ends.
- The spline is the seed's *natural* cubic spline (s''_1 = s''_N = 0, eq. 5.12 plus those two
  end conditions), written out here from eqs 5.7–5.12; each joint is one spline in the common
  parameter s whose knots are the normalised cumulative chord lengths of the joint-space
  waypoints (so two waypoints, or collinear ones, give a straight line linear in s).
  ``scipy.interpolate.CubicSpline(bc_type="natural")`` is the same function (tests check it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# ---------------------------------------------------------------- normal forms (§5.2, §5.3)

#: peak |σ'| and |σ''| of each normal form (seed 5.3–5.6)
PEAKS = {
    "poly345": (15.0 / 8.0, 10.0 * np.sqrt(3.0) / 3.0),
    "cycloidal": (2.0, 2.0 * np.pi),
}


def poly345(tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """σ, σ', σ'' of the 3-4-5 polynomial σ = 6τ⁵ − 15τ⁴ + 10τ³ (seed §5.2)."""
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    s = t**3 * (10.0 + t * (-15.0 + 6.0 * t))
    ds = 30.0 * t**2 * (1.0 - t) ** 2
    dds = 60.0 * t * (1.0 + t * (-3.0 + 2.0 * t))
    return s, ds, dds


def cycloidal(tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """σ, σ', σ'' of the cycloidal motion σ = τ − sin(2πτ)/(2π) (seed §5.3)."""
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    w = 2.0 * np.pi * t
    return t - np.sin(w) / (2.0 * np.pi), 1.0 - np.cos(w), 2.0 * np.pi * np.sin(w)


NORMAL_FORMS = {"poly345": poly345, "cycloidal": cycloidal}

#: σ‴ of each normal form (the seed writes them in §5.2.1 and §5.3: 360τ² − 360τ + 60 and
#: 4π² cos 2πτ) and its peak |σ‴| (60 at τ = 0 and 1; 4π² at τ = 0, ½, 1)
JERKS = {
    "poly345": lambda t: 60.0 * (1.0 + np.clip(t, 0, 1) * (-6.0 + 6.0 * np.clip(t, 0, 1))),
    "cycloidal": lambda t: 4.0 * np.pi**2 * np.cos(2.0 * np.pi * np.clip(t, 0, 1)),
}
JERK_PEAKS = {"poly345": 60.0, "cycloidal": 4.0 * np.pi**2}


def min_duration_straight(
    dq, qd_max=None, qdd_max=None, form: str = "poly345", qddd_max=None
) -> float:
    """Smallest T for a straight joint-space move dq under |q̇| ≤ qd_max, |q̈| ≤ qdd_max
    (seed eqs 5.3–5.4 for the 3-4-5 polynomial, 5.5–5.6 for the cycloidal motion) and
    |q⃛| ≤ qddd_max (q⃛ = dq σ‴/T³, so T ≥ (peak |σ‴| |dq| / q⃛max)^(1/3))."""
    vpk, apk = PEAKS[form]
    dq = np.abs(np.asarray(dq, dtype=float))
    T = 0.0
    if qd_max is not None:
        T = max(T, float(np.max(vpk * dq / np.asarray(qd_max, float))))
    if qdd_max is not None:
        T = max(T, float(np.sqrt(np.max(apk * dq / np.asarray(qdd_max, float)))))
    if qddd_max is not None:
        T = max(T, float(np.cbrt(np.max(JERK_PEAKS[form] * dq / np.asarray(qddd_max, float)))))
    return T


# ---------------------------------------------------------------- natural cubic spline (§5.5)


def natural_spline_second_derivatives(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """s''_k at the supporting points from eq. 5.12 with s''_1 = s''_N = 0 (natural spline).

    ``y`` may be (N,) or (N, d) (one spline per column)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(x)
    ypp = np.zeros_like(y)
    if n < 3:
        return ypp
    dx = np.diff(x)
    dy = np.diff(y, axis=0)
    slope = dy / (dx[:, None] if y.ndim == 2 else dx)
    m = n - 2
    A = np.zeros((m, m))  # eq. 5.13 reduced by the two natural end conditions
    for r in range(m):
        k = r + 1  # supporting point k (0-based), equation for k = 2..N-1 (1-based)
        A[r, r] = 2.0 * (dx[k - 1] + dx[k])
        if r > 0:
            A[r, r - 1] = dx[k - 1]
        if r < m - 1:
            A[r, r + 1] = dx[k]
    rhs = 6.0 * (slope[1:] - slope[:-1])
    ypp[1:-1] = np.linalg.solve(A, rhs)
    return ypp


@dataclass
class NaturalSpline:
    """Joint-space path q(s), s ∈ [0, 1], through ``waypoints`` (seed §5.5, natural)."""

    knots: np.ndarray  # (N,) supporting points x_k, 0 = x_1 < ... < x_N = 1
    A: np.ndarray  # (N-1, d) coefficients of eq. 5.7 per segment
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @classmethod
    def through(cls, waypoints, knots=None) -> NaturalSpline:
        """Spline through ``waypoints`` (N, d); knots default to normalised chord length."""
        Y = np.asarray(waypoints, dtype=float)
        if Y.ndim != 2 or len(Y) < 2:
            raise ValueError("a spline needs at least two waypoints, given as a list of lists")
        if knots is None:
            seg = np.linalg.norm(np.diff(Y, axis=0), axis=1)
            if np.any(seg <= 0):
                raise ValueError("consecutive waypoints must differ")
            knots = np.concatenate([[0.0], np.cumsum(seg)]) / np.sum(seg)
        x = np.asarray(knots, dtype=float)
        ypp = natural_spline_second_derivatives(x, Y)
        dx = np.diff(x)[:, None]
        A = (ypp[1:] - ypp[:-1]) / (6.0 * dx)  # eq. 5.10
        B = 0.5 * ypp[:-1]  # eq. 5.9
        C = np.diff(Y, axis=0) / dx - dx * (ypp[1:] + 2.0 * ypp[:-1]) / 6.0  # eq. 5.11
        D = Y[:-1].copy()  # eq. 5.9
        return cls(x, A, B, C, D)

    @property
    def dof(self) -> int:
        return self.D.shape[1]

    @property
    def waypoints(self) -> np.ndarray:
        return np.vstack([self.D, self(np.array([1.0]))])

    def segment(self, s) -> tuple[np.ndarray, np.ndarray]:
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, 1.0)
        k = np.clip(np.searchsorted(self.knots, s, side="right") - 1, 0, len(self.knots) - 2)
        return k, s - self.knots[k]

    def __call__(self, s, order: int = 0) -> np.ndarray:
        """q(s), q'(s) or q''(s) (or q''' for order 3), shape (len(s), d)."""
        k, h = self.segment(s)
        h = h[:, None]
        A, B, C, D = self.A[k], self.B[k], self.C[k], self.D[k]
        if order == 0:
            return ((A * h + B) * h + C) * h + D
        if order == 1:
            return (3.0 * A * h + 2.0 * B) * h + C
        if order == 2:
            return 6.0 * A * h + 2.0 * B
        if order == 3:
            return 6.0 * A + 0.0 * h
        raise ValueError(f"order must be 0..3, got {order}")

    def casadi(self, s):
        """Symbolic (q, q', q'') at casadi scalar ``s`` (piecewise by if_else over segments)."""
        import casadi as ca

        def piece(order):
            out = None
            for k in range(len(self.knots) - 2, -1, -1):
                h = s - self.knots[k]
                A, B, C, D = (ca.DM(v[k]) for v in (self.A, self.B, self.C, self.D))
                val = [
                    ((A * h + B) * h + C) * h + D,
                    (3 * A * h + 2 * B) * h + C,
                    6 * A * h + 2 * B,
                ][order]
                out = val if out is None else ca.if_else(s < self.knots[k + 1], val, out)
            return out

        return piece(0), piece(1), piece(2)


# ---------------------------------------------------------------- time laws s(t)


class ConstAccelTimeLaw:
    """s(t) with constant path acceleration on each grid interval, from grid velocities ṡ_k
    (the same law as toppra's ParametrizeConstAccel: t_{k+1} − t_k = 2Δs/(ṡ_k + ṡ_{k+1}))."""

    def __init__(self, s_grid, sd_grid) -> None:
        self.s = np.asarray(s_grid, dtype=float)
        self.sd = np.maximum(np.asarray(sd_grid, dtype=float), 0.0)
        ds = np.diff(self.s)
        self.u = 0.5 * (self.sd[1:] ** 2 - self.sd[:-1] ** 2) / ds
        self.t = np.concatenate([[0.0], np.cumsum(2.0 * ds / (self.sd[:-1] + self.sd[1:]))])

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.u) - 1)
        dt = t - self.t[k]
        u = self.u[k]
        sd = self.sd[k] + u * dt
        s = self.s[k] + self.sd[k] * dt + 0.5 * u * dt**2
        return np.minimum(s, self.s[-1]), np.maximum(sd, 0.0), u


class ScaledTimeLaw:
    """s(t) = σ(t/T) for a normal form σ (seed §5.2–§5.3, uniform time scaling)."""

    def __init__(self, form: str, duration: float) -> None:
        self.form = NORMAL_FORMS[form]
        self.T = float(duration)

    @property
    def duration(self) -> float:
        return self.T

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, ds, dds = self.form(np.asarray(t, dtype=float) / self.T)
        return s, ds / self.T, dds / self.T**2


class IntegratorTimeLaw:
    """s(t) from time nodes t_k with states (s_k, ṡ_k) and constant s̈ = u_k on each interval,
    or, given ``sdd_nodes``, states (s_k, ṡ_k, s̈_k) and constant s⃛ = u_k (the collocation
    method's exact integration of its piecewise-constant control, second or third order)."""

    def __init__(self, t_nodes, s_nodes, sd_nodes, u, sdd_nodes=None) -> None:
        self.t = np.asarray(t_nodes, dtype=float)
        self.s = np.asarray(s_nodes, dtype=float)
        self.sd = np.asarray(sd_nodes, dtype=float)
        self.u = np.asarray(u, dtype=float)
        self.sdd = None if sdd_nodes is None else np.asarray(sdd_nodes, dtype=float)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def __call__(self, t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.u) - 1)
        dt = t - self.t[k]
        u = self.u[k]
        if self.sdd is None:
            s = self.s[k] + self.sd[k] * dt + 0.5 * u * dt**2
            return np.clip(s, 0.0, 1.0), self.sd[k] + u * dt, u
        a = self.sdd[k]
        s = self.s[k] + self.sd[k] * dt + 0.5 * a * dt**2 + u * dt**3 / 6.0
        return np.clip(s, 0.0, 1.0), self.sd[k] + a * dt + 0.5 * u * dt**2, a + u * dt


def joint_motion(path, law, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q(t), q̇ = q' ṡ, q̈ = q'' ṡ² + q' s̈ for a path q(s) and a time law s(t)."""
    s, sd, sdd = law(t)
    qs, qss = path(s, 1), path(s, 2)
    return (
        path(s),
        qs * sd[:, None],
        qss * (sd**2)[:, None] + qs * np.broadcast_to(sdd, sd.shape)[:, None],
    )
