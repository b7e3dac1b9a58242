"""Family ``ik_targets``: point-to-point IK on seeded random reachable poses (seed §2.2.2, 5.6.1).

Targets are FK of random configurations within the joint limits, so every target is
reachable.  Every method gets the same targets, the same initial guess per target and the
same list of random restart configurations (all drawn at build time from ``seed``), the same
tolerance and the same iteration budget per attempt.  An attempt that converges outside the
joint limits is first wrapped (revolute joints shifted by 2π into their range, the pose is
unchanged) and otherwise rejected: the method moves on to the next restart.

Success of a target is judged here, not by the solver: FK of the returned q within
``tolerance`` (position in m, orientation angle in rad), q inside the joint limits, and the
answer within the time budget per pose (TRAC-IK's timeout, for every method).
Per-target times are ``perf_counter_ns`` around each target's solve inside ``solve()``.
Planar arms are solved on the task (x, y, φ) (error and Jacobian rows x, y, ω_z).
"""

from bench.registry import ExtraBackend, Family, Method
from bench.suites import QUICK_QP, QUICK_TIMING_REPEAT
from problems.ik import codegen
from problems.ik.targets import rtb_peer, tracik_peer
from problems.ik.targets.evaluate import DETAIL, METRICS, evaluate
from problems.ik.targets.instance import (
    INSTANCES,
    PARAMS,
    ROBOTS,
    TRACIK_ROBOTS,
    build,
    validate,
)
from problems.ik.targets.lm import LM_PARAMS, prepare_lm
from problems.ik.targets.newton import DLS_PARAMS, prepare_dls, prepare_newton_pinv
from problems.ik.targets.nlp import prepare_nlp
from problems.ik.targets.qp import QP_PARAMS, prepare_qp
from problems.ik.targets.rtb_peer import RTB_PARAMS, prepare_rtb_ik_lm
from problems.ik.targets.tracik_peer import TRACIK_PARAMS, prepare_tracik

METHODS = (
    Method(
        name="newton_pinv",
        prepare=prepare_newton_pinv,
        doc="Newton–Raphson with the pseudo-inverse: δ = J⁺ e",
    ),
    Method(
        name="dls",
        prepare=prepare_dls,
        doc="damped least squares, constant λ: δ = (JᵀJ + λ²1)⁻¹Jᵀe (seed 5.17)",
        params=DLS_PARAMS,
    ),
    Method(
        name="lm",
        prepare=prepare_lm,
        backends=("numpy", codegen.BACKEND),
        default_backend="numpy",
        doc="Levenberg–Marquardt, angle-axis pose error scaled by the robot's reach, damping "
        "schedule (Wampler constant, Chan λ = kE, Sugihara λ = E + k), joint limits by a "
        "one-pass active set, an attempt given up when it stalls; backend casadi:codegen runs "
        "the same algorithm compiled to C",
        params=LM_PARAMS,
    ),
    Method(
        name="qp",
        prepare=prepare_qp,
        backends=("qp",),
        default_backend="direct:daqp",
        doc="each step a QP: min ½‖Jδ−e‖² + ½λ‖δ‖² with the joint limits (λ = kE)",
        params=QP_PARAMS,
    ),
    Method(
        name="nlp",
        prepare=prepare_nlp,
        backends=("casadi:ipopt",),
        default_backend="casadi:ipopt",
        doc="casadi NLP: min ‖Δp‖² + ½‖ΔR‖²_F with joint bounds, target as parameter",
    ),
    Method(
        name="rtb_ik_lm",
        prepare=prepare_rtb_ik_lm,
        backends=(rtb_peer.BACKEND,),
        default_backend=rtb_peer.BACKEND,
        doc="peer: roboticstoolbox-python C++ ik_LM on the same kinematics, ilimit = "
        "max_iter + 1, restarts inside C++ (slimit) or from the suite's configurations",
        params=RTB_PARAMS,
        peer=True,
        requires=("roboticstoolbox",),
    ),
    Method(
        name="tracik",
        prepare=prepare_tracik,
        backends=(tracik_peer.BACKEND,),
        default_backend=tracik_peer.BACKEND,
        doc="peer: TRAC-IK (KDL Newton and NLopt SLSQP in two threads, random restarts "
        "until the timeout = time_budget) through pytracik, on the robot's URDF chain",
        params=TRACIK_PARAMS,
        peer=True,
        requires=("pytracik",),
    ),
)

_BIG = [f"{r}_1000" for r in ("puma560", "panda", "ur5", "iiwa14")]
SUITES = {
    "quick": [
        {
            "instances": ["planar3r_100"],
            "methods": ["newton_pinv", "dls", "lm", "lm(schedule=sugihara)", "rtb_ik_lm"],
            "backends": ["numpy", rtb_peer.BACKEND],
        },
        {
            "instances": ["panda_100"],
            "methods": ["lm(schedule=sugihara)", "rtb_ik_lm"],
            "backends": ["numpy", rtb_peer.BACKEND],
        },
        {  # the timed backend comparisons
            "instances": ["panda_100"],
            "methods": ["lm"],
            "backends": ["numpy", codegen.BACKEND],
            "repeat": QUICK_TIMING_REPEAT,
        },
        {"instances": ["panda_100"], "methods": ["tracik"], "backends": [tracik_peer.BACKEND]},
        {
            "instances": ["panda_100"],
            "methods": ["qp"],
            "backends": QUICK_QP,
            "repeat": QUICK_TIMING_REPEAT,
        },
        {
            "instances": ["ur5_100"],
            "methods": ["nlp", "lm"],
            "backends": ["casadi:ipopt", "numpy"],
        },
    ],
    # nightly budget (issue 17): ik_targets ≤ 4 min with --workers 2; the repeats are set per
    # selection by what a case costs (a failing target costs its whole 5 ms time budget)
    "nightly": [
        {
            "instances": _BIG + ["planar3r_1000"],
            "methods": [
                "lm",
                "lm(schedule=wampler)",
                "lm(schedule=sugihara)",
                "rtb_ik_lm",
                "rtb_ik_lm(restarts=python)",
            ],
            "repeat": 3,
        },
        # the baselines that fail many targets (each costs the 5 ms budget): one repeat
        {"instances": _BIG + ["planar3r_1000"], "methods": ["newton_pinv", "dls"], "repeat": 1},
        {"instances": _BIG, "methods": ["tracik"], "repeat": 3},
        # TRAC-IK against our best on 10,000 targets per robot at the suite's tolerance
        # (issue 13); the same at TRAC-IK's eps 1e-5 (instances *_10000_eps1e5) runs on demand:
        # trajbench run --family ik_targets --instance panda_10000_eps1e5 ... --executor serial
        {
            "instances": [f"{r}_10000" for r in TRACIK_ROBOTS],
            "methods": ["lm", "tracik", "rtb_ik_lm"],
            "backends": [codegen.BACKEND, tracik_peer.BACKEND, rtb_peer.BACKEND],
            "repeat": 1,
        },
        # the rtb comparison on one stop test (rtb's combined E < ½·min(tol)² on both sides)
        {
            "instances": [f"{r}_1000_combined" for r in TRACIK_ROBOTS],
            "methods": ["lm", "rtb_ik_lm", "rtb_ik_lm(restarts=python)"],
            "backends": ["numpy", codegen.BACKEND, rtb_peer.BACKEND],
            "repeat": 3,
        },
        # the solve types that use the whole timeout on every target: 100 targets
        {
            "instances": [f"{r}_100" for r in TRACIK_ROBOTS],
            "methods": ["tracik(solve_type=Distance)", "tracik(solve_type=Manip1)"],
            "repeat": 1,
        },
        # every QP backend on 20 targets (slow or inexact QP solvers exhaust the restart
        # budget on failing targets); the fast ones on 100
        {"instances": ["panda_20", "puma560_20"], "methods": ["qp"], "repeat": 1},
        {
            "instances": ["panda_100", "puma560_100"],
            "methods": ["qp"],
            "backends": ["direct:daqp", "direct:proxqp", "qpsolvers:daqp"],
            "repeat": 3,
        },
        {"instances": [f"{r}_100" for r in ROBOTS], "methods": ["nlp"], "repeat": 2},
    ],
}

FAMILY = Family(
    name="ik_targets",
    doc=__doc__.split("\n\n")[0],
    params=PARAMS,
    build=build,
    methods=METHODS,
    evaluate=evaluate,
    metrics=METRICS,
    instances=INSTANCES,
    suites=SUITES,
    validate=validate,
    tables=(DETAIL,),
    report="problems.ik.targets.report",
    primary="success_rate",
    solved_doc="every target the method claims to have solved is reached: FK of its answer "
    "within the instance's position and orientation tolerance and inside the joint limits "
    "(a method that claims a pose it did not reach has not solved its problem)",
    meets_task_doc="the share of targets reached within the time budget per pose (FK within "
    "tolerance, inside the joint limits, claimed or not, and the target's time from its start "
    "to the answer ≤ time_budget, for every method) is at least the instance's pass_rate; an "
    "answer after the budget is counted in reached_late, not as a success",
    extra_backends=(
        ExtraBackend(rtb_peer.BACKEND, "peer", rtb_peer.probe),
        ExtraBackend(codegen.BACKEND, "codegen", codegen.probe),
        ExtraBackend(tracik_peer.BACKEND, "peer", tracik_peer.probe),
    ),
)
