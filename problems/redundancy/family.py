"""Family ``redundancy``: a redundant arm (task dimension r < n) tracks an end-effector path and
spends its spare freedom on manipulability w = sqrt(det(J Jᵀ)) (seed §2.4, eqs 2.64–2.76).

Methods: ``pinv`` (minimum norm, 2.71, with closed-loop error feedback), ``gradient_projection``
(2.75 with the analytic ∇w), ``qp`` (one QP per step with joint velocity bounds and position
limits as velocity dampers, warm-started; slack variant for infeasible steps), ``qp_tube`` (one
QP per step: dead-beat tracking in a tube of the tolerance, one-step position bounds, a
look-ahead second-order model of w, compiled kinematics; qp_tube.py), ``nlp_path`` (one casadi
NLP over the path, executed by interpolation and judged on the control grid: the whole-path
yardstick) and the peer ``pink``.

Every step-wise method integrates q_{k+1} = q_k + Δt q̇_k on the path's own time grid; the suite
re-measures tracking error, manipulability and both limits from the returned q trajectory.
"""

from bench.registry import Family, Method
from bench.suites import QUICK_QP, QUICK_TIMING_REPEAT
from problems.redundancy.evaluate import MEETS_TASK_DOC, METRICS, SOLVED_DOC, evaluate
from problems.redundancy.instance import INSTANCES, PARAMS, build, validate
from problems.redundancy.nlp import NLP_PARAMS, prepare_nlp_path
from problems.redundancy.pink_peer import PINK_PARAMS, prepare_pink
from problems.redundancy.qp import QP_PARAMS, prepare_qp
from problems.redundancy.qp_tube import TUBE_PARAMS, prepare_qp_tube
from problems.redundancy.resolved_rate import (
    GP_PARAMS,
    prepare_gradient_projection,
    prepare_pinv,
)

METHODS = (
    Method(
        name="pinv",
        prepare=prepare_pinv,
        doc="minimum-norm q̇ = J⁺(ẋd + K e) (seed 2.71), no limits",
    ),
    Method(
        name="gradient_projection",
        prepare=prepare_gradient_projection,
        doc="q̇ = J⁺v + k_w (1 − J⁺J) ∇w (seed 2.75 for the criterion −w), analytic ∇w, no limits",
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
        doc="per-step QP: max the rate of w over a look-ahead h (concave second-order model) "
        "− ‖q̇‖²/2k_w, dead-beat tracking within a tube of the tolerance (drift fed "
        "forward), one-step position bounds; compiled kinematics, a daqp.Model updated "
        "step to step on direct:daqp",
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
#: the quality–cost fronts: each method at points of the parameter that trades manipulability
#: against tracking and limits (the instance's k_w is the default point of gp and qp)
_GP_FRONT = [f"gradient_projection(k_w={k})" for k in (0.3, 3, 30, 300)]
_QP_FRONT = [f"qp(k_w={k})" for k in (100, 1000, 10000)]
_TUBE_FRONT = [
    f"qp_tube(k_w={k},tube={t},horizon={h})"
    for k in (1000, 10000)
    for t in (0.5, 0.9)
    for h in (0, 0.2)
]
_PINK_FRONT = ["pink(cost=0.01,rate=1)", "pink(cost=0.01,rate=10)", "pink(cost=0.1,rate=0.1)"]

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
        # the whole-path yardstick first: its cases are the longest (up to ~40 s on a pose
        # instance), so that the workers do not end on them
        {"instances": _ALL, "methods": ["nlp_path"], "backends": ["casadi:ipopt"], "repeat": 1},
        {"instances": _ALL, "methods": ["pinv", "gradient_projection"], "repeat": 3},
        {"instances": _ALL, "methods": _GP_FRONT, "repeat": 1},
        {"instances": _ALL, "methods": ["qp"], "backends": _FAST_QP, "repeat": 1},
        {"instances": _ALL, "methods": _QP_FRONT, "backends": ["direct:daqp"], "repeat": 1},
        {"instances": _SMALL, "methods": ["qp"], "repeat": 1},  # every available QP backend
        {
            "instances": _ALL,
            "methods": ["qp_tube", *_TUBE_FRONT],
            "backends": ["direct:daqp"],
            "repeat": 3,
        },
        {  # like for like with pink's interface
            "instances": _ALL,
            "methods": ["qp_tube", "qp_tube(k_w=10000,tube=0.9)"],
            "backends": ["qpsolvers:daqp"],
            "repeat": 3,
        },
        {"instances": _ALL, "methods": ["pink"], "backends": ["qpsolvers:daqp"], "repeat": 3},
        {  # the cold-started row (as pink was called before issue 13 §4), for comparison
            "instances": _ALL,
            "methods": ["pink(warm_start=false)"],
            "backends": ["qpsolvers:daqp"],
            "repeat": 1,
        },
        {
            "instances": _ALL,
            "methods": [*_PINK_FRONT, "pink(secondary=posture)"],
            "backends": ["qpsolvers:daqp"],
            "repeat": 1,
        },
        {  # daqp's 1e-6 default tolerance is on pink's Δq = q̇Δt: up to 1e-3 rad/s at 1 ms
            "instances": _ALL,
            "methods": ["pink", *_PINK_FRONT],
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
    report="problems.redundancy.report",
    primary="w_gain_vs_pinv_pct",
    solved_doc=SOLVED_DOC,
    meets_task_doc=MEETS_TASK_DOC,
)
