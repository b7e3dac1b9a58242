"""Fault-injecting QP backends and a planted slowdown, for the harness's own tests
(``TRAJBENCH_TEST_BACKENDS=1``; inert without it).

``test:raise`` raises, ``test:abort`` kills its process with SIGABRT (as a segfaulting solver
would), ``test:hang`` never returns, ``test:nan`` returns NaN. They prove that every failure mode
becomes a status and that the run goes on.

``TRAJBENCH_SLOWDOWN="<backend>=<factor>[,...]"`` makes every ``solve()`` of a case on that
backend take ``factor`` times as long: after each call the worker busy-waits ``factor − 1``
times the call's duration inside the timed region, so wall and thread CPU time both grow
(bench/case.py). Tests and users verify the nightly's regression gate with it.
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Callable
from typing import Any

import numpy as np

FAULTS = ("raise", "abort", "hang", "nan")
SLOWDOWN_VAR = "TRAJBENCH_SLOWDOWN"


class FaultBackend:
    def __init__(self, fault: str):
        self.fault = fault
        self.name = f"test:{fault}"

    def solve(self, qp, initvals=None, residuals=True):
        from .qp import QPResult

        if self.fault == "raise":
            raise RuntimeError("injected failure (test:raise)")
        if self.fault == "abort":
            os.kill(os.getpid(), signal.SIGABRT)
        if self.fault == "hang":
            while True:
                time.sleep(1.0)
        x = np.full(len(qp.q), np.nan)
        return QPResult(
            x=x,
            found=True,
            status="solved (injected NaN)",
            iterations=1,
            solve_time_s=0.0,
            call_time_s=0.0,
            primal_residual=float("nan"),
            dual_residual=float("nan"),
            duality_gap=float("nan"),
        )


def fault_backend(name: str) -> FaultBackend:
    fault = name.split(":", 1)[1]
    if fault not in FAULTS:
        raise ValueError(
            f"unknown test backend '{name}'; accepted: " + ", ".join(f"test:{f}" for f in FAULTS)
        )
    return FaultBackend(fault)


def parse_slowdown(text: str) -> dict[str, float]:
    """``"direct:osqp=1.5,qpsolvers:daqp=1.2"`` -> {backend: factor}; ValueError (one
    sentence) for anything else. A factor is a number ≥ 1."""
    out: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        name, sep, value = part.rpartition("=")
        try:
            f = float(value)
        except ValueError:
            f = math.nan
        if not sep or not name.strip() or not (math.isfinite(f) and f >= 1.0):
            raise ValueError(
                f"{SLOWDOWN_VAR}: '{part}' is not <backend>=<factor> with a factor >= 1 "
                "(e.g. direct:osqp=1.5, comma-separated for several)"
            )
        out[name.strip()] = f
    return out


def slowdown_factors() -> dict[str, float]:
    """The planted slowdowns in force: {} unless ``TRAJBENCH_TEST_BACKENDS=1``."""
    from ..registry import test_fixtures_enabled

    text = os.environ.get(SLOWDOWN_VAR, "")
    if not text or not test_fixtures_enabled():
        return {}
    return parse_slowdown(text)


def slowed(solve: Callable[[], Any], factor: float) -> Callable[[], Any]:
    """``solve`` made ``factor`` times as long by a busy-wait after each call (wall and CPU)."""
    if factor <= 1.0:
        return solve
    extra = factor - 1.0
    clock = time.perf_counter_ns

    def call():
        t0 = clock()
        out = solve()
        end = clock()
        end += int(extra * (end - t0))
        while clock() < end:
            pass
        return out

    return call
