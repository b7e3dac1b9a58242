"""The suite's re-sampled checks of a ``min_time`` trajectory, independent of the method that
made it: q(t) sampled every ``sample_step(T)`` (1 ms, or T/1000 for motions shorter than 1 s
so that a tiny motion is judged on 1000 samples too), τ recomputed with the numeric RNEA
(pinocchio), the jerk as forward differences of the re-sampled q̈ (the mean jerk of each
step: it never exceeds the peak jerk, so a feasible trajectory is never flagged), every limit
judged as a relative excess, the distance from the path and the end points.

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
    """0, dt, 2 dt, …, T (the end always included)."""
    dt = sample_step(T)
    t = np.arange(0.0, T, dt)
    return np.append(t, T) if len(t) == 0 or t[-1] < T - 1e-12 * max(T, 1e-300) else t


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


def _excess(x: np.ndarray, lim: np.ndarray | None) -> float:
    if lim is None or not len(x):
        return 0.0
    return max(0.0, float(np.max(np.abs(x / lim))) - 1.0)


def path_tolerance(inst) -> float:
    """PATH_TOL (rad), relative to the path's extent when that is below 1 rad (a path
    scaled by 1e-6 is judged at the same relative accuracy)."""
    ext = float(np.max(np.abs(inst.dense_q - inst.dense_q[0])))
    return PATH_TOL * min(1.0, ext) if ext > 0 else PATH_TOL


@dataclass
class TrajectoryCheck:
    """The suite's re-sampled checks of one trajectory (evaluate's metrics and what failed)."""

    metrics: dict
    fails: list
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray | None


def check_trajectory(
    inst, T: float, sample: Callable, tol: float = VIOLATION_TOL["default"]
) -> TrajectoryCheck:
    """Re-sample q(t) (:func:`sample_times`), recompute τ by the numeric RNEA and the jerk by
    forward differences of the re-sampled q̈, and judge every limit (relative excess ≤ tol),
    the distance from the path and the end points."""
    t = sample_times(T)
    q, qd, qdd = (np.asarray(a, float) for a in sample(t))
    dt = np.diff(t)
    jm = dt > 1e-9 * max(T, 1e-300)
    jerk = np.diff(qdd, axis=0)[jm] / dt[jm, None] if len(t) > 1 else np.zeros((0, inst.n))
    tau = None
    if inst.tau_max is not None:
        tau = np.array([inst.inv_dyn(a, b, c) for a, b, c in zip(q, qd, qdd)])
    dev = float(np.max(project_on_path(inst, q)))
    q0, q1 = inst.path(np.array([0.0, 1.0]))
    end = float(max(np.max(np.abs(q[0] - q0)), np.max(np.abs(q[-1] - q1))))
    metrics = dict(
        duration_s=T,
        vel_violation=_excess(qd, inst.qd_max),
        acc_violation=_excess(qdd, inst.qdd_max),
        jerk_violation=_excess(jerk, inst.qddd_max),
        torque_violation=_excess(tau, inst.tau_max) if tau is not None else 0.0,
        path_deviation=dev,
        endpoint_error=end,
        jerk_peak=float(np.max(np.abs(jerk))) if len(jerk) else 0.0,
    )
    fails = [
        f"{k} {metrics[k]:.3g} > {tol:g}"
        for k in ("vel_violation", "acc_violation", "jerk_violation", "torque_violation")
        if metrics[k] > tol
    ]
    ptol = path_tolerance(inst)
    fails += [
        f"{k} {metrics[k]:.3g} rad > {ptol:g}"
        for k in ("path_deviation", "endpoint_error")
        if metrics[k] > ptol
    ]
    if not (math.isfinite(T) and T > 0):
        fails.append(f"duration {T}")
    return TrajectoryCheck(metrics, fails, t, q, qd, tau)
