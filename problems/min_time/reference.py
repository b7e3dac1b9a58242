"""Closed-form time-optimal durations of straight joint-space paths, the independent
references of the min_time family.

On a straight joint-space line q = q_0 + u σ (‖u‖ = 1) the joint quantities are q̇ = u σ̇,
q̈ = u σ̈, q⃛ = u σ⃛ (no curvature term), so per-joint box limits are the 1-D limits
v = min_j v_j/|u_j|, a = min_j a_j/|u_j|, j = min_j J_j/|u_j| on σ, and the path-constrained
problem is the 1-D time-optimal rest-to-rest motion over the distance d:

- velocity and acceleration: the bang-bang / trapezoid profile, T = 2√(d/a) if d ≤ v²/a,
  else d/v + v/a;
- with jerk: the jerk-limited "s-curve" (7 phases at most; the textbook profile that ruckig
  computes for one degree of freedom): the acceleration phase to a peak velocity v_p lasts
  t_a = v_p/a + a/j when the acceleration limit is reached (v_p ≥ a²/j), else 2√(v_p/j), and
  covers v_p t_a/2; T = t_a(v) + d/v with a cruise when v t_a(v) ≤ d, else 2 t_a(v_p) with
  v_p t_a(v_p) = d (solved in closed form for each branch).

A line traversed back and forth (collinear waypoints with reversals, toppra's
``small_joint_2``) stops at every reversal, so under velocity and acceleration limits the
optimum is the sum of the legs' rest-to-rest times (at a reversal σ̇ = 0 is the only state a
second-order problem carries). With a jerk limit the legs are coupled through σ̈ and no closed
form is given.
"""

from __future__ import annotations

import math

import numpy as np

from problems.min_time.trajectory import NaturalSpline

INF = math.inf


def _accel_phase(vp: float, a: float, j: float) -> float:
    """Duration of the fastest rest-to-v_p acceleration phase under |σ̈| ≤ a, |σ⃛| ≤ j."""
    if math.isinf(j):
        return vp / a
    if math.isinf(a) or vp < a * a / j:
        return 2.0 * math.sqrt(vp / j)
    return vp / a + a / j


def rest_to_rest_time(d: float, v: float = INF, a: float = INF, j: float = INF) -> float:
    """Time-optimal rest-to-rest duration (s) over distance ``d`` under |σ̇| ≤ v, |σ̈| ≤ a,
    |σ⃛| ≤ j (any of them inf for no limit; at least one finite), zero velocity and
    acceleration at both ends."""
    d = abs(float(d))
    if d == 0.0:
        return 0.0
    if math.isinf(a) and math.isinf(j):
        return d / v
    if math.isfinite(v) and v * _accel_phase(v, a, j) <= d:
        return _accel_phase(v, a, j) + d / v
    # no cruise: the peak velocity v_p with v_p t_a(v_p) = d
    if math.isinf(j):
        return 2.0 * math.sqrt(d / a)
    if math.isfinite(a) and d >= 2.0 * a**3 / j**2:  # the acceleration limit is reached
        vp = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * d / a))
    else:
        vp = (0.5 * d * math.sqrt(j)) ** (2.0 / 3.0)
    return 2.0 * _accel_phase(vp, a, j)


def _line_limit(u: np.ndarray, lim) -> float:
    if lim is None:
        return INF
    lim = np.asarray(lim, float)
    moving = np.abs(u) > 0
    return float(np.min(lim[moving] / np.abs(u[moving])))


def line_legs(W: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray] | None:
    """(u, leg lengths) if the natural spline through waypoints ``W`` lies on one straight
    line (every waypoint on the line through W_0 along u, within ``tol`` of the path's
    extent), the legs split at the reversals of the motion along it; None otherwise."""
    W = np.asarray(W, float)
    R = W - W[0]
    k = int(np.argmax(np.linalg.norm(R, axis=1)))
    ext = float(np.linalg.norm(R[k]))
    if ext == 0.0:
        return None
    u = R[k] / ext
    sig = R @ u
    if np.max(np.linalg.norm(R - np.outer(sig, u), axis=1)) > tol * ext:
        return None
    sp = NaturalSpline.through(W)  # the path's own knots
    ss = NaturalSpline.through(sig[:, None], sp.knots)
    # roots of σ'(s) on each segment (a quadratic), kept where σ' changes sign
    turns = []
    for i in range(len(sp.knots) - 1):
        A, B, C = 3.0 * ss.A[i, 0], 2.0 * ss.B[i, 0], ss.C[i, 0]
        hmax = sp.knots[i + 1] - sp.knots[i]
        roots = np.roots([A, B, C]) if abs(A) > 0 else (np.array([-C / B]) if B != 0 else [])
        for r in np.atleast_1d(roots):
            x = sp.knots[i] + float(np.real(r))
            if (
                abs(np.imag(r)) > 0
                or not (-1e-12 <= np.real(r) <= hmax + 1e-12)
                or not (0.0 < x < 1.0)
                or any(abs(x - y) < 1e-9 for y in turns)
            ):
                continue
            e = 1e-9 * max(hmax, 1e-12)
            d0, d1 = ss(np.array([x - e]), 1)[0, 0], ss(np.array([x + e]), 1)[0, 0]
            if d0 * d1 < 0:
                turns.append(x)
    pts = np.concatenate([[0.0], np.sort(turns), [1.0]])
    vals = ss(pts)[:, 0]
    legs = np.abs(np.diff(vals))
    return u, legs[legs > 0]


def known_optimum(W, qd_max=None, qdd_max=None, qddd_max=None) -> tuple[float, str]:
    """(T, source) of the closed-form optimum for a path through waypoints ``W`` under
    per-joint box limits without torque, or (nan, "") when none applies (a curved path, or a
    jerk limit on a line with reversals)."""
    legs = line_legs(W)
    if legs is None:
        return math.nan, ""
    u, d = legs
    v, a, j = (_line_limit(u, x) for x in (qd_max, qdd_max, qddd_max))
    if math.isinf(v) and math.isinf(a) and math.isinf(j):
        return math.nan, ""
    if math.isfinite(j) and len(d) > 1:
        return math.nan, ""
    kind = "jerk-limited s-curve" if math.isfinite(j) else "bang-bang / trapezoid"
    T = float(sum(rest_to_rest_time(x, v, a, j) for x in d))
    what = "straight line" if len(d) == 1 else f"straight line, {len(d)} legs (reversals)"
    return T, f"closed form: {what}, 1-D {kind} on the reduced limits"


def ruckig_line(dq, qd_max=None, qdd_max=None, qddd_max=None, proportional: bool = True):
    """(duration, max deviation from the straight line relative to ‖dq‖) of ruckig's
    time-optimal rest-to-rest trajectory from 0 to ``dq`` with phase synchronisation.

    With ``proportional`` the per-joint limits are the line's reduced limits times |u_j|
    (the exact 1-D reduction: every joint's limits proportional to its share of the
    motion), for which ruckig's phase-synchronised result is the straight line; with the
    raw per-joint limits ruckig falls back to time synchronisation whenever the slowest
    joint's profile, scaled to the others, would break one of their limits, and the
    trajectory leaves the line.  ruckig needs finite velocity, acceleration and jerk limits
    (an absent one is given as 1e12)."""
    from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

    dq = np.asarray(dq, float)
    n = dq.size
    d = float(np.linalg.norm(dq))
    u = dq / d
    big = 1e12
    lims = []
    for lim in (qd_max, qdd_max, qddd_max):
        if lim is None:
            lims.append(np.full(n, big))
        elif proportional:
            lims.append(np.maximum(_line_limit(u, lim) * np.abs(u), 1e-300))
        else:
            lims.append(np.asarray(lim, float) * np.ones(n))
    inp = InputParameter(n)
    inp.current_position, inp.target_position = [0.0] * n, dq.tolist()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (x.tolist() for x in lims)
    inp.synchronization = Synchronization.Phase
    traj = Trajectory(n)
    res = Ruckig(n).calculate(inp, traj)
    if res not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig failed: {res}")
    ts = np.linspace(0.0, traj.duration, 400)
    P = np.array([traj.at_time(t)[0] for t in ts])
    dev = float(np.max(np.abs(P - np.outer(P @ u, u)))) / d
    return float(traj.duration), dev
