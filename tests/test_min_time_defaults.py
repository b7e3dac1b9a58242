"""Honest defaults of the min_time family (issue 19 §2): a user-defined instance applies every
limit its robot has unless a parameter turns it off, the built-in instances state theirs, and
``list instances`` shows the limits in force; the engine's shared codegen helper; a MOSEK that
cannot solve is not offered."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from bench.case import run_inline
from bench.registry import InputError, get_family
from problems.min_time import instance as mt
from problems.robots import load_robot

FAM = "min_time"
MOVE = [[0.3, -1.6, 1.2, -0.5, 0.8, 0.2], [1.1, -1.6, 1.2, -0.5, 0.8, 0.2]]  # 0.8 rad, joint 1


def resolved(**p):
    return get_family(FAM).resolve_params(p, "user")


def test_a_user_instance_applies_the_robots_torque_limits_unless_turned_off():
    """Issue 19's example: a 0.8 rad UR5 move was 'successful' at 0.257 s with velocity
    limits only. With the robot's torque limits it takes longer; torque_scale = 0 gives the
    velocity-only answer (d/v plus the grid's one-interval ramps); with 5 rad/s² it is the
    bang-bang 2√(d/a) = 0.800 s."""
    inst = mt.build(resolved(robot="ur5", waypoints=MOVE))
    ur5 = load_robot("ur5")
    assert np.array_equal(inst.tau_max, ur5.tau_max) and np.array_equal(inst.qd_max, ur5.qd_max)
    full = run_inline(FAM, "user", "toppra", overrides=dict(robot="ur5", waypoints=MOVE)).row
    vel = run_inline(
        FAM, "user", "toppra", overrides=dict(robot="ur5", waypoints=MOVE, torque_scale=0.0)
    ).row
    assert full["status"] == vel["status"] == "ok"
    assert vel["duration_s"] == pytest.approx(0.8 / ur5.qd_max[0], rel=2e-2)
    assert full["duration_s"] > 1.05 * vel["duration_s"]
    assert full["torque_violation"] <= 1e-3 and vel["torque_violation"] == 0.0
    acc = run_inline(
        FAM, "user", "toppra", overrides=dict(robot="ur5", waypoints=MOVE, acceleration_limit=5.0)
    ).row
    assert acc["duration_s"] == pytest.approx(2.0 * np.sqrt(0.8 / 5.0), rel=1e-3)


def test_robot_without_dynamics_gets_no_torque_limit_and_an_explicit_one_is_refused():
    p = resolved(
        robot="iiwa14", waypoints=[[0, 0.5, 0, -1.2, 0, 0.8, 0], [0.5, 0.5, 0, -1.2, 0, 0.8, 0]]
    )
    assert mt.build(p).tau_max is None
    with pytest.raises(InputError, match="has no dynamics"):
        resolved(robot="iiwa14", waypoints=p["waypoints"], torque_scale=1.0)


def test_published_acceleration_limits_apply_by_default(monkeypatch):
    """``Robot.qdd_max``: a robot that has published values gets them (the Panda: Franka's
    datasheet, 15, 7.5, 10, 12.5, 15, 20, 20 rad/s²), one without (planar2r: infinite) gets
    none, acceleration_scale = 0 turns them off, and the built-in instances do not change
    (they state their limits)."""
    panda = load_robot("panda")
    published = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
    assert mt.robot_acceleration_limit(panda).tolist() == published
    assert mt.robot_acceleration_limit(load_robot("planar2r")) is None
    acc = np.array(mt.PANDA_ACC)
    monkeypatch.setattr(panda, "qdd_max", acc, raising=False)
    W = mt.INSTANCES["panda_spline"]["waypoints"]
    assert np.array_equal(mt.build(resolved(robot="panda", waypoints=W)).qdd_max, acc)
    assert mt.build(resolved(robot="panda", waypoints=W, acceleration_scale=0.0)).qdd_max is None
    half = mt.build(resolved(robot="panda", waypoints=W, acceleration_scale=0.5))
    assert np.allclose(half.qdd_max, 0.5 * acc)
    builtin = get_family(FAM).resolve_params(dict(mt.INSTANCES["panda_spline"]), "b")
    assert builtin["acceleration_scale"] == 0.0 and mt.build(builtin).qdd_max is None
    with pytest.raises(InputError, match="either 'acceleration_limit'"):
        resolved(robot="panda", waypoints=W, acceleration_limit=5.0, acceleration_scale=1.0)


def test_acceleration_scale_on_a_robot_without_published_limits_is_refused(monkeypatch):
    monkeypatch.setattr(load_robot("planar2r"), "qdd_max", None, raising=False)
    with pytest.raises(InputError, match="publishes no acceleration limits"):
        resolved(robot="planar2r", waypoints=[[0, 0], [0.5, 0.2]], acceleration_scale=1.0)


def test_every_builtin_instance_states_its_torque_and_acceleration_limits():
    for name, p in mt.INSTANCES.items():
        assert "torque_scale" in p, name
        assert "acceleration_limit" in p or "acceleration_scale" in p, name


def test_limits_summary_and_list_instances_show_what_applies():
    s = mt.limits_summary(resolved(robot="ur5", waypoints=MOVE))
    assert "torque [150, 150, 150, 28, 28, 28] N·m" in s and "velocity [3.15" in s
    out = subprocess.run(
        [sys.executable, "-m", "bench", "list", "instances", "--family", "min_time"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    at = lines.index('name = "single_joint_trapezoid"')
    shown = next(x for x in lines[at:] if x.startswith("# limits:"))
    assert shown == "# limits: velocity 1.5 rad/s; acceleration 2 rad/s²; jerk none; torque none"


def test_codegen_cache_and_probe_are_one_engine_helper():
    """The IK step and the collocation NLP compile through the same helper, into the same
    cache (problems/codegen.py), and the same source maps to the same library."""
    from pathlib import Path

    from problems import codegen
    from problems.ik import codegen as ik_codegen
    from problems.min_time.collocation_nlp import compiled_nlp

    assert ik_codegen.probe is codegen.probe and ik_codegen.cache_dir is codegen.cache_dir
    if not codegen.probe()[0]:
        pytest.skip("no C compiler: " + codegen.probe()[2])
    import casadi as ca

    x = ca.SX.sym("x", 2)
    lib = Path(compiled_nlp({"x": x, "f": ca.sumsqr(x - 1), "g": x[0] + x[1]}))
    assert lib.parent == codegen.cache_dir() and lib.name.startswith("colloc_")
    src = "double tb_x(double a){return 2.0*a;}\n"
    assert ik_codegen.compile_library(src) == codegen.compile_library(src, codegen.CFLAGS)


def test_an_unlicensed_mosek_is_listed_unavailable():
    pytest.importorskip("mosek")
    from bench.backends import qpsolvers_backend

    why = qpsolvers_backend._mosek_unlicensed()
    info = next((b for b in qpsolvers_backend.register() if b.name == "qpsolvers:mosek"), None)
    assert info is not None
    assert info.available is (why == "")
    if why:
        assert "licence" in info.reason and info.factory is None


def test_a_compiler_on_the_path_is_found():
    """The compiled-code tests skip only where there is no C compiler: where one is on the
    PATH (gcc or cc, as problems/codegen.py looks for), the probe must succeed, so a probe
    that breaks fails here instead of turning those tests into skips."""
    import os
    import shutil

    if os.environ.get("TRAJBENCH_NO_CODEGEN", "") not in ("", "0"):
        pytest.skip("code generation switched off by TRAJBENCH_NO_CODEGEN")
    if not any(shutil.which(c) for c in ("gcc", "cc")) and not os.environ.get("CC"):
        pytest.skip("no C compiler on this machine")
    from problems import codegen

    ok, version, why = codegen.probe()
    assert ok and version, why
