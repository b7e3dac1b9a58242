"""Family ``synthesis``: four-bar function generators (seed §4.6, eqs 4.55–4.74).

Find the Freudenstein parameters k of a planar four-bar whose output angle φ follows a
prescribed function of the input angle ψ: exact synthesis for three pairs (4.62, 4.65),
least squares on the design error e = Tk − b (4.66–4.73) through normal equations, QR, SVD
and bounded QPs, and NLPs that minimise the structural error φ(ψ_k; k) − φ̄_k itself (RMS or
maximum), with φ from the line–circle intersection of 4.74, subject to the linkage assembling
over the whole input range.  Every design is judged by the same re-measurement (evaluate).
"""

from bench.registry import Family, Method
from bench.suites import QUICK_QP, QUICK_TIMING_REPEAT
from problems.synthesis.evaluate import METRICS, evaluate
from problems.synthesis.exact import prepare_exact
from problems.synthesis.instance import INSTANCES, PARAMS, build, validate
from problems.synthesis.least_squares import (
    QP_LS_PARAMS,
    prepare_normal_equations,
    prepare_qp_ls,
    prepare_qr,
    prepare_svd,
)
from problems.synthesis.nlp import (
    NLP_BACKENDS,
    NLP_PARAMS,
    prepare_nlp_minimax,
    prepare_nlp_structural,
)

METHODS = (
    Method(
        name="exact",
        prepare=prepare_exact,
        doc="m = 3: closed form k = H/Δ (4.65), checked against the numeric solve of 4.62",
    ),
    Method(
        name="normal_equations",
        prepare=prepare_normal_equations,
        doc="least squares by the normal equations TᵀTk = Tᵀb (4.71)",
    ),
    Method(
        name="qr",
        prepare=prepare_qr,
        doc="least squares by QR of T",
    ),
    Method(
        name="svd",
        prepare=prepare_svd,
        doc="least squares by the generalised inverse T† via SVD (4.72–4.73)",
    ),
    Method(
        name="qp_ls",
        prepare=prepare_qp_ls,
        backends=("qp",),
        default_backend="direct:daqp",
        doc="bounded least squares ½‖Tk − b‖² with k2, k3 > 0 (links finite: |k| in [0.01, 100]) "
        "through the backend's least-squares entry",
        params=QP_LS_PARAMS,
    ),
    Method(
        name="nlp_structural",
        prepare=prepare_nlp_structural,
        backends=NLP_BACKENDS,
        default_backend="casadi:ipopt",
        doc="minimise the RMS structural error (φ from 4.74 on the start's branch) from the LS "
        "answer, assembling over the whole input range",
        params=NLP_PARAMS,
    ),
    Method(
        name="nlp_minimax",
        prepare=prepare_nlp_minimax,
        backends=NLP_BACKENDS,
        default_backend="casadi:ipopt",
        doc="minimise the largest structural error (epigraph min t, |e_k| ≤ t) from the LS "
        "answer, assembling over the whole input range",
        params=NLP_PARAMS,
    ),
)

_EXACT = [n for n in INSTANCES if n.endswith("_m3")]
_M50 = [n for n in INSTANCES if n.endswith("_m50")] + ["crank_rocker_pairs"]

SUITES = {
    "quick": [
        {"instances": ["log10_m3", "sin_m3"], "methods": ["exact"]},
        {
            "instances": ["sin_m10", "crank_rocker_pairs"],
            "methods": ["normal_equations", "qr", "svd"],
        },
        {
            "instances": ["crank_rocker_pairs", "sin_m10"],
            "methods": ["qp_ls"],
            "backends": QUICK_QP,
            "repeat": QUICK_TIMING_REPEAT,
        },
        {
            "instances": ["sin_m10", "log10_m50"],
            "methods": ["nlp_structural", "nlp_minimax"],
            "repeat": QUICK_TIMING_REPEAT,
        },
    ],
    "nightly": [
        {"instances": _EXACT, "methods": ["exact"], "repeat": 5},
        {
            "instances": list(INSTANCES),
            "methods": ["normal_equations", "qr", "svd", "qp_ls", "nlp_structural", "nlp_minimax"],
            "repeat": 5,
        },
        {
            "instances": _M50,
            "methods": ["qp_ls(orientation=auto)", "nlp_minimax(mu_min_deg=30)"],
            "repeat": 5,
        },
    ],
}

FAMILY = Family(
    name="synthesis",
    doc=__doc__.split("\n\n")[0],
    params=PARAMS,
    build=build,
    methods=METHODS,
    evaluate=evaluate,
    metrics=METRICS,
    instances=INSTANCES,
    suites=SUITES,
    validate=validate,
    report="problems.synthesis.report",
    primary="structural_error_max_deg",
    solved_doc="the method solved the problem it poses, re-measured at the preset's tolerance ε: "
    "least squares and qp_ls — residuals (stationarity; for qp_ls the QP's primal, dual and gap "
    "residuals from the backend's multipliers) ≤ ε and the cost within the bound a KKT point at "
    "ε may have of the instance's exact least-squares optimum (rational arithmetic, cached per "
    "instance); exact — ‖Tk − b‖∞ ≤ ε(‖T‖∞‖k‖∞ + ‖b‖∞); NLPs — the returned design feasible "
    "within ε and stationary within ε (multipliers fitted by NNLS on the constraints within √ε "
    "of their bounds)",
    meets_task_doc="the linkage assembles over the whole input range and every task point is "
    "reached with a largest structural error ≤ the instance's tolerance_deg",
)
