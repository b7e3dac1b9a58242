"""A tiny trajbench plugin: a QP backend (quadprog called directly), an NLP backend (casadi's
ipopt with the plugin's own options), a family (box-bounded least squares, judged against
scipy's lsq_linear) and a robot (a 3R arm from a DH table)."""

from __future__ import annotations

import numpy as np

from bench.backends.base import BackendInfo, package_version
from bench.backends.qp import QP, QPBackend, RawResult, primal_dual_residuals
from bench.registry import Family, Method, Metric, Outcome, Param
from bench.settings import SETTINGS_TOL


class DemoQuadprog(QPBackend):
    """quadprog's dual active set through its own API: min ½xᵀPx − aᵀx s.t. Cᵀx ≥ b."""

    name = "demo:quadprog"

    def _solve(self, qp: QP, initvals) -> RawResult:
        from time import perf_counter

        import quadprog

        n = qp.n
        cols, rhs, kinds = [], [], []  # equalities first (meq of them)
        for M, v, sign, kind in ((qp.A, qp.b, 1.0, "eq"), (qp.G, qp.h, -1.0, "G")):
            if M is not None and len(M):
                cols.append(sign * M.T)
                rhs.append(sign * v)
                kinds += [kind] * len(v)
        for v, sign, kind in ((qp.lb, 1.0, "lb"), (qp.ub, -1.0, "ub")):
            if v is not None:
                fin = np.flatnonzero(np.isfinite(v))
                cols.append(sign * np.eye(n)[:, fin])
                rhs.append(sign * v[fin])
                kinds += [(kind, i) for i in fin]
        C = np.hstack(cols) if cols else None  # quadprog takes no empty constraint block
        b = np.concatenate(rhs) if rhs else None
        meq = sum(k == "eq" for k in kinds)
        t0 = perf_counter()
        x, _, _, it, lam, _ = quadprog.solve_qp(qp.P, -qp.q, C, b, meq)
        t = perf_counter() - t0
        kinds_arr = np.array([k if isinstance(k, str) else k[0] for k in kinds])
        y = -lam[kinds_arr == "eq"] if qp.A is not None else None
        z = lam[kinds_arr == "G"] if qp.G is not None else None
        z_box = None
        if qp.lb is not None or qp.ub is not None:
            z_box = np.zeros(n)
            for k, l in zip(kinds, lam):
                if not isinstance(k, str):
                    z_box[k[1]] += l if k[0] == "ub" else -l
        return x, True, "optimal", int(it[0]), t, y, z, z_box


def _demo_ipopt(settings="default", time_limit=None, options=None):
    """casadi's ipopt through the suite's NLP backend, with this plugin's options on top."""
    from bench.backends.nlp import NLPBackend

    nb = NLPBackend(
        "ipopt", settings, time_limit, {"ipopt": {"mu_strategy": "adaptive"}, **(options or {})}
    )
    nb.name = "demo:ipopt"
    return nb


def register() -> list[BackendInfo]:
    nlp = BackendInfo("demo:ipopt", "nlp", True, "casadi ipopt (demo options)", "", _demo_ipopt)
    try:
        import quadprog  # noqa: F401
    except ImportError as e:
        return [BackendInfo("demo:quadprog", "qp", False, "", f"quadprog missing: {e}"), nlp]
    return [
        nlp,
        BackendInfo(
            "demo:quadprog",
            "qp",
            True,
            f"quadprog {package_version('quadprog')}",
            "",
            lambda settings="default", time_limit=None: DemoQuadprog(settings, time_limit),
        ),
    ]


# ---------------------------------------------------------------- family demo_lsq


def build(params: dict) -> dict:
    """A seeded box-bounded least-squares problem and its reference answer (scipy)."""
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(params["seed"])
    m, n = params["rows"], params["cols"]
    R, s = rng.normal(size=(m, n)), rng.normal(size=m) * 3.0
    lb, ub = -np.ones(n), np.ones(n)
    ref = lsq_linear(R, s, bounds=(lb, ub), method="bvls", tol=1e-14)
    return {"R": R, "s": s, "lb": lb, "ub": ub, "x_ref": ref.x}


def prepare_qp(ctx):
    from bench.backends import make_qp
    from bench.backends.qp import ls_to_qp

    inst = ctx.instance
    backend = make_qp(ctx.backend, ctx.settings, ctx.time_limit)
    qp = ls_to_qp(inst["R"], inst["s"], lb=inst["lb"], ub=inst["ub"])
    return lambda: (qp, backend.solve(qp, residuals=False))


def prepare_nlp(ctx):
    """The same problem as an NLP (casadi expression) on any NLP backend; the answer's bound
    multipliers are the QP's box duals (casadi's sign: positive at an upper bound)."""
    import casadi as ca

    from bench.backends.nlp import nlp_backend
    from bench.backends.qp import QPResult, ls_to_qp

    inst = ctx.instance
    qp = ls_to_qp(inst["R"], inst["s"], lb=inst["lb"], ub=inst["ub"])
    x = ca.SX.sym("x", qp.n)
    nb = nlp_backend(ctx.backend, ctx.settings, ctx.time_limit)
    handle = nb.build(
        {"x": x, "f": 0.5 * ca.dot(x, ca.mtimes(ca.DM(qp.P), x)) + ca.dot(ca.DM(qp.q), x)}
    )

    def solve():
        r = nb.solve(handle, np.zeros(qp.n), qp.lb, qp.ub)
        res = QPResult(r.x, r.found, r.status, r.iterations, r.solve_time_s, r.call_time_s)
        res.z_box = r.lam_x
        return qp, res

    return solve


def evaluate(ctx, output) -> Outcome:
    qp, res = output
    tol = SETTINGS_TOL[ctx.settings]
    if not res.found or res.x is None:
        return Outcome("failed", False, res.status, res.iterations, message="no answer")
    rp, rd, gap = primal_dual_residuals(qp, res.x, res.y, res.z, res.z_box)
    err = float(np.abs(res.x - ctx.instance["x_ref"]).max())
    solved = bool(max(rp, rd, gap) <= tol)
    meets = bool(err <= 1e-6)
    return Outcome(
        "ok",
        solved and meets,
        res.status,
        res.iterations,
        objective=float(0.5 * res.x @ qp.P @ res.x + qp.q @ res.x),
        metrics={"x_error": err, "residual": max(rp, rd, gap)},
        solved=solved,
        meets_task=meets,
    )


FAMILY = Family(
    name="demo_lsq",
    doc="Family ``demo_lsq``: box-bounded least squares (a plugin's family, for the tests).",
    params=(
        Param("rows", "int", 8, "rows of R", min=1),
        Param("cols", "int", 5, "unknowns", min=1),
        Param("seed", "int", 0, "RNG seed"),
    ),
    build=build,
    methods=(
        Method(name="qp", prepare=prepare_qp, backends=("qp",), default_backend="demo:quadprog"),
        Method(name="nlp", prepare=prepare_nlp, backends=("nlp",), default_backend="demo:ipopt"),
    ),
    evaluate=evaluate,
    metrics=(
        Metric("x_error", "", "lower", "distance to scipy's answer"),
        Metric("residual", "", "lower", "largest KKT residual"),
    ),
    instances={"lsq_8x5": {}, "lsq_20x12": {"rows": 20, "cols": 12, "seed": 1}},
    suites={
        "quick": [
            {
                "instances": ["lsq_8x5"],
                "methods": ["qp"],
                "backends": ["demo:quadprog", "direct:daqp"],
            },
            {"instances": ["lsq_8x5"], "methods": ["nlp"], "backends": ["demo:ipopt"]},
        ]
    },
    primary="x_error",
    solved_doc="the KKT residuals re-measured by the suite are within the preset's tolerance",
    meets_task_doc="the answer is within 1e-6 of scipy's bvls answer",
)


# ---------------------------------------------------------------- robot demo_arm3


def demo_arm3():
    """A spatial 3R arm from a standard DH table (no dynamics)."""
    from problems.robots import load_robot

    robot = load_robot(
        {
            "name": "demo_arm3_table",  # the definition; the plugin robot is demo_arm3
            "dh": [[0.0, 1.5708, 0.3, 0.0], [0.4, 0.0, 0.0, 0.0], [0.35, 0.0, 0.0, 0.0]],
            "joints": "RRR",
            "q_limits": [[-3.0, 3.0], [-2.0, 2.0], [-2.5, 2.5]],
            "qd_max": [2.0, 2.0, 3.0],
        }
    )
    robot.name = "demo_arm3"  # the entry point's name (the table's may not reuse it)
    return robot
