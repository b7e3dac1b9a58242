"""What the tests share: the CLI in a subprocess with the test fixtures switched on (the
testqp family and the fault-injecting ``test:*`` backends), the deterministic columns of a
testqp CSV, and the random robot states of the property tests."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from bench.results import KEY_COLUMNS

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "TRAJBENCH_TEST_BACKENDS": "1"}
#: the columns of a testqp CSV that do not depend on timing, and its row key
DET = [*KEY_COLUMNS, "repeat", "status", "success", "solver_status", "objective", "x_error"]
KEYR = [*KEY_COLUMNS, "repeat"]
#: the status each fault-injecting backend (bench/backends/faults.py) must leave, beside the
#: two real backends of the same selection
FAULT_STATUS = {
    "direct:daqp": "ok",
    "qpsolvers:quadprog": "ok",
    "test:raise": "error",
    "test:abort": "crash",
    "test:hang": "timeout",
    "test:nan": "failed",
}


#: the time limit of runs with ``test:hang``: long enough that no real backend's case (a few
#: ms of solve, its instance build and checks) reaches it on a loaded machine, short enough
#: that the hang's timeout costs little; no test asserts on a limit a real case could reach
HANG_S = "5"


def fault_selection(instances: str) -> list[str]:
    """``run`` arguments: testqp on ``instances`` with every FAULT_STATUS backend, a
    :data:`HANG_S` s limit."""
    backends = ",".join(FAULT_STATUS)
    return [
        "--family",
        "testqp",
        "--instance",
        instances,
        "--backend",
        backends,
        "--timeout",
        HANG_S,
    ]


#: top-level modules of the solver and engine stacks: a run folder renders without any of them
SOLVER_STACK = frozenset(
    "pinocchio casadi toppra qpsolvers osqp proxsuite daqp quadprog piqp clarabel highspy scs "
    "ecos cvxopt qpalm pink roboticstoolbox rerun".split()
)


def bench_popen(*args: str, cwd: Path = ROOT, env: dict | None = None, **kw) -> subprocess.Popen:
    """``python -m bench ARGS`` started in ``cwd`` (stdout, stderr piped, text)."""
    return subprocess.Popen(
        [sys.executable, "-m", "bench", *args],
        cwd=cwd,
        env=ENV if env is None else env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def bench_run(*args: str, cwd: Path = ROOT, env: dict | None = None, timeout: float = 120):
    """``python -m bench ARGS`` to completion: the CompletedProcess."""
    return subprocess.run(
        [sys.executable, "-m", "bench", *args],
        cwd=cwd,
        env=ENV if env is None else env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def q_from(r, u, margin: float = 0.0) -> np.ndarray:
    """A configuration of robot r from unit draws u: q_min + u (q_max − q_min), shrunk by
    ``margin`` × the range at both ends."""
    u = np.asarray(u[: r.n])
    lo = r.q_min + margin * (r.q_max - r.q_min)
    hi = r.q_max - margin * (r.q_max - r.q_min)
    return lo + u * (hi - lo)


def state_from(r, u, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, q̇, q̈) of robot r from unit draws: q in the limits, |q̇| ≤ q̇_max, |q̈| ≤ 5."""
    qd = (np.asarray(v[: r.n]) - 0.5) * 2 * r.qd_max
    qdd = (np.asarray(a[: r.n]) - 0.5) * 10
    return q_from(r, u), qd, qdd
