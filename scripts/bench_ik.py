"""Side-by-side ik_targets figures: best numpy method vs the rtb_ik_lm peer on the same targets.

Usage: .venv/bin/python scripts/bench_ik.py [--targets 1000] [--robots panda,ur5,iiwa14,puma560]
       [--methods lm,lm(k=0.3),rtb_ik_lm]
"""

from __future__ import annotations

import argparse

from bench.case import run_inline


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--targets", type=int, default=1000)
    ap.add_argument("--robots", default="panda,ur5,iiwa14,puma560")
    ap.add_argument("--methods", default="lm,rtb_ik_lm")
    a = ap.parse_args()
    print(f"{'robot':9} {'method':22} {'success':>8} {'median ms':>10} {'mean ms':>8} "
          f"{'p95 ms':>8} {'iter':>6} {'restarts':>8}")
    for robot in a.robots.split(","):
        for m in a.methods.split(","):
            row = run_inline("ik_targets", f"{robot}_1000", m,
                             overrides={"targets": a.targets}).row
            if row["status"] != "ok":
                print(f"{robot:9} {m:22} {row['status']}: {row['message']}")
                continue
            print(f"{robot:9} {m:22} {100 * row['success_rate']:7.2f}% "
                  f"{1e3 * row['time_median_s']:10.3f} {1e3 * row['time_mean_s']:8.3f} "
                  f"{1e3 * row['time_p95_s']:8.3f} {row['iterations_mean']:6.1f} "
                  f"{row['restarts_mean']:8.2f}")


if __name__ == "__main__":
    main()
