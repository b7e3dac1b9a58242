"""Peer method ``ruckig`` of the ``min_time`` family: ruckig 0.19.4 (time-optimal jerk-limited
rest-to-rest profiles, phase synchronisation; in the ``peers`` extra) on straight joint-space
lines without a torque limit — the instances where the path-constrained problem reduces
exactly to one dimension (problems/min_time/reference.py).

ruckig is given the line's reduced limits: on q = q_0 + u σ every joint moves in proportion,
so the path problem has the 1-D limits V = min_j v_j/|u_j|, A = min_j a_j/|u_j|,
J = min_j J_j/|u_j| on σ, and each moving joint gets V|u_j|, A|u_j|, J|u_j| (its share of the
motion). With ``Synchronization.Phase`` ruckig then returns the straight line and the 1-D
optimum. With the raw per-joint limits ruckig's phase synchronisation silently falls back to
time synchronisation whenever the slowest joint's profile scaled to the others breaks one of
their limits, and the trajectory leaves the line (shorter, and no answer to the path problem):
the suite's path check would reject it. Joints that do not move are left out of the call;
an absent limit is given as 1e12 (ruckig needs finite limits).

Timed region: ``Ruckig.calculate`` (the InputParameter is filled in setup). Sampling the
trajectory (``Trajectory.at_time``) happens in the suite's evaluation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.registry import Ctx
from problems.min_time.instance import MinTimeInstance, MinTimeOutput

PINNED = "0.19.4"
BIG = 1e12  # stands for an absent limit


def probe() -> tuple[bool, str, str]:
    """(available, version, reason) of the ``ruckig`` backend (not imported)."""
    import importlib.util
    from importlib.metadata import version

    if importlib.util.find_spec("ruckig") is None:
        return False, "", "ruckig is not installed (pip install -e '.[peers]')"
    return True, f"ruckig {version('ruckig')}", ""


def reduced_limits(u: np.ndarray, lim) -> float:
    """min_j lim_j / |u_j| over the moving joints (inf without a limit)."""
    if lim is None:
        return np.inf
    lim = np.asarray(lim, float)
    m = np.abs(u) > 0
    return float(np.min(lim[m] / np.abs(u[m])))


def prepare_ruckig(ctx: Ctx) -> Callable[[], MinTimeOutput]:
    inst: MinTimeInstance = ctx.instance
    if not inst.straight or inst.tau_max is not None:
        why = "not a straight joint-space line" if not inst.straight else "a torque limit applies"
        msg = (
            f"ruckig runs on straight joint-space lines without a torque limit only ({why}): "
            "the path problem is exactly 1-D there and nowhere else"
        )
        return lambda: MinTimeOutput("skipped", "", msg)
    from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

    q0, q1 = inst.waypoints[0], inst.waypoints[-1]
    dq = q1 - q0
    d = float(np.linalg.norm(dq))
    u = dq / d
    mov = np.flatnonzero(np.abs(u) > 0)
    n = mov.size
    inp = InputParameter(n)
    inp.current_position = q0[mov].tolist()
    inp.target_position = q1[mov].tolist()
    inp.current_velocity = inp.current_acceleration = [0.0] * n
    inp.target_velocity = inp.target_acceleration = [0.0] * n
    lims = []
    for lim in (inst.qd_max, inst.qdd_max, inst.qddd_max):
        r = reduced_limits(u, lim)
        lims.append((np.full(n, BIG) if not np.isfinite(r) else r * np.abs(u[mov])).tolist())
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = lims
    inp.synchronization = Synchronization.Phase
    otg = Ruckig(n)

    def solve():
        traj = Trajectory(n)
        res = otg.calculate(inp, traj)
        if res not in (Result.Working, Result.Finished):
            return MinTimeOutput("failed", str(res), f"ruckig: {res}")
        T = float(traj.duration)

        def sample(t):
            t = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, T)
            P = np.empty((t.size, 3, n))
            for i, ti in enumerate(t):
                P[i] = traj.at_time(float(ti))
            out = []
            for k, base in enumerate((q0, np.zeros_like(q0), np.zeros_like(q0))):
                x = np.tile(base, (t.size, 1))
                x[:, mov] = P[:, k]
                out.append(x)
            return tuple(out)

        ts = np.linspace(0.0, T, 401)
        q, qd, _ = sample(ts)
        phase = np.column_stack([(q - q0) @ u / d, qd @ u / d])
        return MinTimeOutput("ok", str(res).split(".")[-1], "", T, sample, phase)

    return solve
