"""ik_tracking: DLS → J⁻¹ as k → 0, the planar 3R near its shoulder singularity against references
derived here (docs/references.md, "Damped least squares near a singularity"), suite checks."""

import itertools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bench.case import run_inline
from problems.ik.common import chiaverini_damping, nakamura_damping
from problems.ik.tracking.family import FAMILY
from problems.ik.tracking.instance import build
from problems.ik.tracking.inverses import dls_inverse
from problems.robots import load_robot

# ---- the planar 3R shoulder case (unit links, task (x, y, φ), φ = 0): the wrist point (joint 3's
# origin) runs along y = ε from x = −L/2 at v = 0.25 m/s; the references below use their own FK and
# Jacobian of the arm (sums of cos/sin of the cumulative angles), never the suite's kinematics.
V = 0.25


def _fk3(q: np.ndarray) -> np.ndarray:
    a = np.cumsum(q)
    return np.array([np.cos(a).sum(), np.sin(a).sum(), a[-1]])


def _jac3(q: np.ndarray) -> np.ndarray:
    a = np.cumsum(q)
    return np.array(
        [
            [-np.sin(a[i:]).sum() for i in range(3)],
            [np.cos(a[i:]).sum() for i in range(3)],
            [1.0] * 3,
        ]
    )


def pinv_peak_closed_form(eps: float, half_length: float = 0.5) -> float:
    """Peak max_i |q̇_i| of exact tracking (what J⁻¹ computes as Δt → 0), in closed form: the 2R
    wrist in polar form r = 2 cos(q₂/2), θ = q₁ + q₂/2 on the line y = ε, x = vt gives
    θ̇ = vε/r², q̇₂ = −ṙ/√(1 − r²/4) with ṙ = xv/r, q̇₁ = θ̇ − q̇₂/2, q̇₃ = −(q̇₁ + q̇₂) (φ fixed);
    at x = 0, |q̇₁| = |q̇₃| = v/ε (§2.3.4's v/ε law). Evaluated on a fine grid of x."""
    x = np.linspace(-half_length, half_length, 200_001)
    r2 = x * x + eps * eps
    q2d = -(x * V / np.sqrt(r2)) / np.sqrt(1.0 - r2 / 4.0)
    q1d = V * eps / r2 - q2d / 2.0
    return float(np.abs(np.c_[q1d, q2d, q1d + q2d]).max())


def dls_continuous(eps: float, k: float = 0.05, gain: float = 20.0) -> tuple[float, float]:
    """(peak max_i |q̇_i|, max position error) of the continuous-time closed-loop DLS (5.16–5.17,
    q̇ = (JᵀJ + k²1)⁻¹Jᵀ(ẋ_d + G e)) from the same start, integrated by scipy's DOP853 at
    rtol 1e-8: an independent integrator and kinematics for the suite's Euler loop at Δt = 1 ms."""
    x0 = -0.5
    rw = math.hypot(x0, eps)
    q2 = math.acos((rw * rw - 2.0) / 2.0)
    q1 = math.atan2(eps, x0) - math.atan2(math.sin(q2), 1.0 + math.cos(q2))

    def xd(t):
        return np.array([x0 + V * t + 1.0, eps, 0.0])

    def f(t, q):
        e = xd(t) - _fk3(q)
        J = _jac3(q)
        return np.linalg.solve(J.T @ J + k * k * np.eye(3), J.T @ (np.array([V, 0, 0]) + gain * e))

    ts = np.linspace(0.0, 4.0, 4001)
    sol = solve_ivp(
        f, (0, 4), [q1, q2, -q1 - q2], t_eval=ts, method="DOP853", rtol=1e-8, atol=1e-10
    )
    assert sol.success
    Q = sol.y.T
    peak = max(float(np.abs(f(t, q)).max()) for t, q in zip(ts, Q))
    err = max(float(np.linalg.norm((xd(t) - _fk3(q))[:2])) for t, q in zip(ts, Q))
    return peak, err


def _row(inst, method, **kw):
    res = run_inline("ik_tracking", inst, method, **kw)
    assert res.row["status"] in ("ok", "failed"), res.row
    return res


def test_dls_tends_to_jacobian_inverse_away_from_singularities():
    r = load_robot("puma560")
    rng = np.random.default_rng(3)
    used = 0
    for _ in range(5):
        q = r.random_q(rng, margin=0.2)
        J = r.jacobian(q)
        if np.linalg.svd(J, compute_uv=False)[-1] < 0.05:
            continue
        used += 1
        u = rng.normal(size=6)
        ref = np.linalg.solve(J, u)
        errs = [np.linalg.norm(dls_inverse(J, u, k) - ref) for k in (1e-1, 1e-2, 1e-3, 1e-4)]
        assert errs[-1] < 1e-4 * np.linalg.norm(ref)
        assert errs[-1] < 1e-3 * errs[1]  # O(k²) convergence
        assert all(a > b for a, b in itertools.pairwise(errs))  # monotone as k -> 0
    assert used >= 3  # the draws near a singularity left out, not all of them


def test_dls_k_small_whole_run_matches_jacobian_inverse():
    ji = _row("puma560_wrist", "jacobian_inverse", overrides={"eps": 0.05, "duration": 0.3})
    dl = _row("puma560_wrist", "dls(k=0.00001)", overrides={"eps": 0.05, "duration": 0.3})
    assert abs(ji.row["qd_peak"] - dl.row["qd_peak"]) < 1e-3 * ji.row["qd_peak"]


@pytest.mark.parametrize("eps", [0.1, 0.01, 0.001])
def test_planar3r_jacobian_inverse_peak_is_the_closed_form(eps):
    # J⁻¹ tracks exactly; its peak joint speed is v/ε (1 + O(ε)). The Euler loop turns the arm by
    # up to vΔt/ε rad per step: at ε = 0.001 and Δt = 1 ms that is 0.25 rad and the discrete peak
    # is 326 rad/s, 30 % above the continuous law, so ε = 0.001 runs at Δt = 0.1 ms (2.5 %)
    over = {"dt": 1e-4, "duration": 0.4} if eps < 0.005 else {}
    ji = _row(f"planar3r_shoulder_e{eps:g}", "jacobian_inverse", overrides=over).row
    ref = pinv_peak_closed_form(eps, half_length=0.5 if not over else 0.05)
    assert abs(ref * eps / V - 1.0) < 1e-3  # the closed form is the v/ε law at its peak
    assert abs(ji["qd_peak"] / ref - 1.0) < (0.03 if over else 0.015), (ji["qd_peak"], ref)
    assert ji["track_err_max"] < 1e-3 and not ji["meets_task"]  # exact, but far too fast


@pytest.mark.parametrize("eps", [0.1, 0.01, 0.001])
def test_planar3r_dls_matches_the_continuous_closed_loop(eps):
    # the suite's DLS (k = 0.05, G = 20, Δt = 1 ms) against the same law integrated by DOP853;
    # the values (2.48, 1.27, 0.258 rad/s; 6.08, 7.39, 0.718 mm) are docs/references.md's table
    peak, err = dls_continuous(eps)
    dl = _row(f"planar3r_shoulder_e{eps:g}", "dls").row
    assert abs(dl["qd_peak"] / peak - 1.0) < 0.01, (dl["qd_peak"], peak)
    assert abs(dl["track_err_max"] / err - 1.0) < 0.01, (dl["track_err_max"], err)
    assert dl["qd_peak"] < 3.0  # bounded where J⁻¹ needs v/ε


def test_geometry_passes_at_eps_from_the_base():
    inst = build(FAMILY.resolve_params({"eps": 0.01}, "t"))
    r = inst.robot
    wrist = np.array([r.link_positions(q)[3, :2] for q in [inst.q0]])  # joint-3 origin at start
    assert np.isclose(wrist[0, 1], 0.01, atol=1e-9)
    assert np.allclose(inst.p[:, 1], 0.01) and np.isclose(inst.p[1, 0] - inst.p[0, 0], 0.25e-3)


def test_success_needs_speed_within_limits_and_series_present():
    res = _row("puma560_wrist", "jacobian_inverse")
    assert not res.row["success"] and res.row["qd_limit_ratio"] > 1
    res2 = _row("puma560_wrist", "dls")
    assert res2.row["success"] and res2.row["qd_limit_ratio"] <= 1
    for key in (
        "t",
        "ts/qd",
        "ts/qd_norm",
        "ts/sigma_min",
        "ts/track_err",
        "path3d/desired",
        "path3d/actual",
        "skeleton3d",
    ):
        assert key in res2.series
    assert res2.series["skeleton3d"].shape[0] <= 201


def test_qp_respects_velocity_bounds():
    res = _row("planar3r_shoulder_e0.1", "qp", backend="direct:daqp", overrides={"duration": 2.5})
    assert res.row["qd_limit_ratio"] <= 1 + 1e-6
    assert res.row["qp_call_time_s"] >= res.row["qp_solver_time_s"] > 0


def test_damping_schedules():
    assert chiaverini_damping(0.2, 0.1, 0.05) == 0.0
    assert np.isclose(chiaverini_damping(0.0, 0.1, 0.05), 0.05)
    assert np.isclose(chiaverini_damping(0.05, 0.1, 0.05) ** 2, 0.75 * 0.05**2)
    assert nakamura_damping(0.2, 0.1, 0.05) == 0.0
    assert np.isclose(nakamura_damping(0.05, 0.1, 0.05), 0.05 * 0.25)


def test_validate_rejects_wrong_robot():
    from bench.registry import InputError

    with pytest.raises(InputError):
        FAMILY.resolve_params({"path": "wrist", "robot": "planar3r"}, "t")


@pytest.mark.parametrize("method", ["jacobian_inverse", "dls", "dls_adaptive", "qp"])
def test_meets_task_needs_every_sample_inside_the_joint_range(method, monkeypatch):
    """issue 25 §2, for every method: a run that meets the task (puma560 at 5 ms) stops
    meeting it when its q passes a joint's upper limit by 0.01 rad (the limit lowered to
    0.01 below the run's highest wrist angle; path and speeds unchanged), and meets it again
    when the instance's tol_limit allows 0.02 — re-measured from the returned q."""
    from tests.test_verdicts import outcome

    o, ctx, out = outcome("ik_tracking", "puma560_wrist_dt5ms", method)
    assert o.meets_task and o.metrics["pos_limit_violation"] == 0.0
    r = ctx.instance.robot
    q_max = r.q_max.copy()
    q_max[4] = out.q[:, 4].max() - 0.01
    monkeypatch.setattr(r, "q_max", q_max)
    bad = FAMILY.evaluate(ctx, out)
    assert bad.metrics["pos_limit_violation"] == pytest.approx(0.01, rel=1e-6)
    assert bad.metrics["track_err_max"] == o.metrics["track_err_max"]
    assert not bad.meets_task and not bad.success and "position limit exceeded" in bad.message
    ctx.params = {**ctx.params, "tol_limit": 0.02}
    assert FAMILY.evaluate(ctx, out).meets_task
