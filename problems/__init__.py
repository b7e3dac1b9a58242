"""Problem families, robot models and the kinematics/dynamics engine (DESIGN.md §1, §4).

Each family module defines ``FAMILY`` (or ``FAMILIES``), a :class:`bench.registry.Family`.
"""

import os

FAMILY_MODULES = ("redundancy", "ik_tracking", "ik_targets", "synthesis", "min_time")


def family_modules() -> tuple[str, ...]:
    """Modules to import; the harness's own QP test family joins when test backends are on."""
    mods = FAMILY_MODULES
    if os.environ.get("TRAJBENCH_TEST_BACKENDS", "") not in ("", "0"):
        mods += ("testqp",)
    return mods
