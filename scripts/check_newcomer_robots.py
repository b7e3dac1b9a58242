"""Issue 24 "Your robot": instances a newcomer writes (``robot = "NAME"`` and a short line, every
other parameter at its default) on example-robot-data arms, resolved by each family's own
``validate`` (its reachability check included). ``--old`` gives the robot as the suite did
before (the chain to the deepest link, the start at the middle of the joint ranges) through a
``[[robot]]`` table, for a before/after. Prints one line per (robot, instance): ok or the
family's refusal.

    .venv/bin/python scripts/check_newcomer_robots.py [--old] [ROBOT ...]
"""

from __future__ import annotations

import argparse

import numpy as np

from bench.registry import InputError, get_family
from problems.robots import load_robot
from problems.robots.erd import erd_urdfs
from problems.robots.urdf import read_urdf_tree

ARMS = (
    "xarm7", "kinova", "z1", "ur10", "ur3_robot", "baxter", "talos_left_arm", "so101",
    "anymal-kinova", "b1-z1", "tiago_no_hand", "pr2",
)  # fmt: skip
INSTANCES = {
    "redundancy line (default)": ("redundancy", {}),
    "redundancy line +y 0.2 m": ("redundancy", {"displacement": [0.0, 0.2, 0.0]}),
    "redundancy pose line": ("redundancy", {"task": "pose", "displacement": [0.0, 0.0, 0.15]}),
    "redundancy circle (default)": ("redundancy", {"path": "circle"}),
    "ik_tracking line +y": ("ik_tracking", {"path": "line", "direction": [0.0, 1.0, 0.0]}),
    "ik_targets 20": ("ik_targets", {"targets": 20, "restarts": 10}),
}


def old_robot(name: str) -> dict:
    """The robot as the suite built it before: chain to the deepest link, mid-range start."""
    tree = read_urdf_tree(erd_urdfs()[name].path)
    d = {"name": f"old_{name.replace('-', '_')}", "example_robot_data": name}
    d["tool"] = tree.deepest_link
    r = load_robot(d)
    d["q_nominal"] = np.clip(0.5 * (r.q_min + r.q_max), r.q_min, r.q_max).tolist()
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("robots", nargs="*", default=ARMS)
    ap.add_argument("--old", action="store_true", help="the chain and start of before")
    a = ap.parse_args()
    for name in a.robots:
        robot = old_robot(name) if a.old else name
        n = load_robot(robot).n
        for label, (fam, over) in INSTANCES.items():
            try:
                get_family(fam).resolve_params({"robot": robot, **over}, label)
                res = "ok"
            except InputError as e:
                res = " ".join(str(e).split())[:160]
            print(f"{name:16s} n={n:<2d} {label:28s} {res}")


if __name__ == "__main__":
    main()
