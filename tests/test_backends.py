"""Every available QP/NLP backend on small problems with known solutions, per preset.

Success is judged here, from x and the duals (bench.backends.qp.primal_dual_residuals), not
from the solver's flag.  A solver that genuinely cannot meet a preset on a problem is listed
in KNOWN_MISSES and recorded as xfail with the reason, never by loosening the check.
"""

from __future__ import annotations

import numpy as np
import pytest

from bench.backends import backend_table
from bench.backends.nlp import nlp_backend, nlp_backend_names
from bench.backends.qp import (
    QP,
    QPBackend,
    primal_dual_residuals,
    qp_backend,
    qp_backend_names,
)
from bench.settings import (
    PRESETS,
    SETTINGS_TOL,
    SOLVER_SETTINGS,
    solver_options,
    time_limit_options,
)

#: solution error allowed, as a multiple of the preset's residual tolerance (λ_min(P) ≥ 1 in
#: every problem below, so |x − x*| is of the order of the residuals)
X_FACTOR = 10.0


# --------------------------------------------------------------------------- test set


def _unconstrained() -> tuple[QP, np.ndarray]:
    P = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    q = np.array([1.0, -2.0, 0.5])
    return QP(P, q), np.linalg.solve(P, -q)


def _equality() -> tuple[QP, np.ndarray]:
    P = np.array(
        [[4.0, 1.0, 0.0, 0.0], [1.0, 3.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.3], [0.0, 0.0, 0.3, 1.5]]
    )
    q = np.array([1.0, -1.0, 0.5, 0.2])
    A = np.array([[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, 0.0, 2.0]])
    b = np.array([1.0, 0.5])
    kkt = np.block([[P, A.T], [A, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.concatenate((-q, b)))  # closed-form KKT
    return QP(P, q, A=A, b=b), sol[:4]


def _box() -> tuple[QP, np.ndarray]:
    p = np.array([1.0, 2.0, 3.0, 4.0])
    q = np.array([-3.0, 1.0, -0.3, 8.0])
    lb, ub = np.array([-1.0, -1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0, 1.0])
    return QP(np.diag(p), q, lb=lb, ub=ub), np.clip(-q / p, lb, ub)  # separable


def _inequality() -> tuple[QP, np.ndarray]:
    # projection of c onto {aᵀx ≤ β}: first row active, second inactive
    c = np.array([1.0, 2.0, 0.5])
    a, beta = np.array([1.0, 1.0, 1.0]), 1.0
    G = np.vstack((a, [1.0, -1.0, 0.0]))
    h = np.array([beta, 5.0])
    x = c - (a @ c - beta) / (a @ a) * a
    return QP(np.eye(3), -c, G=G, h=h), x


def _infeasible() -> QP:
    return QP(
        np.eye(2), np.ones(2), G=np.array([[1.0, 0.0], [-1.0, 0.0]]), h=np.array([0.0, -1.0])
    )  # x₀ ≤ 0 and x₀ ≥ 1


PROBLEMS = {
    "unconstrained": _unconstrained,
    "equality": _equality,
    "box": _box,
    "inequality": _inequality,
}

#: (backend, preset, problem) -> reason: the misses observed on this machine, each listed
#: (no wildcards: a new problem or preset is tested, not excused).  Every entry is a strict
#: xfail (pyproject ``xfail_strict``) raising AssertionError from the checks below, so an entry
#: that starts passing fails the suite and must be removed.
_ADMM_DEFAULT = "first-order solver at its own default tolerance (≈1e-3..1e-5) misses 1e-6"
_PROXQP_DEFAULT = "proxqp default eps_abs=1e-5, duality gap unchecked"
_HIGHS_QP = (
    "HiGHS QP: primal feasibility tolerance has no effect on QPs (HiGHS#996); x error ≈2e-8..1e-7"
)
_ALL = ("unconstrained", "equality", "box", "inequality")
_WITH_BOUNDS = ("box", "inequality")


def _misses(backend: str, presets, problems, reason: str) -> dict[tuple[str, str, str], str]:
    presets = (presets,) if isinstance(presets, str) else presets
    return {(backend, s, p): reason for s in presets for p in problems}


KNOWN_MISSES: dict[tuple[str, str, str], str] = {
    **_misses("qpsolvers:osqp", "default", _ALL, "osqp " + _ADMM_DEFAULT),
    **_misses("direct:osqp", "default", _ALL, "osqp " + _ADMM_DEFAULT),
    **_misses("casadi:osqp", "default", _ALL, "osqp " + _ADMM_DEFAULT),
    # proxqp's default solves the equality-constrained QP (no inequality duals to converge)
    **_misses("qpsolvers:proxqp", "default", ("unconstrained", *_WITH_BOUNDS), _PROXQP_DEFAULT),
    **_misses("direct:proxqp", "default", ("unconstrained", *_WITH_BOUNDS), _PROXQP_DEFAULT),
    **_misses("casadi:proxqp", "default", ("unconstrained", "box"), _PROXQP_DEFAULT),
    **_misses(
        "casadi:proxqp",
        PRESETS,
        ("inequality",),
        "casadi's proxqp interface: duality gap not controlled (gap 1.6e-2 at 1e-3, x error "
        "6e-6 at 1e-9)",
    ),
    **_misses(
        "casadi:proxqp", "high_accuracy", ("box",), "casadi's proxqp interface: gap 2.7e-9 > 1e-9"
    ),  # fmt: skip
    **_misses("qpsolvers:qpalm", "default", _WITH_BOUNDS, "qpalm " + _ADMM_DEFAULT),
    **_misses("qpsolvers:scs", "default", _WITH_BOUNDS, "scs " + _ADMM_DEFAULT),
    **_misses(
        "qpsolvers:ecos",
        PRESETS,
        _ALL,
        "ecos solves qpsolvers' SOCP reformulation; x accurate to ≈1e-5 and duals of the QP "
        "not controlled by its tolerances",
    ),
    ("qpsolvers:ecos", "high_accuracy", "least_squares"): "ecos solves qpsolvers' SOCP "
    "reformulation of the least-squares problem: x error 5.4e-6 > 1e-6, dual residual 5.9e-5",
    **_misses(
        "qpsolvers:cvxopt",
        ("low_accuracy", "high_accuracy"),
        ("box",),
        "cvxopt duality gap on box QP above the preset (4.0e-3 at 1e-3, 4.05e-9 at 1e-9)",
    ),
    **_misses("qpsolvers:highs", "high_accuracy", _ALL, _HIGHS_QP),
    **_misses("casadi:highs", "high_accuracy", _ALL, _HIGHS_QP),
    **_misses(
        "casadi:ipqp",
        PRESETS,
        ("equality",),
        "casadi ipqp: LDL zero pivots on equality-constrained KKT, returns non-finite x with "
        "'success'",
    ),
    **_misses(
        "casadi:superscs",
        PRESETS,
        _ALL,
        "casadi superscs: wrong x (err 0.12-0.17) with success on equality- and "
        "inequality-constrained QPs; residuals just above the preset on the others",
    ),
}

#: backends that do not report infeasibility on the test problem, with the reason
NO_INFEASIBILITY_DETECTION: dict[str, str] = {}


def _known(backend: str, preset: str, problem: str) -> str | None:
    return KNOWN_MISSES.get((backend, preset, problem))


def _xfail(reason: str):
    return pytest.mark.xfail(reason=reason, raises=AssertionError, strict=True)


QP_NAMES = qp_backend_names()


def _case_params():
    for name in QP_NAMES:
        for preset in PRESETS:
            for prob in PROBLEMS:
                reason = _known(name, preset, prob)
                marks = [_xfail(reason)] if reason else []
                yield pytest.param(name, preset, prob, marks=marks, id=f"{name}-{preset}-{prob}")


@pytest.fixture(scope="module")
def backends():
    cache: dict[tuple[str, str], QPBackend] = {}

    def get(name: str, preset: str) -> QPBackend:
        if (name, preset) not in cache:
            cache[(name, preset)] = qp_backend(name, preset)
        return cache[(name, preset)]

    return get


@pytest.mark.parametrize("name,preset,problem", list(_case_params()))
def test_qp_known_solution(backends, name, preset, problem):
    qp, x_star = PROBLEMS[problem]()
    tol = SETTINGS_TOL[preset]
    res = backends(name, preset).solve(qp)
    assert res.found, f"{name} [{preset}] on {problem}: {res.status}"
    err = float(np.abs(res.x - x_star).max())
    assert err <= X_FACTOR * tol, f"|x − x*|∞ = {err:.2e} > {X_FACTOR * tol:.0e}"
    assert res.primal_residual <= tol, f"primal residual {res.primal_residual:.2e}"
    assert res.dual_residual <= tol, f"dual residual {res.dual_residual:.2e}"
    assert res.duality_gap <= tol, f"duality gap {res.duality_gap:.2e}"
    assert res.call_time_s >= res.solve_time_s * 0.5 >= 0.0


@pytest.mark.parametrize("name", QP_NAMES)
def test_qp_least_squares(backends, name, request):
    rng = np.random.default_rng(3)
    R = rng.standard_normal((8, 3)) + 2.0 * np.eye(8, 3)
    s = rng.standard_normal(8)
    x_star = np.linalg.lstsq(R, s, rcond=None)[0]
    tol = SETTINGS_TOL["high_accuracy"]
    reason = _known(name, "high_accuracy", "least_squares")
    if reason:  # runs the checks: a miss that stops happening fails (strict)
        request.applymarker(_xfail(reason))
    res = backends(name, "high_accuracy").solve_ls(R, s)
    assert res.found, res.status
    assert np.abs(res.x - x_star).max() <= 1e-6  # LS conditioning: κ(RᵀR) ≈ 10
    assert res.dual_residual <= 1e3 * tol


@pytest.mark.parametrize("name", QP_NAMES)
def test_qp_infeasible(backends, name, request):
    if name in NO_INFEASIBILITY_DETECTION:  # a strict xfail: a solver that learns it fails
        request.applymarker(_xfail(NO_INFEASIBILITY_DETECTION[name]))
    res = backends(name, "default").solve(_infeasible())
    assert not res.found, f"{name} reported {res.status!r} on an infeasible QP"


# --------------------------------------------------------------------------- interface


def test_unknown_backend_is_one_clear_value_error():
    with pytest.raises(ValueError, match="available: "):
        qp_backend("qpsolvers:no_such_solver")
    with pytest.raises(ValueError):
        nlp_backend("casadi:no_such_solver")


def test_backend_table_lists_everything():
    rows = [b.row() for b in backend_table() if b.kind in ("qp", "nlp")]
    names = {r["name"] for r in rows}
    assert {
        "direct:daqp",
        "direct:proxqp",
        "direct:osqp",
        "direct:quadprog",
        "direct:piqp",
        "direct:clarabel",
        "casadi:ipopt",
    } <= names
    for r in rows:
        assert set(r) == {"name", "kind", "available", "version", "reason"}
        assert r["kind"] in ("qp", "nlp")
        assert r["available"] or r["reason"]


def test_residuals_match_qpsolvers_solution():
    qpsolvers = pytest.importorskip("qpsolvers")
    qp, _ = _equality()
    P, q, A, b = qp.P, qp.q, qp.A, qp.b
    lb, ub = -np.ones(4), np.ones(4)
    G, h = np.ones((1, 4)), np.array([2.0])
    problem = qpsolvers.Problem(P, q, G, h, A, b, lb, ub)
    sol = qpsolvers.solve_problem(problem, solver="quadprog")
    sol.x = sol.x + 1e-4  # make the residuals nonzero
    got = primal_dual_residuals(QP(P, q, G, h, A, b, lb, ub), sol.x, sol.y, sol.z, sol.z_box)
    want = (sol.primal_residual(), sol.dual_residual(), sol.duality_gap())
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    assert np.isnan(primal_dual_residuals(QP(P, q, A=A, b=b), sol.x, None, None, None)[1])


def test_solver_failure_is_a_result_not_an_exception():
    qp = QP(np.diag([1.0, -1.0]), np.zeros(2))  # indefinite: quadprog raises inside
    res = qp_backend("direct:quadprog").solve(qp)
    assert not res.found and res.status

    class NanBackend(QPBackend):
        name = "test:nan"

        def _solve(self, qp, initvals):
            return np.full(qp.n, np.nan), True, "ok", 1, 0.0, None, None, None

    res = NanBackend().solve(_unconstrained()[0])
    assert not res.found and "non-finite" in res.status


def test_direct_warm_start_and_reuse():
    """Cached solver objects (same dimensions, new data) still give the right answer."""
    qp1, x1 = _equality()
    qp2 = QP(qp1.P + np.eye(4), qp1.q - 1.0, A=qp1.A, b=qp1.b + 0.2)
    kkt = np.block([[qp2.P, qp2.A.T], [qp2.A, np.zeros((2, 2))]])
    x2 = np.linalg.solve(kkt, np.concatenate((-qp2.q, qp2.b)))[:4]
    for name in (n for n in QP_NAMES if n.startswith("direct:")):
        be = qp_backend(name, "high_accuracy")
        r1 = be.solve(qp1)
        r2 = be.solve(qp2, initvals=r1.x)
        assert np.abs(r2.x - x2).max() <= 1e-7, name
        assert np.abs(be.solve(qp1).x - x1).max() <= 1e-7, name


def _same_shape_sequence() -> list[QP]:
    """QPs of one shape (5 variables, 2 equalities, 2 inequalities, box) with different data,
    and between them a zero of P and of A turned nonzero and an upper bound turned infinite:
    what per-shape caching in a backend has to notice."""
    rng = np.random.default_rng(11)
    out = []
    for k in range(3):
        M = rng.standard_normal((5, 5))
        P = M @ M.T + np.eye(5)
        A = rng.standard_normal((2, 5))
        G = rng.standard_normal((2, 5))
        if k == 0:
            P[0, 3] = P[3, 0] = 0.0
            A[1, 2] = 0.0
        x_feas = rng.uniform(-0.4, 0.4, 5)
        h = G @ x_feas + np.array([0.0, 0.3])
        lb, ub = -0.5 * np.ones(5), 0.5 * np.ones(5)
        if k == 2:
            ub[1] = np.inf
        q = 4.0 * rng.standard_normal(5)
        out.append(QP(P, q, G=G, h=h, A=A, b=A @ x_feas, lb=lb, ub=ub))
    return out


@pytest.mark.parametrize("name", [n for n in QP_NAMES if n.startswith("direct:")])
def test_direct_cached_shape_never_answers_a_previous_qp(name):
    """Different QPs of one shape in sequence on one backend object (kept solver, buffers,
    patterns): each answer is that QP's, to the preset's tolerance, and stays so."""
    preset = "high_accuracy"
    tol = SETTINGS_TOL[preset]
    qps = _same_shape_sequence()
    x_ref = [qp_backend("direct:quadprog", preset).solve(qp).x for qp in qps]  # fresh objects
    order = [0, 1, 0, 2, 1, 2, 0]
    be = qp_backend(name, preset)
    results = []
    for step, i in enumerate(order):
        init = results[-1][1].x if step % 2 and results else None  # warm starts too
        res = be.solve(qps[i], initvals=init)
        assert res.found, f"{name} step {step} (qp {i}): {res.status}"
        err = float(np.abs(res.x - x_ref[i]).max())
        assert err <= X_FACTOR * tol, f"{name} step {step} (qp {i}): |x − x*|∞ = {err:.1e}"
        assert res.primal_residual <= tol, f"{name} step {step}: primal {res.primal_residual}"
        assert res.dual_residual <= tol, f"{name} step {step}: dual {res.dual_residual}"
        assert res.duality_gap <= tol, f"{name} step {step}: gap {res.duality_gap}"
        results.append((i, res, res.x.copy()))
    for i, res, x_then in results:  # returned arrays are not the solver's reused memory
        np.testing.assert_array_equal(res.x, x_then)


def test_settings_table_covers_every_backend_and_preset():
    for name in QP_NAMES + nlp_backend_names():
        key = name.split(":", 1)[1] if name.startswith(("qpsolvers:", "direct:")) else name
        assert key in SOLVER_SETTINGS, key
        assert set(SOLVER_SETTINGS[key]) == set(PRESETS)
        for preset in PRESETS:
            solver_options(key, preset)
    assert SETTINGS_TOL["low_accuracy"] == 1e-3 and SETTINGS_TOL["high_accuracy"] == 1e-9
    assert time_limit_options("casadi:ipopt", 2.0) == {"ipopt": {"max_wall_time": 2.0}}
    assert time_limit_options("quadprog", 2.0) == {}
    with pytest.raises(ValueError):
        solver_options("osqp", "ultra")


# --------------------------------------------------------------------------- NLP


ROSENBROCK_DISK = np.array([0.7864151541684, 0.6176983125233])  # min Rosenbrock s.t. ‖x‖ ≤ 1


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("name", nlp_backend_names())
def test_nlp_rosenbrock_with_constraint(name, preset):
    ca = pytest.importorskip("casadi")
    x = ca.SX.sym("x", 2)
    nlp = {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2, "g": x[0] ** 2 + x[1] ** 2}
    be = nlp_backend(name, preset)
    res = be.solve(be.build(nlp), [0.5, 0.5], lbg=-np.inf, ubg=1.0)
    assert res.found, f"{name} [{preset}]: {res.status}"
    tol = 1e-2 if preset == "low_accuracy" else 1e-5
    assert np.abs(res.x - ROSENBROCK_DISK).max() <= tol
    assert res.x @ res.x <= 1.0 + max(SETTINGS_TOL[preset], 1e-8)  # g from x: bonmin's g is nan
    assert res.call_time_s > 0
