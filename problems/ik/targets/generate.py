"""The generator of held-out ``ik_targets`` instances (issue 24 §1): targets as the built-in
instances draw them (FK of seeded random configurations inside the joint limits, so every
target is reachable), on every robot the suite loads (the family's validate accepts any: with
fewer joints than pose components the IK is over-determined and consistent); only the seed
is drawn, every other parameter is the family's default, written out."""

from __future__ import annotations

import numpy as np

from problems.ik.targets.instance import PARAMS


def generate(rng: np.random.Generator, robot: str | dict) -> dict:
    """One instance's parameters for ``robot``: the family's defaults (targets, the suite's
    tolerance, restarts and time budget) and a seed drawn from ``rng``."""
    p = {prm.name: prm.default for prm in PARAMS}
    p.update(robot=robot, seed=int(rng.integers(0, 2**31 - 1)))
    return p
