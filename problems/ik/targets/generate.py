"""The generator of held-out ``ik_targets`` instances (issue 24 §1): targets as the built-in
instances draw them (FK of seeded random configurations inside the joint limits, so every
target is reachable), on any robot with a full pose task; only the seed is drawn, every other
parameter is the family's default, written out."""

from __future__ import annotations

import numpy as np

from problems.ik.targets.instance import PARAMS
from problems.robots import load_robot


def generate(rng: np.random.Generator, robot: str | dict) -> dict:
    """One instance's parameters for ``robot``: the family's defaults (100 targets, the
    suite's tolerance, restarts and time budget) and a seed drawn from ``rng``. ValueError
    when the robot has no full pose task (fewer than 6 joints; planar: 3)."""
    r = load_robot(robot)
    need = 3 if r.planar else 6
    if r.n < need:
        raise ValueError(
            f"{r.n} joints: pose IK needs at least {need} ({'x, y, φ' if r.planar else '6-D pose'})"
        )
    p = {prm.name: prm.default for prm in PARAMS}
    p.update(robot=robot, seed=int(rng.integers(0, 2**31 - 1)))
    return p
