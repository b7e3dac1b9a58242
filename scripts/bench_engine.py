"""Micro-benchmark of the kinematics/dynamics engine on one robot (default: panda).

Medians of ``time.perf_counter_ns`` over many repeats (each sample times a batch of calls
to beat the timer's resolution), for the pinocchio-based methods of ``Robot`` and for the
casadi SX Functions (called numerically).  Usage::

    .venv/bin/python scripts/bench_engine.py [robot] [--repeats N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from problems.robots import load_robot


def median_us(fn, repeats: int = 2000, batch: int = 20) -> float:
    """Median time of one call, µs (``repeats`` samples of ``batch`` calls each)."""
    for _ in range(200):
        fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(batch):
            fn()
        samples.append((time.perf_counter_ns() - t0) / batch)
    return statistics.median(samples) / 1e3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default="panda")
    ap.add_argument("--repeats", type=int, default=2000)
    args = ap.parse_args(argv)
    r = load_robot(args.robot)
    rng = np.random.default_rng(0)
    q = r.random_q(rng, margin=0.1)
    qd = rng.uniform(-1, 1, r.n)
    qdd = rng.uniform(-1, 1, r.n)
    rows = "planar_position" if r.planar else "all"
    f_fk, f_j = r.casadi_fk(), r.casadi_jacobian()

    cases = [
        ("fk + jacobian (fk_jacobian)", lambda: r.fk_jacobian(q), "10"),
        ("fk + jacobian, unchecked", lambda: r._fk_jacobian_unchecked(q), ""),
        ("fk", lambda: r.fk(q), ""),
        ("manipulability", lambda: r.manipulability(q, rows), ""),
        ("manipulability + gradient", lambda: r.manipulability_and_gradient(q, rows), "30"),
        ("inverse_condition", lambda: r.inverse_condition(q, rows), ""),
        ("casadi fk (SX Function call)", lambda: f_fk(q), ""),
        ("casadi jacobian (SX Function call)", lambda: f_j(q), ""),
    ]
    if r.has_dynamics:
        f_rnea = r.casadi_rnea()
        cases[3:3] = [
            ("rnea", lambda: r.rnea(q, qd, qdd), "5"),
            ("mass_matrix (crba)", lambda: r.mass_matrix(q), ""),
        ]
        cases.append(("casadi rnea (SX Function call)", lambda: f_rnea(q, qd, qdd), ""))

    print(f"robot {r.name} (n = {r.n}); median µs per call, {args.repeats} samples × 20 calls")
    print(f"{'operation':40s} {'median µs':>10s} {'target µs':>10s}")
    for label, fn, target in cases:
        t = median_us(fn, args.repeats)
        print(f"{label:40s} {t:10.2f} {target:>10s}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
