"""Method ``rtb_ik_lm`` of the ``ik_targets`` family, a peer: roboticstoolbox-python's C++
``ik_LM`` on an ETS with exactly our kinematics (built from the same pinocchio model), joint
limits on (rejection), the same damping schedule and gain, and the same budget as our methods.

rtb's search checks ``ilimit`` iterates and never checks its last step, while ours checks all
``max_iter + 1``: ``ilimit = max_iter + 1`` gives it exactly our checks.  Its stop test is
``E = ½ eᵀe < tol`` on the combined error; ``tol = ½·min(tol_p, tol_o)²`` is the largest such
test inside the suite's per-component one (so rtb may take one step more than we do; with the
instance's ``stop_test = combined`` both sides run exactly this test).  Two restart variants:

* ``restarts = cpp`` (default, the way rtb's users call it): ONE call per target, ``q0`` = our
  initial guess, ``slimit = restarts + 1`` searches inside C++ from rtb's own random
  configurations.  Its first search is exactly ours; every later search checks
  ``ilimit + 1`` iterates (rtb restarts its counter at 0), one more than ours, so the
  accounting errs in rtb's favour.  The time budget cannot reach inside the call: a target
  reached after it is not a success (evaluate.py: ``reached_late``, a diagnostic), as for
  every method.
* ``restarts = python``: one call per attempt (``slimit = 1``) from our own initial guess and
  restart configurations: the same seeds and the same checks as ours (the parity test's
  variant); ~7 µs of call overhead per attempt.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bench.registry import Choice, Ctx, LogRange, Param
from problems.ik.common import LM_SCHEDULES, rtb_ets
from problems.ik.targets.attempts import run_targets
from problems.ik.targets.instance import IkTargetsOutput

BACKEND = "rtb:ik_LM"
#: rtb's damping gain per schedule when k = 0 (on rtb's own E = ½ eᵀe, m and rad): Chan 0.1
#: as in Haviland & Corke's comparison (rtb's ik_LM signature defaults k = 1.0)
RTB_DEFAULT_K = {"wampler": 1e-3, "chan": 0.1, "sugihara": 1e-3}
RTB_PARAMS = (
    Param(
        "schedule",
        "str",
        "chan",
        "rtb damping method",
        choices=LM_SCHEDULES,
        space=Choice(*LM_SCHEDULES),
    ),
    Param(
        "k",
        "float",
        0.0,
        "rtb's damping gain (0 = chan 0.1, wampler 1e-3, sugihara 1e-3)",
        min=0.0,
        space=LogRange(1e-4, 10.0),
    ),
    Param(
        "restarts",
        "str",
        "cpp",
        "restart loop: rtb's own inside one C++ call (slimit), or one call per attempt from "
        "the suite's restart configurations",
        choices=("cpp", "python"),
        space=Choice("cpp", "python"),
    ),
)


def probe() -> tuple[bool, str, str]:
    """Without importing roboticstoolbox (1 s of imports): its package and C++ extension exist."""
    spec = importlib.util.find_spec("roboticstoolbox")
    if spec is None or not spec.submodule_search_locations:
        return False, "", "roboticstoolbox-python is not installed (the 'peers' extra)"
    pkg = Path(list(spec.submodule_search_locations)[0])
    if not any(pkg.glob("_fknm_c*")):
        return False, "", "roboticstoolbox-python has no compiled C++ extension (_fknm_c)"
    return True, importlib.metadata.version("roboticstoolbox-python"), ""


def rtb_tol(tol_pos: float, tol_rot: float) -> float:
    """rtb's bound on E = ½ eᵀe: the largest combined test that implies both of ours."""
    return 0.5 * min(tol_pos, tol_rot) ** 2


def prepare_rtb_ik_lm(ctx: Ctx) -> Callable[[], IkTargetsOutput]:
    """The ETS (setup); ``solve`` calls ``ets.ik_LM`` once per target (``restarts = cpp``) or
    once per attempt in the shared target loop (``restarts = python``)."""
    inst = ctx.instance
    ets = rtb_ets(inst.robot)
    mp = ctx.method_params
    kw = {
        "ilimit": inst.max_iter + 1,  # rtb never checks its last step: max_iter + 1 checks
        "tol": rtb_tol(inst.tol_pos, inst.tol_rot),
        "mask": np.array([1.0, 1, 0, 0, 0, 1]) if inst.planar else np.ones(6),
        "joint_limits": True,
        "k": mp["k"] if mp["k"] > 0 else RTB_DEFAULT_K[mp["schedule"]],
        "method": mp["schedule"],
    }
    ik = ets.ik_LM
    max_it = inst.max_iter
    if mp["restarts"] == "python":

        def attempt(Td, q_start, deadline_ns=0):  # one C++ search cannot be stopped
            sol = ik(Td, q0=q_start, slimit=1, **kw)
            # rtb counts steps + 1 (its first check is iteration 1) and, when a search fails,
            # the unchecked step after its last check: ours counts checked steps
            return np.asarray(sol.q, float), bool(sol.success), min(sol.iterations - 1, max_it)

        return lambda: run_targets(inst, attempt)

    R = inst.q_restart.shape[1]
    kw["slimit"] = R + 1
    N, n = inst.n_targets, inst.robot.n

    def solve():
        q_out = np.full((N, n), np.nan)
        t_out = np.zeros(N)
        it_out = np.zeros(N, dtype=int)
        rs_out = np.zeros(N, dtype=int)
        ok_out = np.zeros(N, dtype=bool)
        clock = time.perf_counter_ns
        for i in range(N):
            t0 = clock()
            sol = ik(inst.targets[i], q0=inst.q0[i], **kw)
            t_out[i] = (clock() - t0) * 1e-9
            ok = bool(sol.success)
            # on failure rtb returns the next (never run) search's random start: not an answer
            if ok:
                q_out[i] = sol.q
            ok_out[i], it_out[i], rs_out[i] = ok, int(sol.iterations) - 1, int(sol.searches) - 1
        return IkTargetsOutput(q_out, t_out, it_out, rs_out, ok_out)

    return solve
