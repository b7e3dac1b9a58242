"""Issue 24 §4: the peers on every robot the suite runs. For each robot (the catalog, then every
URDF example-robot-data ships that loads, one name per file) it says whether ``ik_targets`` and
``min_time`` accept it (their own ``validate``), then runs TRAC-IK (``tracik``) beside ``lm`` on a
few targets, and Drake's TOPP-RA (``drake_toppra``) beside ``toppra`` on one path (the robot's
q_nominal to a seeded configuration, the robot's own velocity limits and, where it has dynamics
and torque limits, half its torque limits), printing one line per robot and family.

    .venv/bin/python scripts/check_peers_on_robots.py [--targets 20] [ROBOT ...]
"""

from __future__ import annotations

import argparse
import logging

import numpy as np

from bench.case import run_inline
from bench.registry import InputError, get_family
from problems.robots import list_robots, load_robot
from problems.robots.erd import erd_urdfs


def robots() -> list[str]:
    """The catalog, then one name per example-robot-data file that loads."""
    out = list(list_robots())
    for e in {e.name: e for e in erd_urdfs().values()}.values():
        if e.name in out:
            continue
        try:
            load_robot(e.name)
        except ValueError:
            continue
        out.append(e.name)
    return out


def min_time_params(name: str, seed: int = 7) -> dict:
    r = load_robot(name)
    rng = np.random.default_rng(seed)
    q1 = r.q_nominal + 0.5 * (r.random_q(rng, 0.2) - r.q_nominal)
    torque = 0.5 if r.has_dynamics and r.has_torque_limits else 0.0
    return {"robot": name, "waypoints": [r.q_nominal.tolist(), q1.tolist()],
            "torque_scale": torque, "gridpoints": 200}  # fmt: skip


def _try(fam: str, params: dict) -> str:
    try:
        get_family(fam).resolve_params(params, "x")
        return ""
    except InputError as e:
        return " ".join(str(e).split())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("robots", nargs="*")
    ap.add_argument("--targets", type=int, default=20)
    a = ap.parse_args()
    logging.getLogger("drake").setLevel(logging.CRITICAL)
    for name in a.robots or robots():
        ik = {"robot": name, "targets": a.targets, "restarts": 10}
        why = _try("ik_targets", ik)
        if why:
            print(f"{name:26s} ik_targets  not run by the family: {why[:110]}")
        else:
            row = {m: run_inline("ik_targets", "x", m, overrides=ik).row for m in ("lm", "tracik")}
            t = row["tracik"]
            txt = (
                f"tracik {t['status']} success {t.get('success_rate', float('nan')):.3f}"
                if t["status"] == "ok"
                else f"tracik {t['status']}: {t['message'][:100]}"
            )
            print(f"{name:26s} ik_targets  lm success {row['lm']['success_rate']:.3f}, {txt}")
        mt = min_time_params(name)
        why = _try("min_time", mt)
        if why:
            print(f"{name:26s} min_time    not run by the family: {why[:110]}")
            continue
        t = run_inline("min_time", "x", "toppra", overrides=mt).row
        d = run_inline("min_time", "x", "drake_toppra", overrides=mt).row
        if d["status"] != "ok":
            print(f"{name:26s} min_time    drake_toppra {d['status']}: {d['message'][:110]}")
            continue
        gap = 100 * (d["duration_s"] / t["duration_s"] - 1)
        print(
            f"{name:26s} min_time    toppra {t['duration_s']:.5g} s, drake_toppra "
            f"{d['duration_s']:.5g} s ({gap:+.3f} %), solved {d['solved']}, torque "
            f"{'on' if mt['torque_scale'] else 'off'} {d['message'][:60]}"
        )


if __name__ == "__main__":
    main()
