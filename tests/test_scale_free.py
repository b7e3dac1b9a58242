"""Instances describe the task only; method defaults are relative to the instance's scales
(issue 24 §2): ik_tracking's loop gain and damping follow the task when every length of it is
scaled (the same joint motion on a planar 3R ten times smaller), min_time's grid is the
method's parameter (an instance naming one is refused, the case records the grid it used),
and a min_time case that meets the task more than 0.5 % from the best verified duration says
why."""

from __future__ import annotations

import pytest

from bench.case import run_inline
from bench.registry import InputError, get_family

Q_LIMITS = [[-3.0, 3.0], [-3.0, 3.0], [-3.0, 3.0]]


def _planar3r(a: float) -> dict:
    """A planar 3R with links of length ``a`` (a [[robot]] definition, DH)."""
    return {
        "name": f"p3r_{a:g}",
        "dh": [[a, 0.0, 0.0, 0.0]] * 3,
        "joints": "RRR",
        "q_limits": Q_LIMITS,
        "qd_max": 2.0,
    }


def _tracking(a: float, method: str):
    """A line inside the workspace, every length in units of ``a``."""
    over = {
        "robot": _planar3r(a),
        "path": "line",
        "start_q": [0.2, 1.5, -1.0],
        "direction": [1.0, 0.6, 0.0],
        "speed": 0.25 * a,
        "duration": 1.0,
        "tol_pos": 0.01 * a,
    }
    return run_inline("ik_tracking", "scaled", method, overrides=over)


@pytest.mark.parametrize("method, absolute", [("dls", "dls(k=0.5)"), ("qp", "qp(k=0.5)")])
def test_ik_tracking_defaults_follow_the_task_scale(method, absolute):
    """Lengths ×0.1 (links, speed, tolerance): the defaults give the same joint motion (the
    damping is relative to the task's length unit, the gain to its speed and tolerance), so
    the same peak joint speed and the same error in units of the tolerance; the damping of
    the old absolute default (k = 0.05 m on both: ``k=0.5`` of the smaller task's unit) misses
    the smaller task's tolerance."""
    big, small = _tracking(1.0, method).row, _tracking(0.1, method).row
    for r in (big, small):
        assert r["status"] == "ok" and r["meets_task"], r["message"]
    assert small["qd_peak"] == pytest.approx(big["qd_peak"], rel=1e-4)
    assert small["track_err_max"] / 0.001 == pytest.approx(big["track_err_max"] / 0.01, rel=1e-3)
    old = _tracking(0.1, absolute).row
    assert old["track_err_max"] > 0.001 and not old["meets_task"]


def test_min_time_grid_is_the_methods():
    fam = get_family("min_time")
    with pytest.raises(InputError, match="gridpoints"):
        fam.resolve_params(
            {"robot": "planar2r", "waypoints": [[0, 0], [1, 1]], "gridpoints": 50}, "t"
        )
    r = run_inline("min_time", "planar2r_spline", "toppra(gridpoints=50)").row
    d = run_inline("min_time", "planar2r_spline", "toppra").row
    assert (r["gridpoints"], d["gridpoints"]) == (50, 1000)
    assert r["duration_s"] != d["duration_s"]


def test_min_time_gap_above_half_a_percent_is_labelled():
    """A straight line under velocity limits only: the grid's first and last intervals
    accelerate from rest, so N points lose about 2/N of the closed-form optimum. At N = 100 the
    case meets a 5 % tolerance 2 % from the optimum and the message says it is the grid's
    resolution; the default grid is within 0.5 % and carries no label."""
    over = {
        "robot": "planar2r",
        "waypoints": [[-1.0, 0.5], [1.5, 0.5]],
        "torque_scale": 0.0,
        "duration_tolerance": 5.0,
    }
    coarse = run_inline("min_time", "line", "toppra(gridpoints=100)", overrides=over).row
    fine = run_inline("min_time", "line", "toppra", overrides=over).row
    assert coarse["meets_task"] and coarse["gap_vs_best_pct"] > 0.5, coarse["message"]
    assert "gap above 0.5 %" in coarse["message"], coarse["message"]
    assert "its grid resolution (N = 100" in coarse["message"]
    assert abs(coarse["gap_vs_ref_pct"]) <= 0.1  # it solved its own grid's problem
    assert fine["meets_task"] and fine["gap_vs_best_pct"] <= 0.5
    assert "gap above" not in str(fine["message"])
