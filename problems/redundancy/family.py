"""Family ``redundancy``: a redundant arm (task dimension r < n) tracks an end-effector path and
spends its spare freedom on manipulability w = sqrt(det(J Jᵀ)) (seed §2.4, eqs 2.64–2.76).

Methods: ``pinv`` (minimum norm, 2.71, with closed-loop error feedback), ``gradient_projection``
(2.75 with the analytic ∇w), ``qp`` (one QP per step with joint velocity bounds and position
limits as velocity dampers, warm-started; slack variant for infeasible steps), ``qp_tube`` (one
QP per step: dead-beat tracking in a tube of the tolerance re-linearised at the step's own
velocity, one-step position bounds, a self-motion explorer that leaves a local maximum of w
for a better ridge, compiled kinematics; qp_tube.py, explore.py), ``nlp_path`` (one casadi
NLP over the path, executed by interpolation and judged on the control grid: the whole-path
yardstick) and the peer ``pink``.

Instances describe the task only (robot, path, limits, tolerances); every method's default
gains are scale-free, normalised by the instance's own scales (scales.py; each Param says
how). ``generate`` (generate.py) draws held-out instances on any robot that can run the
family.

Every step-wise method integrates q_{k+1} = q_k + Δt q̇_k on the path's own time grid; the suite
re-measures tracking error, manipulability and both limits from the returned q trajectory.
"""

from bench.registry import Family, Method
from bench.suites import QUICK_QP, QUICK_TIMING_REPEAT
from problems.redundancy.evaluate import MEETS_TASK_DOC, METRICS, SOLVED_DOC, evaluate
from problems.redundancy.generate import generate
from problems.redundancy.instance import INSTANCES, PARAMS, build, validate
from problems.redundancy.nlp import NLP_PARAMS, prepare_nlp_path
from problems.redundancy.pink_peer import PINK_PARAMS, prepare_pink
from problems.redundancy.qp import QP_PARAMS, prepare_qp
from problems.redundancy.qp_tube import TUBE_PARAMS, prepare_qp_tube
from problems.redundancy.resolved_rate import (
    GP_PARAMS,
    PINV_PARAMS,
    prepare_gradient_projection,
    prepare_pinv,
)

METHODS = (
    Method(
        name="pinv",
        prepare=prepare_pinv,
        doc="minimum-norm q̇ = J⁺(ẋd + K e) (seed 2.71), no limits",
        params=PINV_PARAMS,
    ),
    Method(
        name="gradient_projection",
        prepare=prepare_gradient_projection,
        doc="q̇ = J⁺v + k_w (1 − J⁺J) ∇w (seed 2.75 for the criterion −w), analytic ∇w, "
        "scale-free k_w, no limits",
        params=GP_PARAMS,
    ),
    Method(
        name="qp",
        prepare=prepare_qp,
        backends=("qp",),
        default_backend="direct:daqp",
        doc="per-step QP: min ½‖q̇‖² − k_w∇wᵀq̇, J q̇ = v, velocity bounds + position "
        "dampers (Haviland & Corke 2020), slack variant, warm start",
        params=QP_PARAMS,
    ),
    Method(
        name="qp_tube",
        prepare=prepare_qp_tube,
        backends=("direct:daqp", "qp"),
        default_backend="direct:daqp",
        doc="per-step QP: max k_w∇wᵀq̇ − ‖q̇‖²/2 (scale-free k_w), dead-beat tracking within "
        "a tube of the tolerance (drift fed forward, re-linearised at the step's velocity), "
        "one-step position bounds, a self-motion explorer with transits to a better ridge; "
        "compiled kinematics, a daqp.Model updated step to step on direct:daqp",
        params=TUBE_PARAMS,
    ),
    Method(
        name="nlp_path",
        prepare=prepare_nlp_path,
        backends=("casadi:ipopt", "casadi:sqpmethod"),
        default_backend="casadi:ipopt",
        doc="one NLP over ≤ 400 knots of the path, executed by linear interpolation: max the "
        "mean of w s.t. a tracking box inside the tolerance at every knot and interior check "
        "point, position limits, |q_{k+1} − q_k| ≤ q̇max Δt; judged on the control grid",
        params=NLP_PARAMS,
    ),
    Method(
        name="pink",
        prepare=prepare_pink,
        backends=("qpsolvers:daqp", "qpsolvers:quadprog", "qpsolvers:proxqp", "qpsolvers:osqp"),
        default_backend="qpsolvers:daqp",
        doc="pink.solve_ik: FrameTask + ManipulabilityTask (or PostureTask), "
        "ConfigurationLimit + VelocityLimit",
        params=PINK_PARAMS,
        peer=True,
        requires=("pink",),
    ),
)

_ALL = list(INSTANCES)
#: fast QP backends for the per-instance sweep; every backend runs on the two small instances
_FAST_QP = [
    "direct:daqp",
    "qpsolvers:daqp",
    "direct:quadprog",
    "direct:piqp",
    "casadi:daqp",
    "casadi:qpoases",
]
_SMALL = ["planar3r_line", "panda_line_coarse"]
#: the quality–cost fronts: every method with a manipulability gain at the same number of
#: points per instance — its default and these FRONT_POINTS, on the backend its default runs
#: on, at the default preset — so that the report's best point per method on an instance is
#: chosen with the same chance for each (issue 24 §5); the scale-free gains of the Params
FRONTS = {
    "gradient_projection": [f"gradient_projection(gain={g})" for g in (0.25, 0.5, 2, 4)],
    "qp": [f"qp(gain={g})" for g in (0.5, 1, 4, 8)],
    "qp_tube": [f"qp_tube(gain={g})" for g in (3, 10, 100, 300)],
    "pink": [f"pink(cost={c})" for c in (1e-5, 1e-4, 1e-2, 1e-1)],
}
FRONT_POINTS = 4
assert all(len(v) == FRONT_POINTS for v in FRONTS.values())

SUITES = {
    "quick": [
        {
            "instances": ["planar3r_line", "panda_line_coarse"],
            "methods": ["pinv", "gradient_projection"],
        },
        {"instances": ["planar3r_line"], "methods": ["qp"], "backends": ["direct:daqp"]},
        {  # qpsolvers:daqp: like for like with pink's interface; the timed backend comparison
            "instances": ["panda_line_coarse"],
            "methods": ["qp"],
            "backends": [*QUICK_QP, "qpsolvers:daqp"],
            "repeat": QUICK_TIMING_REPEAT,
        },
        {
            "instances": ["planar3r_line", "panda_line_coarse"],
            "methods": ["qp_tube"],
            "backends": ["direct:daqp", "qpsolvers:daqp"],
            "repeat": QUICK_TIMING_REPEAT,
        },
        {
            "instances": ["planar3r_line"],
            "methods": ["nlp_path(knots=30)"],
            "backends": ["casadi:ipopt"],
        },
        {"instances": ["panda_line_coarse"], "methods": ["pink"], "backends": ["qpsolvers:daqp"]},
    ],
    "nightly": [
        # the whole-path yardstick first: its cases are the longest, so that the workers do
        # not end on them
        {"instances": _ALL, "methods": ["nlp_path"], "backends": ["casadi:ipopt"], "repeat": 1},
        {"instances": _ALL, "methods": ["pinv", "gradient_projection"], "repeat": 3},
        {"instances": _ALL, "methods": FRONTS["gradient_projection"], "repeat": 1},
        {"instances": _ALL, "methods": ["qp"], "backends": _FAST_QP, "repeat": 1},
        {"instances": _ALL, "methods": FRONTS["qp"], "backends": ["direct:daqp"], "repeat": 1},
        {"instances": _SMALL, "methods": ["qp"], "repeat": 1},  # every available QP backend
        {"instances": _ALL, "methods": ["qp_tube"], "backends": ["direct:daqp"], "repeat": 3},
        {
            "instances": _ALL,
            "methods": FRONTS["qp_tube"],
            "backends": ["direct:daqp"],
            "repeat": 1,
        },
        {  # like for like with pink's interface
            "instances": _ALL,
            "methods": ["qp_tube"],
            "backends": ["qpsolvers:daqp"],
            "repeat": 3,
        },
        {"instances": _ALL, "methods": ["pink"], "backends": ["qpsolvers:daqp"], "repeat": 3},
        {"instances": _ALL, "methods": FRONTS["pink"], "backends": ["qpsolvers:daqp"], "repeat": 1},
        {  # daqp's 1e-6 default tolerance is on pink's Δq = q̇Δt: up to 1e-3 rad/s at 1 ms
            "instances": _ALL,
            "methods": ["pink"],
            "backends": ["qpsolvers:daqp"],
            "settings": ["high_accuracy"],
            "repeat": 1,
        },
        {"instances": _SMALL, "methods": ["pink"], "repeat": 1},  # pink's four solvers
        # casadi:sqpmethod (qrqp) is not in the nightly: on the tube NLP (inequalities at every
        # point) it stops with Search_Direction_Becomes_Too_Small after 20-70 s, planar3r too
    ],
}

FAMILY = Family(
    name="redundancy",
    doc=__doc__.splitlines()[0],
    params=PARAMS,
    build=build,
    methods=METHODS,
    evaluate=evaluate,
    metrics=METRICS,
    instances=INSTANCES,
    suites=SUITES,
    validate=validate,
    generate=generate,
    report="problems.redundancy.report",
    primary="w_gain_vs_pinv_pct",
    solved_doc=SOLVED_DOC,
    meets_task_doc=MEETS_TASK_DOC,
)
