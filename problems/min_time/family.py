"""Family ``min_time``: time-optimal motion along a joint-space path under joint velocity,
acceleration and torque limits (seed §5.2–§5.3, §5.5, dynamics §3.3 / §3.4.4).

The path q(s), s ∈ [0, 1], is the seed's natural cubic spline through joint-space waypoints
(problems/min_time/trajectory.py): either given (``waypoints``) or the joint samples of a
Cartesian line / circle (``cartesian``) at fixed tool orientation, mapped to joint space by a
damped least-squares CLIK from ``start_q`` (seed §5.6.1, problems/min_time/cartesian.py), each
sample converged to 1e-10. Every method returns a rest-to-rest motion q(t) on that path; the
suite re-samples it at 1 ms, recomputes τ with the numeric RNEA (pinocchio) and judges it.

Methods: ``toppra`` (TOPP-RA), ``convex`` (the path-domain problem of Verscheure et al. 2009,
NLP or SOCP), ``collocation`` (time-domain transcription, free final time; with a jerk limit a
triple integrator), and the seed's normal forms ``poly345`` / ``cycloidal`` scaled to the
smallest feasible T — one module each. A method's discretisation is its own parameter
(``gridpoints``: 1000 path grid points for toppra, convex and drake_toppra, 1000 time nodes for
collocation), never the instance's. ``gap_vs_best_pct`` is measured against the best verified
duration (the closed-form optimum where one exists, else a high-resolution toppra solve, 4000
points, that passes the suite's checks); the verdicts are defined in
problems/min_time/evaluate.py.
"""

from bench.backends import toppra_backend
from bench.registry import ExtraBackend, Family, Method
from bench.suites import QUICK_TIMING_REPEAT
from problems.min_time import (
    collocation,
    drake_method,
    path_domain,
    ruckig_method,
    toppra_method,
)
from problems.min_time.collocation import prepare_collocation
from problems.min_time.drake_method import prepare_drake_toppra
from problems.min_time.evaluate import (
    MEETS_TASK_DOC,
    METRICS,
    PRIMARY,
    SOLVED_DOC,
    evaluate,
)
from problems.min_time.generate import generate
from problems.min_time.instance import (
    GRID_SWEEP,
    INSTANCES,
    JERK_INSTANCES,
    PARAMS,
    ROBUSTNESS_INSTANCES,
    build,
    limits_summary,
    validate,
)
from problems.min_time.path_domain import SOCP_BACKENDS, prepare_convex, socp_probe
from problems.min_time.ruckig_method import prepare_ruckig
from problems.min_time.scaled import prepare_cycloidal, prepare_poly345
from problems.min_time.toppra_method import TOPPRA_BACKENDS, prepare_toppra

METHODS = (
    Method(
        name="toppra",
        prepare=prepare_toppra,
        backends=TOPPRA_BACKENDS,
        default_backend="toppra:seidel",
        doc="TOPP-RA (toppra 0.6.10), Interpolation discretisation, ParametrizeConstAccel output",
        params=toppra_method.PARAMS,
    ),
    Method(
        name="convex",
        prepare=prepare_convex,
        backends=("casadi:ipopt",) + tuple(SOCP_BACKENDS),
        default_backend="direct:clarabel-socp",
        doc="path-domain convex problem in (a, b) (Verscheure 2009): "
        "SOCP on a conic solver (default Clarabel) or NLP on Ipopt",
        params=path_domain.PARAMS,
    ),
    Method(
        name="collocation",
        prepare=prepare_collocation,
        backends=("casadi:ipopt",),
        default_backend="casadi:ipopt",
        doc="time-domain transcription, states (s, ṡ), control s̈ (with a jerk limit: states "
        "(s, ṡ, s̈), control s⃛), free T",
        params=collocation.PARAMS,
    ),
    Method(
        name="poly345",
        prepare=prepare_poly345,
        doc="3-4-5 polynomial (seed §5.2) scaled to the smallest feasible T",
    ),
    Method(
        name="cycloidal",
        prepare=prepare_cycloidal,
        doc="cycloidal motion (seed §5.3) scaled to the smallest feasible T",
    ),
    Method(
        name="drake_toppra",
        prepare=prepare_drake_toppra,
        backends=("drake",),
        doc=f"Drake's TOPP-RA (drake {drake_method.PINNED}) on a MultibodyPlant of the same "
        "robot (its URDF, or built from its DH table); timed: SolvePathParameterization",
        params=drake_method.PARAMS,
        peer=True,
        requires=("pydrake",),
    ),
    Method(
        name="ruckig",
        prepare=prepare_ruckig,
        backends=("ruckig",),
        doc=f"ruckig {ruckig_method.PINNED}, phase-synchronised jerk-limited profile with the "
        "line's reduced limits (straight joint-space lines without torque limits only)",
        peer=True,
        requires=("ruckig",),
    ),
)

_SMALL = ["single_joint_trapezoid", "planar2r_spline", "planar2r_infeasible"]
_LINES = [
    i
    for i, p in INSTANCES.items()
    if len(p.get("waypoints") or []) == 2 and not p.get("torque_scale")
]
#: the grid study (method variants that differ in their grid only, on one instance)
_GRID_STUDY = [
    f"{m}(gridpoints={n})" for n in GRID_SWEEP for m in ("toppra", "convex", "drake_toppra")
] + [f"collocation(gridpoints={n})" for n in GRID_SWEEP if n <= 1000]
SUITES = {
    "quick": [
        {"instances": _SMALL + ["panda_spline"], "methods": ["toppra", "poly345", "cycloidal"]},
        {  # the timed backend comparison (Ipopt on the two feasible small paths only: at the
            # default 1000-point grid it takes ~1.5 s per case, the quick suite's largest share)
            "instances": ["single_joint_trapezoid", "planar2r_spline"],
            "methods": ["convex"],
            "backends": ["casadi:ipopt", "direct:clarabel-socp"],
            "repeat": QUICK_TIMING_REPEAT,
        },
        {
            "instances": ["planar2r_infeasible", "panda_spline"],
            "methods": ["convex"],
            "backends": ["direct:clarabel-socp"],
            "repeat": QUICK_TIMING_REPEAT,
        },
        {"instances": ["planar2r_spline", "planar2r_infeasible"], "methods": ["collocation"]},
        {"instances": ["single_joint_trapezoid", "panda_spline"], "methods": ["drake_toppra"]},
        {"instances": ["single_joint_trapezoid"], "methods": ["ruckig"]},
    ],
    "nightly": [
        {  # on the jerk-limited instances the second-order methods are listed as skipped
            "instances": list(INSTANCES),
            "methods": ["toppra", "convex", "poly345", "cycloidal", "drake_toppra"],
            "repeat": 5,
        },
        {"instances": ["panda_spline"], "methods": _GRID_STUDY, "repeat": 3},
        {  # what convex's defaults (tuning=fast, build=setup) save, on its default backend
            "instances": ["ur5_line", "panda_spline"],
            "methods": [
                "convex(tuning=default)",
                "convex(build=solve)",
                "convex(tuning=default,build=solve)",
            ],
            "backends": ["direct:clarabel-socp"],
            "repeat": 5,
        },
        {
            "instances": ["planar2r_spline", "panda_spline", "ur5_line"],
            "methods": ["drake_toppra(discretisation=collocation)"],
            "repeat": 5,
        },
        {
            "instances": list(ROBUSTNESS_INSTANCES),
            "methods": ["toppra(normalise=false)"],
            "repeat": 5,
        },
        {
            "instances": [
                "single_joint_trapezoid",
                "planar2r_spline",
                "planar2r_accel",
                "planar2r_infeasible",
                "ur5_line",
            ]
            + list(JERK_INSTANCES)
            + list(ROBUSTNESS_INSTANCES),
            "methods": ["collocation"],
            "repeat": 5,
        },
        {"instances": ["ur5_line"], "methods": ["collocation(warm_start=path)"], "repeat": 5},
        {"instances": _LINES + list(JERK_INSTANCES), "methods": ["ruckig"], "repeat": 5},
    ],
}

FAMILY = Family(
    name="min_time",
    doc=__doc__.split("\n\n")[0],
    params=PARAMS,
    build=build,
    methods=METHODS,
    evaluate=evaluate,
    metrics=METRICS,
    instances=INSTANCES,
    suites=SUITES,
    validate=validate,
    generate=generate,
    report="problems.min_time.report",
    primary=PRIMARY,
    solved_doc=SOLVED_DOC,
    meets_task_doc=MEETS_TASK_DOC,
    describe=limits_summary,
    extra_backends=tuple(
        ExtraBackend(name, "toppra", probe) for name, probe in toppra_backend.backend_probes()
    )
    + tuple(ExtraBackend(name, "socp", socp_probe(mod)) for name, mod in SOCP_BACKENDS.items())
    + (
        ExtraBackend("drake", "peer", drake_method.probe),
        ExtraBackend("ruckig", "peer", ruckig_method.probe),
    ),
)
