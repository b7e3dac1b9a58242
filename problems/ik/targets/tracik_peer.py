"""Method ``tracik`` of the ``ik_targets`` family, a peer: TRAC-IK (Beeson & Ames 2015) through
``pytracik`` (bindings of its C++), called the way its users call it: one solver per robot
(``TRAC_IK(base, tip, urdf, timeout, eps, solve_type)``, setup), then one ``ik`` call per target
from our initial guess, its own random restarts inside the call until the timeout.

* Chain: the robot's own URDF file wherever its model was read from one (``Robot.urdf``: the
  catalog's Panda and UR5, every robot named by example-robot-data name, a user's URDF), from
  the same base link to the same tool link the suite uses (Panda: ``panda_link0 →
  panda_hand_tcp``; UR5: ``base_link → tool0``); the joints off that chain (a gripper's, a
  head's) are not in TRAC-IK's chain, as they are held still in the suite's. Otherwise (DH
  robots, plugin robots) a URDF written from the robot's model (urdf_export.py). Prepare checks
  TRAC-IK's FK against ours on 100 random q to 1e-9 and refuses the robot otherwise.
* The bindings' URDF parser reads Panda's ``<safety_controller>`` as zero limits and stores
  all limits as float: the model's limits are set again, as doubles (``set_joint_limits``).
* Budget: ``timeout`` = the instance's ``time_budget`` (wall clock, TRAC-IK's own check) for
  ``Speed``; for ``Distance`` and ``Manip1``, which always search until the timeout, 0.9 of it
  (``timeout_share``), as their users set a deadline: the answer must come within the budget.
* Stop test: TRAC-IK stops when every component of the twist error (target frame) is below
  ``eps``, so ``eps = min(tol_p, tol_o)/√3`` (the default, ``eps = 0``) makes its success
  imply the suite's per-norm test; the suite's FK decides success anyway.
* Timed region: the ``pytracik.ik`` call (it starts two threads, KDL Newton and NLopt
  SLSQP, per call) and the 2π wrap of revolute joints into the limits that every suite
  method gets (the bindings return some joints one turn outside: at a limit + 2π); the
  target's quaternion (x, y, z, w) is computed in prepare.
* Not reproducible run to run (C ``rand()``, unseeded, restarts inside); iterations and
  restarts are not reported by the library (NaN in the table).
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from bench.registry import Choice, Ctx, LogRange, Param, Range
from problems.ik.common import wrap_into_limits
from problems.ik.targets.instance import IkTargetsOutput
from problems.ik.targets.urdf_export import BASE, TIP, chain_urdf
from problems.robots import Robot

BACKEND = "trac_ik:pytracik"
SOLVE_TYPES = ("Speed", "Distance", "Manip1")
TRACIK_PARAMS = (
    Param(
        "solve_type",
        "str",
        "Speed",
        "TRAC-IK solve type: Speed returns the first solution; Distance (closest to the "
        "seed) and Manip1 (most manipulable) use the whole timeout",
        choices=SOLVE_TYPES,
        space=Choice(*SOLVE_TYPES),
    ),
    Param(
        "eps",
        "float",
        0.0,
        "TRAC-IK's per-component twist tolerance (0: min(tolerance)/√3, so that its success "
        "implies the suite's)",
        min=0.0,
        space=LogRange(1e-9, 1e-5),
    ),
    Param(
        "timeout_share",
        "float",
        None,
        "TRAC-IK's timeout as a share of the time budget (default: 1 for Speed, which "
        "returns at its first solution; 0.9 for Distance and Manip1, which search until the "
        "timeout and then join their two threads, so that their answer comes within the "
        "budget the suite judges)",
        min=0.05,
        max=1.0,
        space=Range(0.5, 1.0),
    ),
)
FK_TOL = 1e-9
#: the default timeout share of the solve types that use the whole timeout
WHOLE_TIMEOUT_SHARE = 0.9


@dataclass(frozen=True)
class TracikChain:
    """The URDF text TRAC-IK reads, its base and tip links, and where it comes from."""

    urdf: str
    base: str
    tip: str
    origin: str


def probe() -> tuple[bool, str, str]:
    if importlib.util.find_spec("pytracik") is None:
        return False, "", "pytracik is not installed (the 'peers' extra)"
    return True, importlib.metadata.version("pytracik"), ""


def tracik_chain(robot: Robot) -> TracikChain:
    """The robot's own URDF where its model was read from one (``robot.urdf``: the file, the
    base and tool links the suite uses), else a URDF written from its model (module doc)."""
    src = robot.urdf
    if src is not None:
        with open(src.path) as f:
            return TracikChain(f.read(), src.base, src.tool, f"URDF {src.path}")
    return TracikChain(chain_urdf(robot), BASE, TIP, "URDF written from the robot's model")


@contextlib.contextmanager
def _quiet_stdout():
    """KDL's parser prints a line per construction on C stdout (Panda's root inertia)."""
    fd = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(fd, 1)
        os.close(fd)


def make_solver(robot: Robot, timeout_s: float, eps: float, solve_type: str = "Speed"):
    """A TRAC-IK solver of ``robot``'s chain with the model's limits (as doubles), its FK
    checked against ours (ValueError when they differ by more than 1e-9)."""
    import pytracik

    ch = tracik_chain(robot)
    with _quiet_stdout():
        s = pytracik.TRAC_IK(
            ch.base, ch.tip, ch.urdf, float(timeout_s), float(eps), getattr(pytracik, solve_type)
        )
    if pytracik.get_num_joints(s) != robot.n:
        raise ValueError(
            f"TRAC-IK cannot run {robot.name}: its chain {ch.base} → {ch.tip} has "
            f"{pytracik.get_num_joints(s)} joints, the robot {robot.n}"
        )
    pytracik.set_joint_limits(s, robot.q_min.tolist(), robot.q_max.tolist())
    rng = np.random.default_rng(0)
    worst = max(
        float(np.abs(np.asarray(pytracik.fk(s, q)) - robot.fk(q)).max())
        for q in (robot.random_q(rng) for _ in range(100))
    )
    if not worst <= FK_TOL:
        raise ValueError(
            f"TRAC-IK cannot run {robot.name}: FK of {ch.origin} ({ch.base} → {ch.tip}) "
            f"differs from the suite's by {worst:.2e} > {FK_TOL:g}"
        )
    return s


def prepare_tracik(ctx: Ctx) -> Callable[[], IkTargetsOutput]:
    """Solver and target quaternions (setup); ``solve``: one ``pytracik.ik`` per target."""
    import pytracik

    inst = ctx.instance
    r = inst.robot
    if inst.planar:
        raise ValueError(f"TRAC-IK cannot run {r.name}: planar (x, y, φ) tasks need a 6-D pose")
    mp = ctx.method_params
    eps = mp["eps"] or min(inst.tol_pos, inst.tol_rot) / math.sqrt(3.0)
    share = mp["timeout_share"]
    if share is None:
        share = 1.0 if mp["solve_type"] == "Speed" else WHOLE_TIMEOUT_SHARE
    timeout = share * inst.time_budget
    s = make_solver(r, timeout, eps, mp["solve_type"])
    N, n = inst.n_targets, r.n
    poses = [
        (*T[:3, 3].tolist(), *pin.Quaternion(T[:3, :3]).coeffs().tolist()) for T in inst.targets
    ]  # x, y, z, qx, qy, qz, qw
    q0 = [np.ascontiguousarray(q, float) for q in inst.q0]
    ik = pytracik.ik
    qmin, qmax, rev = r.q_min, r.q_max, inst.revolute

    def solve():
        q_out = np.full((N, n), np.nan)
        t_out = np.zeros(N)
        ok_out = np.zeros(N, dtype=bool)
        clock = time.perf_counter_ns
        for i in range(N):
            x, y, z, qx, qy, qz, qw = poses[i]
            t0 = clock()
            res = ik(s, q0[i], x, y, z, qx, qy, qz, qw)
            if res[0] > 0:  # number of solutions found; −3: none (then q is garbage)
                ok_out[i] = True
                q_out[i] = wrap_into_limits(res[1:], qmin, qmax, rev)
            t_out[i] = (clock() - t0) * 1e-9
        zeros = np.zeros(N, dtype=int)
        out = IkTargetsOutput(q_out, t_out, zeros, zeros.copy(), ok_out)
        out.counts_known = False
        out.solver_status = f"eps {eps:.4g}, timeout {timeout:g} s"
        return out

    return solve
