"""Time every QP backend on one 7-variable dense QP (3 equalities, box bounds).

For each backend: median call_time (whole backend call) and solve_time (solver-reported).
For each direct backend also the solver's own API called by hand on prebuilt inputs, so the
direct path's overhead over the raw API is a measured number (target ≤ 15 µs).

    .venv/bin/python scripts/bench_qp.py [--repeat N] [--settings default]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
from time import perf_counter_ns

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench.backends.qp import QP, qp_backend, qp_backend_names
from bench.settings import solver_options


def problem() -> QP:
    rng = np.random.default_rng(7)
    n = 7
    M = rng.standard_normal((n, n))
    P = M @ M.T + np.eye(n)
    A = rng.standard_normal((3, n))
    x_feas = rng.uniform(-0.3, 0.3, n)
    return QP(P, rng.standard_normal(n) * 3, A=A, b=A @ x_feas, lb=-np.ones(n) * 0.5,
              ub=np.ones(n) * 0.5)


def median_us(fn, repeat: int, budget_s: float = 0.5) -> float:
    for _ in range(5):
        fn()  # warm-up (caches, first-call allocation)
    times = []
    t_end = perf_counter_ns() + budget_s * 1e9
    for _ in range(repeat):
        t0 = perf_counter_ns()
        fn()
        times.append(perf_counter_ns() - t0)
        if perf_counter_ns() > t_end and len(times) >= 20:
            break
    return statistics.median(times) * 1e-3


def raw_calls(qp: QP, settings: str) -> dict[str, callable]:
    """The solvers' own APIs on inputs prebuilt outside the timed call (what direct: wraps)."""
    n, meq = qp.n, qp.A.shape[0]
    out = {}
    try:
        from ctypes import c_int

        import daqp

        opts = solver_options("daqp", settings)
        bu, bl = np.concatenate((qp.ub, qp.b)), np.concatenate((qp.lb, qp.b))
        sense = np.zeros(n + meq, dtype=c_int)
        sense[n:] = 5
        out["daqp"] = lambda: daqp.solve(qp.P, qp.q, qp.A, bu, bl, sense, **opts)
    except ImportError:
        pass
    try:
        from proxsuite import proxqp

        obj = proxqp.dense.QP(n, meq, 0, True)
        for k, v in solver_options("proxqp", settings).items():
            setattr(obj.settings, k, v)
        obj.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        obj.init(qp.P, qp.q, qp.A, qp.b, None, None, None, qp.lb, qp.ub)

        def prox():
            obj.update(qp.P, qp.q, qp.A, qp.b, None, None, None, qp.lb, qp.ub)
            obj.solve()

        out["proxqp"] = prox
    except ImportError:
        pass
    try:
        import osqp
        import scipy.sparse as sp

        Pt = sp.csc_matrix(np.triu(qp.P))
        Ac = sp.csc_matrix(np.vstack((qp.A, np.eye(n))))
        lo, up = np.concatenate((qp.b, qp.lb)), np.concatenate((qp.b, qp.ub))
        s = osqp.OSQP()
        s.setup(Pt, qp.q, Ac, lo, up, **solver_options("osqp", settings))

        def osqp_raw():
            s.update(q=qp.q, l=lo, u=up, Px=Pt.data, Ax=Ac.data)
            s.solve(raise_error=False)

        out["osqp"] = osqp_raw
    except ImportError:
        pass
    try:
        import piqp

        s2 = piqp.DenseSolver()
        for k, v in solver_options("piqp", settings).items():
            setattr(s2.settings, k, v)
        Pf, Af = np.asfortranarray(qp.P), np.asfortranarray(qp.A)
        s2.setup(Pf, qp.q, Af, qp.b, None, None, None, qp.lb, qp.ub)

        def piqp_raw():
            s2.update(Pf, qp.q, Af, qp.b, None, None, None, qp.lb, qp.ub)
            s2.solve()

        out["piqp"] = piqp_raw
    except ImportError:
        pass
    try:
        import clarabel
        import scipy.sparse as sp

        st = clarabel.DefaultSettings()
        for k, v in solver_options("clarabel", settings).items():
            setattr(st, k, v)
        Pc = sp.csc_matrix(np.triu(qp.P))
        Mc = sp.csc_matrix(np.vstack((qp.A, np.eye(n), -np.eye(n))))
        rhs = np.concatenate((qp.b, qp.ub, -qp.lb))
        cones = [clarabel.ZeroConeT(meq), clarabel.NonnegativeConeT(2 * n)]
        out["clarabel"] = lambda: clarabel.DefaultSolver(Pc, qp.q, Mc, rhs, cones, st).solve()
    except ImportError:
        pass
    try:
        import quadprog

        C = -np.vstack((qp.A, np.eye(n), -np.eye(n))).T
        bq = -np.concatenate((qp.b, qp.ub, -qp.lb))
        out["quadprog"] = lambda: quadprog.solve_qp(qp.P, -qp.q, C, bq, meq)
    except ImportError:
        pass
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2000)
    ap.add_argument("--settings", default="default")
    args = ap.parse_args()
    qp = problem()
    raws = raw_calls(qp, args.settings)
    rows = []
    for name in qp_backend_names():
        be = qp_backend(name, args.settings)
        res = be.solve(qp)
        sol_t: list[float] = []

        def call(be=be, sol_t=sol_t):
            sol_t.append(be.solve(qp, residuals=False).solve_time_s)

        call_us = median_us(call, args.repeat)
        call_res_us = median_us(lambda be=be: be.solve(qp), args.repeat)
        solve_us = statistics.median(sol_t) * 1e6
        solver = name.split(":", 1)[1]
        raw_us = median_us(raws[solver], args.repeat) if name.startswith("direct:") \
            and solver in raws else float("nan")
        rows.append((name, res.found, call_us, call_res_us, solve_us, raw_us))
    hdr = (f"{'backend':20s} {'found':>5s} {'call µs':>9s} {'call+res µs':>11s} "
           f"{'solve µs':>9s} {'raw API µs':>10s} {'overhead µs':>11s}")
    print(f"7-variable dense QP, 3 equalities, box bounds; settings={args.settings}; medians")
    print(hdr)
    print("-" * len(hdr))
    for name, found, c, cr, s, r in rows:
        ov = c - r if not math.isnan(r) else float("nan")
        print(f"{name:20s} {found!s:>5s} {c:9.1f} {cr:11.1f} {s:9.1f} "
              f"{r:10.1f} {ov:11.1f}".replace("nan", "  -"))


if __name__ == "__main__":
    main()
