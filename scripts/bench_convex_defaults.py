"""Issue 24 §2: ``convex`` at its defaults against toppra on the UR5 and Panda built-ins at
N = 1000 (the default grid), side by side in one process, each solve timed as the harness
times it (bench/case.py run_inline: the median over repeats of the timed solve), with the
duration each finds. Run with the machine quiet:

    .venv/bin/python scripts/bench_convex_defaults.py [--repeat 15]
"""

from __future__ import annotations

import argparse
import statistics

from bench.case import run_inline

INSTANCES = ("ur5_line", "panda_spline", "panda_accel", "ur5_accel", "panda_line_accel")
METHODS = (
    ("toppra", "toppra:seidel"),
    ("convex", None),  # its default backend and parameters
    ("convex(tuning=default,build=solve)", "direct:clarabel-socp"),
    ("convex", "casadi:ipopt"),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=11)
    ap.add_argument("--instance", action="append", help="instances (default: %(default)s)")
    a = ap.parse_args()
    print(f"{'instance':14s} {'method':36s} {'backend':22s} {'duration s':>12s} "
          f"{'solve ms':>9s} {'÷ toppra':>8s} {'cpu ÷':>6s}")  # fmt: skip
    for inst in a.instance or INSTANCES:
        rows: dict[int, list] = {i: [] for i in range(len(METHODS))}
        for _ in range(a.repeat):  # interleaved: each round runs every method once
            for i, (m, b) in enumerate(METHODS):
                rows[i].append(run_inline("min_time", inst, m, backend=b).row)
        wall = {i: statistics.median(r["solve_time_s"] for r in rows[i]) for i in rows}
        cpu = {i: statistics.median(r["solve_cpu_s"] for r in rows[i]) for i in rows}
        for i, (m, _) in enumerate(METHODS):
            r = rows[i][-1]
            print(
                f"{inst:14s} {m:36s} {r['backend']:22s} {r['duration_s']:12.8f} "
                f"{1e3 * wall[i]:9.2f} {wall[i] / wall[0]:8.2f} {cpu[i] / cpu[0]:6.2f}"
            )


if __name__ == "__main__":
    main()
