"""Family ``ik_tracking``: closed-loop IK along a Cartesian path that passes near or through a
singularity (seed §5.6.1, eqs 5.14–5.17; singularities §2.3.4).

Each step (Euler, as in 5.6.1): e = x_d − x(q) (angle-axis orientation error), u = ẋ_d + G e,
q̇ = J^#(q) u, q ← q + q̇ Δt, with J^# the method's inverse (J⁻¹ / J⁺, DLS, adaptive DLS, or a
QP with joint-velocity bounds).  Position limits are not enforced (the planar shoulder case
needs q₂ ≈ π).  The suite re-measures the error from FK of the integrated q.  The paths are
described in :mod:`problems.ik.tracking.instance`.
"""

from bench.registry import Family, Method
from bench.suites import QUICK_QP, QUICK_TIMING_REPEAT
from problems.ik.tracking.evaluate import METRICS, evaluate
from problems.ik.tracking.instance import INSTANCES, PARAMS, build, validate
from problems.ik.tracking.inverses import (
    ADAPTIVE_PARAMS,
    DLS_PARAMS,
    prepare_dls,
    prepare_dls_adaptive,
    prepare_jacobian_inverse,
)
from problems.ik.tracking.qp import QP_PARAMS, prepare_qp

METHODS = (
    Method(
        name="jacobian_inverse",
        prepare=prepare_jacobian_inverse,
        doc="eq. 5.15: q̇ = J⁻¹(ẋ_d + Ge) (J⁺ when J is not square)",
    ),
    Method(
        name="dls",
        prepare=prepare_dls,
        doc="eqs. 5.16–5.17: q̇ = (JᵀJ + k²1)⁻¹Jᵀ(ẋ_d + Ge), constant k",
        params=DLS_PARAMS,
    ),
    Method(
        name="dls_adaptive",
        prepare=prepare_dls_adaptive,
        doc="DLS with damping raised near singularities: Chiaverini (σ_min) or Nakamura (w)",
        params=ADAPTIVE_PARAMS,
    ),
    Method(
        name="qp",
        prepare=prepare_qp,
        backends=("qp",),
        default_backend="direct:daqp",
        doc="the DLS objective with joint velocity bounds, one QP per step",
        params=QP_PARAMS,
    ),
)

_PLANAR = ["planar3r_shoulder_e0.1", "planar3r_shoulder_e0.01", "planar3r_shoulder_e0.001"]
SUITES = {
    "quick": [  # the 5 ms step: a fifth of the steps, so that the QP backends run 3 repeats
        {
            "instances": ["planar3r_shoulder_e0.01_dt5ms"],
            "methods": [
                "jacobian_inverse",
                "dls",
                "dls(k=0.01)",
                "dls_adaptive",
                "dls_adaptive(schedule=nakamura)",
            ],
        },
        {
            "instances": ["planar3r_shoulder_e0.01_dt5ms"],
            "methods": ["qp"],
            "backends": QUICK_QP,
            "repeat": QUICK_TIMING_REPEAT,
        },
    ],
    "nightly": [
        {
            "instances": _PLANAR + ["puma560_wrist", "ur5_boundary"],
            "methods": [
                "jacobian_inverse",
                "dls(k=0.01)",
                "dls",
                "dls(k=0.1)",
                "dls_adaptive",
                "dls_adaptive(schedule=nakamura)",
            ],
            "repeat": 5,
        },
        {
            "instances": ["planar3r_shoulder_e0.01_dt5ms", "puma560_wrist_dt5ms"],
            "methods": ["qp"],
            "repeat": 5,
        },
        {
            "instances": ["planar3r_shoulder_e0.01", "puma560_wrist"],
            "methods": ["qp"],
            "backends": ["direct:daqp", "direct:proxqp", "qpsolvers:daqp"],
            "repeat": 5,
        },
    ],
}

FAMILY = Family(
    name="ik_tracking",
    doc=__doc__.split("\n\n")[0],
    params=PARAMS,
    build=build,
    methods=METHODS,
    evaluate=evaluate,
    metrics=METRICS,
    instances=INSTANCES,
    suites=SUITES,
    validate=validate,
    report="problems.ik.tracking.report",
    primary="qd_limit_ratio",
    solved_doc="the integrated state stayed finite and every step's q̇ solves the step problem "
    "the method poses, at the preset's tolerance ε: J⁻¹ and DLS — relative backward error of "
    "J q̇ = u or (JᵀJ + λ1) q̇ = Jᵀu ≤ ε (λ recomputed by the method's schedule); qp — no "
    "failed step and ‖q̇ − q̇*‖∞ ≤ √n ε / λ_min(JᵀJ + k²1) from each step QP's exact optimum "
    "(bounded-variable least squares, KKT checked)",
    meets_task_doc="the tool stays within tol_pos / tol_rot of the path at every sample (FK of "
    "the integrated q) and no joint speed exceeds its limit",
)
