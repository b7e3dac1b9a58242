"""Issue-4 targets of the redundancy family, measured in one process (one run):

1. a whole ``qp`` step on panda (Jacobian, ∇w, QP build and solve, integration) on every direct
   backend, against pink's step on the same instance with the same solver (daqp) — median ratio;
2. mean-manipulability gain of ``qp`` over ``pinv`` on the panda instances, with limit violations.

Usage: .venv/bin/python scripts/bench_redundancy.py [--repeat N] [--instances a,b]
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np

from bench.backends import is_available
from bench.case import run_inline

DIRECT = (
    "direct:daqp",
    "direct:quadprog",
    "direct:proxqp",
    "direct:piqp",
    "direct:osqp",
    "direct:clarabel",
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--instances", default="panda_limits,panda_line,panda_pose_line")
    a = ap.parse_args()
    cases = [("pinv", "numpy"), ("gradient_projection", "numpy")]
    cases += [("qp", b) for b in DIRECT if is_available(b)]
    cases += [("pink", "qpsolvers:daqp"), ("pink(secondary=posture)", "qpsolvers:daqp")]
    print(
        "| instance | method | backend | step median µs | p95 µs | w_mean | gain vs pinv % | "
        "pos viol | vel viol | success |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for inst in a.instances.split(","):
        med: dict[tuple[str, str], float] = {}
        for m, b in cases:
            rows = [
                run_inline("redundancy", inst, m, backend=b, repeat=k).row for k in range(a.repeat)
            ]
            s = float(np.median([r["step_time_median_s"] for r in rows])) * 1e6
            p95 = float(np.median([r["step_time_p95_s"] for r in rows])) * 1e6
            r = rows[-1]
            med[(m, b)] = s
            print(
                f"| {inst} | {m} | {b} | {s:.1f} | {p95:.1f} | {r['w_mean']:.4f} | "
                f"{r['w_gain_vs_pinv_pct']:.1f} | {r['pos_limit_violation']:.2g} | "
                f"{r['vel_limit_violation']:.2g} | {r['success']} |"
            )
        best = min((v, b) for (m, b), v in med.items() if m == "qp")
        for pk in ("pink", "pink(secondary=posture)"):
            pink = med[(pk, "qpsolvers:daqp")]
            print(
                f"\n{inst}: qp on {best[1]} {best[0]:.1f} µs / {pk} on qpsolvers:daqp "
                f"{pink:.1f} µs = {best[0] / pink:.3f} (target ≤ 0.35)"
            )
        print()


if __name__ == "__main__":
    main()
