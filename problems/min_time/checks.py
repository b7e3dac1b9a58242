"""The suite's re-sampled checks of a ``min_time`` trajectory, independent of the method that
made it: q(t) sampled on a uniform grid of step h ≤ ``sample_step(T)`` (1 ms, or T/1000 for
motions shorter than 1 s so that a tiny motion is judged on 1000 samples too), and only q —
every method's q̇, q̈ and jerk are the suite's finite differences of those samples
(:func:`differentiate`), never the derivatives a method reports of itself; τ recomputed from
them with the numeric RNEA (pinocchio); every limit judged as a relative excess; the distance
from the path and the end points.

The differences are central, on the motion held at rest before 0 and after T (a rest-to-rest
motion: the robot stands still there), so each is a weighted mean of the true derivative over
its stencil — ``(q(t+h) − q(t−h))/2h`` the mean of q̇ over [t − h, t + h], the second
difference the mean of q̈ under the hat kernel (h − |u|)/h² on the same interval, the third
(at the midpoints) the mean of the jerk under the quadratic B-spline over 3h — for any motion
that is C¹ with piecewise continuous q̈ (C² for the jerk), which every method returns. Hence
the error bound: a difference never exceeds the largest |derivative| over its stencil (a
trajectory within its limits is never flagged), and it is within h²/6·max|q⃛| (q̇),
h²/12·max|q⁗| (q̈), h²/8·max|q⁽⁵⁾| (jerk) of the derivative where the motion is that smooth;
a motion that does not start or stop at rest shows an acceleration of order q̇(0)/h. The
samples' rounding and the stencils' own arithmetic, δ = ``ROUND_ULPS`` units in the last
place of max|q| per sample, add at most δ/h, 4δ/h², 8δ/h³: that bound is subtracted before a
limit is judged (it matters only for motions whose extent is ~1e-6 of |q|), so rounding never
flags a trajectory either.

Duck-typed on the instance (problems/min_time/instance.py's ``MinTimeInstance``: ``path``,
``dense_s``, ``dense_q``, the limits, ``inv_dyn``), so the instance's build can verify its own
reference trajectory.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

VIOLATION_TOL = {"default": 1e-3, "low_accuracy": 1e-2, "high_accuracy": 1e-4}
#: largest joint-space distance (rad) from the path, and end-point error, that count as "on it"
#: (relative to the path's extent when that is below 1 rad: :func:`path_tolerance`)
PATH_TOL = 1e-6
SAMPLE_DT = 1e-3  # re-sampling step of the output trajectory (s), motions of at least 1 s
MIN_SAMPLES = 1000  # shorter motions: T / MIN_SAMPLES


def sample_step(T: float) -> float:
    """The re-sampling step (s) of a motion of duration ``T``: 1 ms, or T/1000 below 1 s."""
    return min(SAMPLE_DT, T / MIN_SAMPLES) if T > 0 else SAMPLE_DT


def sample_times(T: float) -> np.ndarray:
    """The uniform grid 0, h, 2h, …, T with h = T/⌈T/sample_step(T)⌉ ≤ sample_step(T)."""
    if not (math.isfinite(T) and T > 0):
        return np.zeros(1)
    steps = max(1, math.ceil(T / sample_step(T) - 1e-9))
    return np.linspace(0.0, T, steps + 1)


#: the rounding allowance of one sample in a difference, in units in the last place of
#: max|q|: the returned q exact to 2 ulps and the stencil's own arithmetic (3 roundings of
#: partial sums up to the same size) within 5, so 8 bounds both
ROUND_ULPS = 8


@dataclass
class Derivatives:
    """The suite's q̇, q̈ at the grid points, the jerk at the midpoints (the motion at rest
    outside [0, T]), and the bound of each that the samples' rounding can account for."""

    qd: np.ndarray  # (K, n)
    qdd: np.ndarray  # (K, n)
    jerk: np.ndarray  # (K + 1, n): at t_{-1/2}, t_{1/2}, ..., t_{K-1/2}
    rounding: tuple[float, float, float]  # δ/h, 4δ/h², 8δ/h³


def differentiate(q: np.ndarray, h: float) -> Derivatives:
    """Central differences of the samples q (K, n) on a grid of step h, the motion held at
    rest two steps before the first sample and after the last (module docstring: each is a
    weighted mean of the derivative over its stencil; error bounds)."""
    q = np.asarray(q, float)
    Q = np.concatenate([q[:1], q[:1], q, q[-1:], q[-1:]])  # Q[j + 2] = q[j]
    qd = (Q[3:-1] - Q[1:-3]) / (2.0 * h)
    qdd = (Q[3:-1] - 2.0 * Q[2:-2] + Q[1:-3]) / (h * h)
    jerk = (Q[3:] - 3.0 * Q[2:-1] + 3.0 * Q[1:-2] - Q[:-3]) / (h * h * h)
    qmax = float(np.max(np.abs(q))) if q.size else 0.0
    delta = ROUND_ULPS * float(np.spacing(qmax)) if qmax > 0 else 0.0
    return Derivatives(qd, qdd, jerk, (delta / h, 4 * delta / h**2, 8 * delta / h**3))


def project_on_path(inst, q: np.ndarray) -> np.ndarray:
    """Joint-space distance (inf-norm over joints after a Gauss–Newton projection on s) of each
    sample q from the path: the nearest of the instance's dense path samples (a k-d tree,
    scipy, built once per instance), then four Gauss–Newton steps on s."""
    from scipy.spatial import cKDTree

    tree = inst.__dict__.get("_dense_tree")
    if tree is None:
        tree = inst.__dict__["_dense_tree"] = cKDTree(inst.dense_q)
    _, idx = tree.query(q)
    s = inst.dense_s[idx]
    for _ in range(4):
        r = inst.path(s) - q
        t = inst.path(s, 1)
        s = np.clip(s - (r * t).sum(1) / np.maximum((t * t).sum(1), 1e-300), 0.0, 1.0)
    return np.max(np.abs(inst.path(s) - q), axis=1)


def _excess(x: np.ndarray, lim: np.ndarray | None, rounding: float = 0.0) -> float:
    """The largest relative excess max(|x| − rounding, 0)/lim − 1 over the samples (≥ 0)."""
    if lim is None or not len(x):
        return 0.0
    return max(0.0, float(np.max(np.maximum(np.abs(x) - rounding, 0.0) / lim)) - 1.0)


def path_tolerance(inst) -> float:
    """PATH_TOL (rad), relative to the path's extent when that is below 1 rad (a path
    scaled by 1e-6 is judged at the same relative accuracy)."""
    ext = float(np.max(np.abs(inst.dense_q - inst.dense_q[0])))
    return PATH_TOL * min(1.0, ext) if ext > 0 else PATH_TOL


LIMIT_KEYS = ("vel_violation", "acc_violation", "jerk_violation", "torque_violation")


@dataclass
class TrajectoryCheck:
    """The suite's re-sampled checks of one trajectory (evaluate's metrics and what failed at
    the tolerance it was made with; :meth:`fails_at` judges the same measures at another)."""

    metrics: dict
    fails: list
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray | None
    path_tol: float = PATH_TOL

    def fails_at(self, tol: float) -> list[str]:
        """What fails with every limit judged at relative excess ``tol`` (path checks as
        made)."""
        m = self.metrics
        out = [f"{k} {m[k]:.3g} > {tol:g}" for k in LIMIT_KEYS if m[k] > tol]
        return out + [f for f in self.fails if not f.startswith(LIMIT_KEYS)]


def check_trajectory(
    inst, T: float, sample: Callable, tol: float = VIOLATION_TOL["default"]
) -> TrajectoryCheck:
    """Re-sample q(t) on :func:`sample_times` — q only: ``sample(t)[0]`` — differentiate it
    (:func:`differentiate`), recompute τ by the numeric RNEA from the suite's q̇, q̈, and judge
    every limit (relative excess ≤ tol, the rounding bound subtracted), the distance from the
    path and the end points."""
    t = sample_times(T)
    q = np.asarray(sample(t)[0], float).reshape(len(t), -1)
    h = float(t[1] - t[0]) if len(t) > 1 else 1.0
    d = differentiate(q, h)
    qd, qdd, jerk = d.qd, d.qdd, d.jerk
    tau = None
    if inst.tau_max is not None:
        tau = np.array([inst.inv_dyn(a, b, c) for a, b, c in zip(q, qd, qdd)])
    dev = float(np.max(project_on_path(inst, q)))
    q0, q1 = inst.path(np.array([0.0, 1.0]))
    end = float(max(np.max(np.abs(q[0] - q0)), np.max(np.abs(q[-1] - q1))))
    r1, r2, r3 = d.rounding
    metrics = dict(
        duration_s=T,
        vel_violation=_excess(qd, inst.qd_max, r1),
        acc_violation=_excess(qdd, inst.qdd_max, r2),
        jerk_violation=_excess(jerk, inst.qddd_max, r3),
        torque_violation=_excess(tau, inst.tau_max) if tau is not None else 0.0,
        path_deviation=dev,
        endpoint_error=end,
        jerk_peak=float(np.max(np.abs(jerk))) if len(jerk) else 0.0,
    )
    fails = [f"{k} {metrics[k]:.3g} > {tol:g}" for k in LIMIT_KEYS if metrics[k] > tol]
    ptol = path_tolerance(inst)
    fails += [
        f"{k} {metrics[k]:.3g} rad > {ptol:g}"
        for k in ("path_deviation", "endpoint_error")
        if metrics[k] > ptol
    ]
    if not (math.isfinite(T) and T > 0):
        fails.append(f"duration {T}")
    return TrajectoryCheck(metrics, fails, t, q, qd, tau, ptol)
