"""Problem families and the engine they share (docs/architecture.md).

The engine: ``problems/robots/`` (robot models, the pinocchio and casadi engines),
``problems/kinematics.py`` (the kinematics kernel every family's loops call) and
``problems/paths.py`` (Cartesian paths). Each family is a package ``problems/<family>/`` (the
two IK families share ``problems/ik/``) whose ``family.py`` defines ``FAMILY``; importing this
package imports none of them.
"""

#: The built-in families, as ``"module:attribute"`` entries (the form of an entry point).
FAMILIES = (
    "problems.redundancy.family:FAMILY",
    "problems.ik.tracking.family:FAMILY",
    "problems.ik.targets.family:FAMILY",
    "problems.synthesis.family:FAMILY",
    "problems.min_time.family:FAMILY",
)

#: The built-in families' report sections, by family name (each family's ``Family.report``;
#: tests/test_run_folder.py checks that they agree). The report finds a family's section
#: here, by the family's name, without importing the family: never from a module a run
#: folder names (bench/registry.py ``report_entry``).
REPORTS = {
    "redundancy": "problems.redundancy.report",
    "ik_tracking": "problems.ik.tracking.report",
    "ik_targets": "problems.ik.targets.report",
    "synthesis": "problems.synthesis.report",
    "min_time": "problems.min_time.report",
}
