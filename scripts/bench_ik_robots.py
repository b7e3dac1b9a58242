"""Issue 24's IK target on robots nobody tuned for: ik_targets on a set of robots × targets,
our lm (numpy and casadi:codegen) beside the peers rtb_ik_lm and TRAC-IK, every case in ONE
process one after the other (the serial executor's conditions), at the instance's tolerance
and time budget; prints the per-robot table and the target figures:

* our best method's success ≥ the best peer's on every robot;
* ≥ 99.9 % wherever any peer reaches 99.9 %;
* its median time per pose ≤ 0.1 × TRAC-IK's (the ratio per robot and its worst).

A success is a target reached within the time budget (evaluate.py), for every method.
Instances: the family's generator (``Family.generate``) when it has one, else
``{robot, targets, seed}`` with the targets, initial guesses and restarts the family draws from
the seed; robot i gets seed ``[--seed, i]`` folded into one integer, so a robot's targets do
not change when others are added.  Robots that do not load, and peers that cannot run a
robot, are listed with the reason.

The time budget is wall clock for every method (TRAC-IK's timeout): on a loaded machine a
target during which the process is descheduled misses it, whatever the method (the load
average is printed before and after).  ``--time-budget 10`` shows what each method reaches
when the budget does not bind (ours and rtb's then stop at the instance's 100 restarts).

Usage: .venv/bin/python scripts/bench_ik_robots.py [--targets 1000] [--seed 1000]
       [--robots puma560,panda,...] [--methods lm@numpy,lm@casadi:codegen,rtb_ik_lm,tracik]
       [--best lm@casadi:codegen] [--time-budget S]
"""

from __future__ import annotations

import argparse
import math
import os

import numpy as np

from bench.case import run_inline
from bench.registry import InputError, get_family
from problems.robots import load_robot

ROBOTS = (
    "puma560,panda,iiwa14,stanford,ur5,ur3_robot,ur10,xarm7,kinova,z1,talos_left_arm,"
    "tiago_no_hand,so100,so101,baxter"
)
METHODS = "lm@numpy,lm@casadi:codegen,rtb_ik_lm,tracik"
PEERS = ("rtb_ik_lm", "tracik")


def instance_params(robot: str, index: int, seed: int, targets: int) -> dict:
    """One robot's instance: the family's generator when it has one, else robot/targets/seed."""
    fam = get_family("ik_targets")
    sub = int(np.random.SeedSequence([seed, index]).generate_state(1)[0])
    gen = getattr(fam, "generate", None)
    if gen is not None:
        p = dict(gen(np.random.default_rng([seed, index]), robot))
        p["targets"] = targets
        return p
    return {"robot": robot, "targets": targets, "seed": sub}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--targets", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1000, help="seed of the set (develop: 1..9)")
    ap.add_argument("--robots", default=ROBOTS)
    ap.add_argument("--methods", default=METHODS)
    ap.add_argument("--best", default="lm@casadi:codegen", help="our method judged")
    ap.add_argument("--time-budget", type=float, default=None, help="s per pose (default 5 ms)")
    a = ap.parse_args()
    print(f"load average before: {_load()}")
    methods = a.methods.split(",")
    rows: dict[str, dict[str, dict]] = {}
    notes: list[str] = []
    for i, robot in enumerate(a.robots.split(",")):
        try:
            p = instance_params(robot, i, a.seed, a.targets)
            if a.time_budget is not None:
                p["time_budget"] = a.time_budget
            get_family("ik_targets").resolve_params(dict(p), robot)
        except (ValueError, InputError) as exc:  # a robot that cannot run the family
            notes.append(f"{robot}: not run ({exc})")
            continue
        rows[robot] = {}
        for m in methods:
            spec, _, backend = m.partition("@")
            r = run_inline("ik_targets", f"{robot}_set", spec, backend or None, overrides=p).row
            rows[robot][m] = r
            if r["status"] != "ok":
                notes.append(f"{robot} {m}: {r['status']}: {r['message']}")
            print(
                f"  {robot:15} {m:22} {r['status']:7} "
                + (
                    f"{100 * r['success_rate']:7.2f} %  median {1e3 * r['time_median_s']:.4f} ms"
                    if r["status"] == "ok"
                    else ""
                ),
                flush=True,
            )
    _table(rows, methods, a)
    for n in notes:
        print("note:", n)
    print(f"load average after: {_load()}")


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def _rate(r: dict | None) -> float:
    return float(r["success_rate"]) if r and r["status"] == "ok" else math.nan


def _table(rows: dict, methods: list[str], a) -> None:
    budget = a.time_budget if a.time_budget is not None else 0.005
    print(
        f"\nik_targets, {a.targets} targets per robot, set seed {a.seed}, time budget "
        f"{budget:g} s: success % (reached within the budget), median ms per pose, "
        "[targets over the budget]"
    )
    head = f"{'robot':15} {'n':>2} " + " ".join(f"{m:>22}" for m in methods)
    print(head + f" {'best ≥ peers':>12} {'≥99.9 where':>11} {'÷ tracik':>9}")
    ok_all, ok_999, ratios = True, True, []
    for robot, res in rows.items():
        best = res.get(a.best)
        n = load_robot(robot).n
        cells = []
        for m in methods:
            r = res[m]
            cells.append(
                f"{100 * r['success_rate']:6.2f} {1e3 * r['time_median_s']:7.3f} [{r['over_budget']}]"
                if r["status"] == "ok"
                else f"{r['status']:>15}"
            )
        peers = [res[m] for m in methods if m.partition("@")[0].split("(")[0] in PEERS]
        peer_rates = [x for x in (_rate(r) for r in peers) if not math.isnan(x)]
        mine = _rate(best)
        beats = bool(peer_rates) and mine >= max(peer_rates)
        need = any(x >= 0.999 for x in peer_rates)
        high = (mine >= 0.999) if need else None
        tr = res.get("tracik")
        ratio = (
            best["time_median_s"] / tr["time_median_s"]
            if best and tr and best["status"] == tr["status"] == "ok"
            else math.nan
        )
        if not math.isnan(ratio):
            ratios.append(ratio)
        ok_all &= beats or not peer_rates
        ok_999 &= high is not False
        print(
            f"{robot:15} {n!s:>2} "
            + " ".join(f"{c:>22}" for c in cells)
            + f" {'yes' if beats else ('no peer' if not peer_rates else 'NO'):>12}"
            + f" {'-' if high is None else ('yes' if high else 'NO'):>11}"
            + f" {ratio:9.3f}"
        )
    if ratios:
        speed = (
            f"worst {max(ratios):.3f}, median {float(np.median(ratios)):.3f} over "
            f"{len(ratios)} robots ({'met' if max(ratios) <= 0.1 else 'MISSED'}: ≤ 0.1)"
        )
    else:
        speed = "not measured (no TRAC-IK row)"
    print(
        f"\ntargets ({a.best}): success ≥ best peer on every robot: {'met' if ok_all else 'MISSED'}; "
        f"≥ 99.9 % wherever a peer reaches it: {'met' if ok_999 else 'MISSED'}; median time ÷ "
        f"TRAC-IK's: {speed}"
    )


if __name__ == "__main__":
    main()
