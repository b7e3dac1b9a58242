"""Family synthesis: four-bar function generators (seed §4.6, issue 6).

References are independent of the code under test: numpy.linalg.lstsq / solve, scipy's
fsolve on the loop closure 4.55, scipy's lsq_linear for bounded least squares, scipy's
least_squares and SLSQP for the structural NLPs, and link lengths re-measured on the drawn
linkage.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import fsolve, least_squares, lsq_linear, minimize

from bench.case import run_inline
from bench.registry import Ctx, InputError, get_family
from problems.synthesis import fourbar as fb
from problems.synthesis import instance as syn
from problems.synthesis.least_squares import qp_bounds

FAM = get_family("synthesis")
CLASSIC_M3 = [f"{f}_m3" for f in syn.CLASSIC]


def _task(name: str, **over):
    params = FAM.resolve_params({**FAM.instances.get(name, {}), **over}, name)
    return FAM.build(params)


def _k(row) -> np.ndarray:
    return np.array([row["k1"], row["k2"], row["k3"]], float)


# ------------------------------------------------------------------------------ exact synthesis


@pytest.mark.parametrize("inst", CLASSIC_M3)
def test_exact_reproduces_its_three_pairs_and_equals_numeric_solve(inst):
    row = run_inline("synthesis", inst, "exact").row
    task = _task(inst)
    assert row["m"] == 3
    # every pair satisfies 4.60, i.e. lies on one of the two assembly branches ...
    k = _k(row)
    e = np.minimum(*(np.abs(fb.structural_error(k, task.psi, task.phi, b)) for b in (1, -1)))
    assert np.degrees(e).max() < 1e-9
    # ... and on one branch (structural error ~0) except for x² on [0, 1], whose third
    # precision point lies on the other branch beside its dead zone (a branch defect)
    if inst == "square_m3":
        assert "branch defect: 1 of 3" in row["message"]
        assert row["structural_error_max_deg"] > 1.0
    else:
        assert row["structural_error_max_deg"] < 1e-9
    k_num = np.linalg.solve(task.T, task.b)  # the numeric solve of 4.62
    np.testing.assert_allclose(_k(row), k_num, rtol=0, atol=1e-12)
    assert "max|Δk|" in row["message"]
    assert row["design_error"] < 1e-12


def test_exact_closed_form_recovers_a_known_linkage():
    a = (1.0, 0.4, 1.2, 0.9)
    k_true = fb.k_from_lengths(a)
    psi = np.radians([40.0, 90.0, 140.0])
    phi = fb.output_angle(k_true, psi, +1)
    k, delta = fb.exact_closed_form(psi, phi)
    assert abs(delta) > 1e-3
    np.testing.assert_allclose(k, k_true, atol=1e-12)
    np.testing.assert_allclose(fb.lengths_from_k(k), a, atol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(50):  # random triples: 4.65 equals numpy's solve of 4.62
        psi, phi = rng.uniform(0, 2 * np.pi, 3), rng.uniform(0, 2 * np.pi, 3)
        T, b = fb.synthesis_matrix(psi, phi)
        if np.linalg.cond(T) > 1e6:
            continue
        np.testing.assert_allclose(
            fb.exact_closed_form(psi, phi)[0], np.linalg.solve(T, b), rtol=1e-8, atol=1e-8
        )


def test_exact_success_when_it_assembles():
    row = run_inline("synthesis", "exp_m3", "exact").row
    assert row["status"] == "ok" and row["success"] and row["assembles"]


# ------------------------------------------------------------------------------ least squares


@pytest.mark.parametrize(
    "inst",
    ["log10_m10", "sin_m50", "square_m200", "exp_m50", "reciprocal_m10", "crank_rocker_pairs"],
)
@pytest.mark.parametrize("method", ["normal_equations", "qr", "svd"])
def test_least_squares_agree_with_lstsq(inst, method):
    task = _task(inst)
    ref = np.linalg.lstsq(task.T, task.b, rcond=None)[0]
    row = run_inline("synthesis", inst, method).row
    np.testing.assert_allclose(_k(row), ref, rtol=0, atol=1e-10)
    e0 = task.T @ ref - task.b
    assert row["design_error"] == pytest.approx(np.linalg.norm(e0) / math.sqrt(task.m), rel=1e-9)
    assert row["cond_T"] == pytest.approx(np.linalg.cond(task.T), rel=1e-9)


@pytest.mark.parametrize("backend", ["direct:daqp", "qpsolvers:quadprog", "qpsolvers:proxqp"])
def test_qp_ls_equals_ls_when_no_bound_is_active(backend):
    from bench.backends import is_available

    if not is_available(backend):
        pytest.skip(f"{backend} not available")
    ref = _k(run_inline("synthesis", "crank_rocker_pairs", "svd").row)
    row = run_inline(
        "synthesis", "crank_rocker_pairs", "qp_ls", backend=backend, settings="high_accuracy"
    ).row
    assert row["status"] == "ok", row["message"]
    assert "active bounds: none" in row["message"]
    np.testing.assert_allclose(_k(row), ref, atol=1e-7)
    # orientation=auto mounts the links along the LS answer: bounds inactive on a classic task
    ref = _k(run_inline("synthesis", "sin_m50", "svd").row)
    row = run_inline(
        "synthesis", "sin_m50", "qp_ls(orientation=auto)", backend=backend, settings="high_accuracy"
    ).row
    assert "active bounds: none" in row["message"]
    np.testing.assert_allclose(_k(row), ref, atol=1e-7)


def test_qp_ls_with_active_bound_is_the_bounded_least_squares():
    task = _task("sin_m50")
    assert task.k_lstsq[2] < 0  # the classic task's LS answer has k3 < 0
    lb, ub = qp_bounds(np.ones(3))
    ref = lsq_linear(task.T, task.b, bounds=(lb, ub), tol=1e-14, method="bvls").x
    row = run_inline("synthesis", "sin_m50", "qp_ls", backend="direct:daqp").row
    assert "k3=0.01" in row["message"]
    np.testing.assert_allclose(_k(row), ref, atol=1e-8)
    assert row["k2"] > 0 and row["k3"] > 0


# ------------------------------------------------------------------------------ output angle 4.74


@pytest.mark.parametrize("case", ["crank_rocker", "sin_ls", "square_ls"])
@pytest.mark.parametrize("branch", [1, -1])
def test_output_angle_agrees_with_loop_closure_fsolve(case, branch):
    if case == "crank_rocker":
        k = fb.k_from_lengths((1.0, 0.4, 1.2, 0.9))
        psi = np.radians(np.linspace(0, 360, 73))
    else:
        task = _task(case.split("_")[0] + "_m50")
        k = task.k_lstsq
        psi = task.psi_check[fb.assembly_margin(k, task.psi_check) > 1e-3][::20]
        psi = psi[: np.argmax(np.diff(psi) > 0.01) or len(psi)]  # one connected arc
    a = fb.lengths_from_k(k)
    phi = fb.output_angle(k, psi, branch)
    assert np.isfinite(phi).all()
    # loop closure 4.55 solved for (θ, φ) by continuation along ψ, from a perturbed guess
    A = a[1] * np.array([np.cos(psi[0]), np.sin(psi[0])])
    B = np.array([1.0, 0.0]) + a[3] * np.array([np.cos(phi[0]), np.sin(phi[0])])
    theta = math.atan2(*(B - A)[::-1])
    x = np.array([theta + 0.05, phi[0] + 0.05])
    for j, p in enumerate(psi):
        x = fsolve(lambda z, p=p: fb.loop_closure_residual(a, p, z[0], z[1]), x, xtol=1e-12)
        assert np.abs(fb.loop_closure_residual(a, p, x[0], x[1])).max() < 1e-10
        assert abs(fb.wrap(x[1] - phi[j])) < 1e-8
    # the seed's σ ± acos(d) gives the same two roots
    s1, s2 = fb.output_angles_seed(k, psi)
    other = fb.output_angle(k, psi, -branch)
    for r in (phi, other):
        assert np.all(np.minimum(np.abs(fb.wrap(r - s1)), np.abs(fb.wrap(r - s2))) < 1e-10)


def test_drawn_linkage_keeps_its_link_lengths_and_transmission_angle():
    res = run_inline("synthesis", "reciprocal_m50", "nlp_minimax")
    row, s = res.row, res.series
    J = s["skeleton3d"]
    assert J.ndim == 3 and J.shape[1:] == (4, 3) and len(s["t"]) == len(J)
    np.testing.assert_allclose(np.linalg.norm(J[:, 1] - J[:, 0], axis=1), row["a2"], rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(J[:, 2] - J[:, 1], axis=1), row["a3"], rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(J[:, 3] - J[:, 2], axis=1), row["a4"], rtol=1e-9)
    np.testing.assert_allclose(J[:, 3, :2], np.tile([1.0, 0.0], (len(J), 1)), atol=0)
    u, v = J[:, 1] - J[:, 2], J[:, 3] - J[:, 2]  # angle at B between coupler and output link
    mu = np.degrees(
        np.arccos(np.sum(u * v, 1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1))
    )
    assert row["transmission_min_deg"] <= mu.min() + 0.5
    assert row["transmission_max_deg"] >= mu.max() - 0.5
    e = s["curve2d/error_vs_psi"]
    assert e.shape[1] == 2 and np.abs(e[:, 1]).max() >= row["structural_error_max_deg"] - 1e-6


def test_lengths_and_grashof():
    a = (1.0, 0.4, 1.2, 0.9)
    np.testing.assert_allclose(fb.lengths_from_k(fb.k_from_lengths(a)), a, atol=1e-12)
    assert fb.grashof_class(a) == "crank-rocker"
    assert fb.grashof_class((0.4, 1.0, 1.2, 0.9)) == "double-crank"
    assert fb.grashof_class((1.0, 0.9, 0.4, 1.2)) == "double-rocker"
    assert fb.grashof_class((1.0, 0.9, 1.2, 0.4)) == "rocker-crank"
    assert fb.grashof_class((1.0, 1.0, 1.0, 1.0)) == "change-point"
    assert fb.grashof_class((1.0, 0.9, 2.0, 1.05)).startswith("triple-rocker")


# ------------------------------------------------------------------------------ NLPs


def _phi(k, psi, branch: int) -> np.ndarray:
    """φ from Freudenstein's equation k1 + k2 cos φ − k3 cos ψ = cos(φ − ψ) (4.55–4.57), written
    as A cos φ + B sin φ + C = 0 and solved on ``branch`` — the test's own output angle."""
    A, B, C = k[1] - np.cos(psi), -np.sin(psi), k[0] - k[2] * np.cos(psi)
    return np.arctan2(B, A) + branch * np.arccos(np.clip(-C / np.hypot(A, B), -1.0, 1.0))


def _err_deg(k, task, branch: int) -> np.ndarray:
    d = _phi(k, task.psi, branch) - task.phi
    return np.degrees(np.arctan2(np.sin(d), np.cos(d)))


def _scipy_references(task) -> tuple[np.ndarray, float, np.ndarray, float]:
    """The two structural NLPs solved by other algorithms of another library from the same LS
    start, on the start's branch, within the same box on k: the RMS by scipy's trust-region
    least squares, the maximum by SLSQP on the epigraph (min t, −t ≤ e_k ≤ t)."""
    k0 = np.array(task.k_lstsq, float)
    br = fb.best_branch(k0, task.psi, task.phi)
    lo, hi = qp_bounds(np.where(k0 < 0, -1.0, 1.0))
    x0 = np.clip(k0, lo, hi)
    ls = least_squares(
        lambda k: _err_deg(k, task, br) / math.sqrt(task.m),
        x0,
        bounds=(lo, hi),
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
    )
    rms = float(np.sqrt(np.mean(_err_deg(ls.x, task, br) ** 2)))
    cons = [
        {"type": "ineq", "fun": lambda x: x[3] - _err_deg(x[:3], task, br)},
        {"type": "ineq", "fun": lambda x: x[3] + _err_deg(x[:3], task, br)},
    ]
    mm = minimize(
        lambda x: x[3],
        np.r_[x0, np.abs(_err_deg(x0, task, br)).max()],
        method="SLSQP",
        constraints=cons,
        bounds=[*zip(lo, hi), (0.0, None)],
        options={"ftol": 1e-12, "maxiter": 500},
    )
    return ls.x, rms, mm.x[:3], float(np.abs(_err_deg(mm.x[:3], task, br)).max())


@pytest.mark.parametrize("backend", ["casadi:ipopt", "casadi:sqpmethod"])
def test_nlps_reach_the_optimum_of_an_independent_solver(backend):
    # every task whose LS start assembles: scipy's optimum there assembles with room to spare
    # (margin ≫ the NLP's 1e-3), so the assembly constraints are inactive and both must find
    # the same local optimum; the NLP's design is its own (improved) and beats the start
    checked = 0
    for inst in FAM.instances:
        task = _task(inst)
        k0 = np.array(task.k_lstsq, float)
        if task.m <= 3 or not (fb.assembly_margin(k0, task.psi_check) > 0).all():
            continue
        k_rms, rms, k_max, mx = _scipy_references(task)
        grid = np.linspace(task.psi_check[0], task.psi_check[-1], 181)
        assert fb.assembly_margin(k_rms, grid).min() > 0.05, inst
        assert fb.assembly_margin(k_max, grid).min() > 0.05, inst
        a = run_inline("synthesis", inst, "nlp_structural", backend=backend).row
        b = run_inline("synthesis", inst, "nlp_minimax", backend=backend).row
        # least squares converges tightly: both ways; SLSQP may stop a little above the optimum
        assert abs(a["structural_error_rms_deg"] - rms) <= 1e-4 * rms, (inst, a["message"], rms)
        assert b["structural_error_max_deg"] <= mx * (1 + 1e-4), (inst, b["message"], mx)
        assert b["structural_error_max_deg"] >= mx * (1 - 1e-3), (inst, b["message"], mx)
        for row in (a, b):
            assert row["improved"] is True and row["nlp_kept"] == "NLP", (inst, row["message"])
        checked += 1
    assert checked >= 10  # sin, exp, reciprocal at m = 10, 50, 200 and the crank-rocker pairs


class _WorseBackend:
    """A fake NLP backend whose every answer is far worse than its start (or not a number)."""

    def __init__(self, real, factor):
        self._real, self.plugin, self.options = real, real.plugin, real.options
        self.factor = factor

    def build(self, nlp):
        return self._real.build(nlp)

    def solve(self, h, x0, *a, **kw):
        r = self._real.solve(h, x0, *a, **kw)
        r.x = np.array(x0, float) * self.factor
        r.status = "fake"
        return r


def test_nlp_that_fails_to_improve_returns_its_start(monkeypatch):
    from problems.synthesis import nlp  # the module that calls nlp_backend

    real = nlp.nlp_backend
    monkeypatch.setattr(nlp, "nlp_backend", lambda *a, **k: _WorseBackend(real(*a, **k), 1.7))
    ls = run_inline("synthesis", "sin_m50", "normal_equations").row
    for method in ("nlp_structural", "nlp_minimax"):
        row = run_inline("synthesis", "sin_m50", method).row
        np.testing.assert_allclose(_k(row), _k(ls), atol=1e-12)
        assert "kept the LS start" in row["message"]
        # under its own name, but marked: no table may credit the NLP with the start's design
        assert row["improved"] is False and row["nlp_kept"] == "LS start"
    assert math.isnan(ls["improved"])  # not an NLP: the column is empty
    # an infeasible start and an NLP that returns nothing usable: a clear failure
    monkeypatch.setattr(nlp, "nlp_backend", lambda *a, **k: _WorseBackend(real(*a, **k), math.nan))
    row = run_inline("synthesis", "log10_m50", "nlp_minimax").row
    assert row["status"] == "failed" and "found no feasible design" in row["message"]
    assert row["improved"] is False


def test_minimum_transmission_angle_option():
    row = run_inline("synthesis", "exp_m50", "nlp_minimax(mu_min_deg=40)").row
    assert row["status"] == "ok" and row["assembles"]
    assert row["transmission_min_deg"] >= 40 - 1e-3
    assert row["transmission_max_deg"] <= 140 + 1e-3


# ------------------------------------------------------------------------------ failures


SINGULAR = {"pairs": [[30.0, 60.0], [50.0, 60.0], [70.0, 60.0]]}  # cos φ constant: rank 2


@pytest.mark.parametrize(
    "method,backend",
    [
        ("exact", None),
        ("normal_equations", None),
        ("qr", None),
        ("svd", None),
        ("qp_ls", "direct:daqp"),
        ("nlp_structural", None),
        ("nlp_minimax", None),
    ],
)
def test_singular_T_is_a_clear_failure(method, backend):
    row = run_inline("synthesis", "user", method, backend=backend, overrides=SINGULAR).row
    assert row["status"] == "failed"
    assert "singular" in row["message"]


def test_non_assembling_design_solves_its_equations_but_misses_the_task():
    # the exact design of log10_m3 meets its three equations (solved) but does not assemble
    row = run_inline("synthesis", "log10_m3", "exact").row
    assert row["status"] == "ok" and row["solved"] and not row["meets_task"]
    assert not row["success"]
    assert "does not assemble" in row["message"] and "dead zone" in row["message"]
    assert row["assembles"] is False
    row = run_inline("synthesis", "log10_m10", "exact").row
    assert row["status"] == "failed" and "m = 3" in row["message"]
    assert not row["solved"] and not row["meets_task"]
    # a k with a3² < 0 is no linkage at all (and not the least-squares answer either)
    task = _task("sin_m10")
    ctx = Ctx(FAM, "x", task, {}, FAM.methods["svd"], {}, "numpy", "default")
    out = FAM.evaluate(ctx, syn.SynthesisOutput(np.array([5.0, 1.0, 1.0])))
    assert out.status == "ok" and "a3²" in out.message
    assert out.solved is False and out.meets_task is False


@pytest.mark.parametrize(
    "over,needle",
    [
        ({"pairs": [[1.0, 2.0, 3.0]] * 3}, "psi_deg, phi_deg"),
        ({"pairs": [[1.0, 2.0]] * 2}, "at least 3"),
        ({"x_range": [2.0, 1.0]}, "x0 < x1"),
        ({"psi_range_deg": [45.0, 0.0]}, "non-zero span"),
        ({"function": "log10", "x_range": [-1.0, 1.0]}, "not finite"),
        ({"function": "nope"}, "function"),
    ],
)
def test_bad_parameters_are_input_errors(over, needle):
    with pytest.raises(InputError, match=needle):
        FAM.resolve_params(over, "instance user")
