"""The goal-reaching experiment of Haviland & Corke 2020 on the Panda, as the redundancy family
allows it (docs/references.md, "Haviland & Corke 2020"), beside their published figures.

``--count`` instances from problems/redundancy/generate.py ``generate_goal_line`` with
``numpy.random.default_rng(seed)``: a random start inside the limits, a random reachable goal
pose (fk of another random configuration) reached along a straight line while the tool turns
to the goal's orientation, pose task, 3-4-5 timing at a peak tool speed of 0.25 m/s and turn
rate 0.5 rad/s, Δt = 10 ms, the family's tolerances (1 mm, 1 mrad). Every method runs at its
defaults and is judged by the suite: a *failure* is a run that is not a success (a limit
exceeded, the tolerance missed, a step not solved). Printed per method: the mean over the
instances of the mean w along the run (all runs, and the successful ones) and the failure rate,
beside the published Panda figures of the method it corresponds to (resolved-rate motion
control ↔ pinv, Park's gradient projection ↔ gradient_projection, their MMC QP ↔ qp).

Differences from the published experiment (why the figures are not comparable one to one):
their controller servos to the goal (a proportional law, no path), ours tracks a timed line
within a 1 mm tube; their failure counts a joint limit reached or the goal not reached,
ours any violation of the task as the suite judges it; their sample of starts and goals and
their trial count are theirs. Development used seeds 1–9; the quoted figures use seed 1000.

Usage: .venv/bin/python scripts/bench_redundancy_goals.py [--seed 1000] [--count 100]
       [--methods m1,m2] [--workers 1] [--csv FILE]
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))

from bench_redundancy_generated import BACKEND, run_case

#: Haviland & Corke 2020, Panda (published; docs/references.md): mean manipulability and
#: failure rate per controller
PUBLISHED = {
    "pinv": ("resolved-rate motion control", 0.0693, 12.4),
    "gradient_projection": ("Park gradient projection", 0.0799, 18.5),
    "qp": ("MMC (their QP)", 0.0942, 8.0),
}
METHODS = ("pinv", "gradient_projection", "qp", "qp_tube", "pink")


def main() -> None:
    import numpy as np

    from problems.redundancy.generate import generate_goal_line

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--count", type=int, default=100)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--csv", default="")
    a = ap.parse_args()
    t0 = time.perf_counter()
    rng = np.random.default_rng(a.seed)
    inst = [(f"goal_s{a.seed}_{i}", generate_goal_line(rng, "panda")) for i in range(a.count)]
    methods = a.methods.split(",")
    jobs = [(n, p, m, BACKEND.get(m.split("(")[0], "numpy")) for n, p in inst for m in methods]
    if a.workers > 1:
        from multiprocessing import get_context

        with get_context("spawn").Pool(a.workers) as pool:
            out = pool.map(run_case, jobs, chunksize=1)
    else:
        out = [run_case(j) for j in jobs]
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(out[0]))
            w.writeheader()
            w.writerows(out)
    print(f"{len(inst)} goal lines on the Panda (seed {a.seed}), every method at its defaults\n")
    print(
        "| method | mean w (all runs) | mean w (successes) | failures | published counterpart "
        "| published mean w | published failures |"
    )
    print("|---|---|---|---|---|---|---|")
    for m in methods:
        rows = [r for r in out if r["method"] == m]
        w_all = [
            r["w_mean"] for r in rows if r.get("w_mean") is not None and math.isfinite(r["w_mean"])
        ]
        w_ok = [r["w_mean"] for r in rows if r.get("success")]
        fail = 100.0 * sum(not r.get("success") for r in rows) / max(len(rows), 1)
        pub = PUBLISHED.get(m)
        pub_cells = (
            f"{pub[0]} | {pub[1]:.4f} (published) | {pub[2]:.1f} % (published)"
            if pub
            else "– | – | –"
        )
        print(
            f"| {m} | {np.mean(w_all):.4f} | {np.mean(w_ok) if w_ok else float('nan'):.4f} | "
            f"{fail:.1f} % | {pub_cells} |"
        )
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
