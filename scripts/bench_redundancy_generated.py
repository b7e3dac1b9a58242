"""Issue-24 redundancy targets on a generated set, every method at its defaults, in one run.

The set: ``--count`` instances per robot of ``--robots`` drawn by the family's generator
(problems/redundancy/generate.py) from ``numpy.random.default_rng([seed, j])`` for the j-th
robot of ROBOTS, so one robot's instances do not depend on which others are run. Development used
seeds 1–99; the judging sets use seeds ≥ 1000 (docs/verdicts.md, "Generated sets").

Every method runs once per instance at its defaults (``--methods``; the per-step methods on
daqp, ours through ``direct:daqp`` and, with ``--like-for-like``, through ``qpsolvers:daqp``
too; pink through ``qpsolvers:daqp``) and is judged by the suite's own ``evaluate``. A run
that is not a success (solved and meets the task) has no admissible gain ("—" in the table).
Printed: the per-instance table (w gain over pinv, %) and the four targets of issue 24 for
each of our per-step methods against pink:

1. the share of instances where its gain ≥ pink's (pink inadmissible counts as beaten; ours
   inadmissible as lost);
2. the instances where pink gains ≥ 5 % and it is more than 1 point below pink;
3. the median share of the pinv → nlp_path gap (gain / nlp_path's gain) over the instances
   where nlp_path succeeds and gains ≥ 1 % (an inadmissible run counts as share 0);
4. the median over instances of its median step time / pink's (the same run, side by side).

Usage: .venv/bin/python scripts/bench_redundancy_generated.py [--seed 1000] [--count 4]
       [--robots a,b,...] [--methods m1,m2] [--workers 1] [--csv FILE] [--params FILE]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np

FAM = "redundancy"
#: the robots of the generated sets (a robot's index here seeds its instances): catalog arms,
#: example-robot-data arms by name (their default chain, base to flange or tool), one with a
#: prismatic torso joint (tiago_no_hand)
ROBOTS: dict[str, str | dict] = {
    "panda": "panda",
    "iiwa14": "iiwa14",
    "planar3r": "planar3r",
    "xarm7": "xarm7",
    "tiago_no_hand": "tiago_no_hand",
    "centauro": "centauro",
    "kinova": "kinova",
    "ur5": "ur5",
    "z1": "z1",
    "talos_left_arm": "talos_left_arm",
    "baxter": "baxter",
}
#: our per-step methods compared with pink; the whole-path yardstick; the baseline
OURS = ("qp_tube", "gradient_projection", "qp")
PEER = "pink"
YARDSTICK = "nlp_path"
DEFAULT_METHODS = ("pinv", *OURS, PEER, YARDSTICK)
BACKEND = {
    "qp_tube": "direct:daqp",
    "qp": "direct:daqp",
    "pink": "qpsolvers:daqp",
    "nlp_path": "casadi:ipopt",
}


def generated_set(seed: int, count: int, robots: list[str]) -> list[tuple[str, dict]]:
    """(name, parameters) of ``count`` instances per robot (module doc)."""
    from problems.redundancy.generate import generate

    out = []
    for name in robots:
        rng = np.random.default_rng([seed, list(ROBOTS).index(name)])
        for i in range(count):
            out.append((f"{name}_s{seed}_{i}", generate(rng, ROBOTS[name])))
    return out


def run_case(job: tuple[str, dict, str, str]) -> dict:
    """One case at its defaults, in this process; the row the suite writes."""
    from bench.case import run_inline

    name, params, method, backend = job
    t0 = time.perf_counter()
    try:
        row = run_inline(FAM, name, method, backend=backend, overrides=params).row
    except Exception as exc:  # noqa: BLE001 -- a failing case is a row, the run goes on
        row = {"status": "error", "success": False, "message": f"{type(exc).__name__}: {exc}"}
    row = {k: row.get(k) for k in (
        "status", "success", "solved", "meets_task", "w_gain_vs_pinv_pct", "w_mean",
        "step_time_median_s", "track_err_max", "message",
    )}  # fmt: skip
    row.update(instance=name, method=method, backend=backend, wall_s=time.perf_counter() - t0)
    return row


def _gain(row: dict | None) -> float | None:
    """The admissible gain of a row (None when the run is not a success)."""
    if row is None or not row.get("success"):
        return None
    g = row.get("w_gain_vs_pinv_pct")
    return None if g is None or not math.isfinite(g) else float(g)


def targets(rows: dict, names: list[str], ours: str) -> dict:
    """The four issue-24 figures of method ``ours`` against pink (module doc)."""
    beat, below, shares, ratios = 0, [], [], []
    for n in names:
        o, p, y = (_gain(rows.get((n, m))) for m in (ours, PEER, YARDSTICK))
        if o is not None and (p is None or o >= p - 1e-9):
            beat += 1
        if p is not None and p >= 5.0 and (o is None or o < p - 1.0):
            below.append(n)
        if y is not None and y >= 1.0:
            shares.append(0.0 if o is None else o / y)
        to = (rows.get((n, ours)) or {}).get("step_time_median_s")
        tp = (rows.get((n, PEER)) or {}).get("step_time_median_s")
        if to and tp and math.isfinite(to) and math.isfinite(tp):
            ratios.append(to / tp)
    return {
        "beats_pink": beat / max(len(names), 1),
        "beats_pink_n": f"{beat} / {len(names)}",
        "below_pink_by_1pt": below,
        "gap_share_median": float(np.median(shares)) if shares else math.nan,
        "gap_share_n": len(shares),
        "step_ratio_median": float(np.median(ratios)) if ratios else math.nan,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--count", type=int, default=4)
    ap.add_argument("--robots", default=",".join(ROBOTS))
    ap.add_argument("--methods", default=",".join(DEFAULT_METHODS))
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--csv", default="")
    ap.add_argument("--params", default="", help="write the set's parameters (JSON) here")
    ap.add_argument("--like-for-like", action="store_true", help="ours on qpsolvers:daqp too")
    a = ap.parse_args()
    robots = a.robots.split(",")
    unknown = [r for r in robots if r not in ROBOTS]
    if unknown:
        sys.exit(f"unknown robot(s) {unknown}; accepted: {', '.join(ROBOTS)}")
    methods = a.methods.split(",")
    t0 = time.perf_counter()
    inst = generated_set(a.seed, a.count, robots)
    print(f"generated {len(inst)} instances in {time.perf_counter() - t0:.1f} s (seed {a.seed})")
    if a.params:
        with open(a.params, "w") as fh:
            json.dump(dict(inst), fh, indent=1)
    jobs = []
    for name, p in inst:
        for m in methods:
            base = m.split("(")[0]
            jobs.append((name, p, m, BACKEND.get(base, "numpy")))
            if a.like_for_like and base in ("qp_tube", "qp"):
                jobs.append((name, p, m, "qpsolvers:daqp"))
    if a.workers > 1:
        from multiprocessing import get_context

        with get_context("spawn").Pool(a.workers) as pool:
            out = pool.map(run_case, jobs, chunksize=1)
    else:
        out = [run_case(j) for j in jobs]
    rows = {}
    for r in out:
        key = (
            r["method"]
            if r["backend"] == BACKEND.get(r["method"].split("(")[0], "numpy")
            else (f"{r['method']}@{r['backend']}")
        )
        rows[(r["instance"], key)] = r
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(out[0]))
            w.writeheader()
            w.writerows(out)
    cols = sorted({k for _, k in rows}, key=lambda m: (m not in methods, m))
    names = [n for n, _ in inst]
    print("\n| instance | robot | task | path | " + " | ".join(cols) + " |")
    print("|---|---|---|---|" + "---|" * len(cols))
    for n, p in inst:
        robot = p["robot"] if isinstance(p["robot"], str) else p["robot"]["name"]
        cells = []
        for c in cols:
            g = _gain(rows.get((n, c)))
            cells.append("—" if g is None else f"{g:+.2f}")
        print(f"| {n} | {robot} | {p['task']} | {p['path']} | " + " | ".join(cells) + " |")
    print()
    for ours in [m for m in cols if m.split("(")[0] in OURS]:
        t = targets(rows, names, ours)
        print(
            f"{ours}: w gain ≥ pink's on {t['beats_pink_n']} ({100 * t['beats_pink']:.1f} %, "
            f"target ≥ 90 %); > 1 point below pink where pink ≥ 5 %: "
            f"{len(t['below_pink_by_1pt'])} {t['below_pink_by_1pt']} (target 0); median share "
            f"of the pinv → nlp_path gap {100 * t['gap_share_median']:.1f} % over "
            f"{t['gap_share_n']} instances (target ≥ 60 %); median step time / pink's "
            f"{t['step_ratio_median']:.3f} (target ≤ 0.1)"
        )
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
