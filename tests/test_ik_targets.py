"""ik_targets: suite-judged success, identical targets/restarts across methods, the rtb peer."""

import numpy as np
import pytest

import bench.case as case
from bench.case import run_inline
from problems import ik_targets as ikg
from problems.ik_common import pose_error, rtb_ets, wrap_into_limits
from problems.robots import load_robot

SMALL = {"targets": 12, "restarts": 20}


def _inst(name, **kw):
    fam = ikg.FAMILY
    p = fam.resolve_params({**fam.instances[name], **SMALL, **kw}, name)
    return case.get_instance(fam, name, p), p


def _prep(name, spec, backend=None, **kw):
    from bench.registry import Ctx, resolve_method

    inst, p = _inst(name, **kw)
    m, mp, _ = resolve_method(ikg.FAMILY, spec)
    ctx = Ctx(ikg.FAMILY, name, inst, p, m, mp, backend or m.default_backend, "default")
    return ctx, m.prepare(ctx)


@pytest.mark.parametrize("spec,backend", [("newton_pinv", None), ("dls", None), ("lm", None),
                                          ("lm(schedule=wampler)", None),
                                          ("lm(schedule=sugihara)", None),
                                          ("qp", "direct:daqp"), ("nlp", None),
                                          ("rtb_ik_lm", None)])
@pytest.mark.parametrize("name", ["panda_100", "puma560_100", "planar3r_100"])
def test_solved_targets_meet_tolerance_and_limits(name, spec, backend):
    if spec == "rtb_ik_lm":
        pytest.importorskip("roboticstoolbox")
    if spec == "nlp" and name != "planar3r_100":
        kw = {"targets": 4}
    else:
        kw = {}
    ctx, solve = _prep(name, spec, backend, **kw)
    out = solve()
    oc = ikg.evaluate(ctx, out)
    inst = ctx.instance
    r = inst.robot
    detail = oc.tables["ik_targets_detail"]
    assert len(detail) == inst.n_targets
    for i, row in enumerate(detail):
        if row["success"]:  # independent re-check: FK of the answer, limits
            e = pose_error(r.fk(out.q[i]), inst.targets[i])
            if inst.planar:
                assert np.hypot(e[0], e[1]) <= 1e-6 and abs(e[5]) <= 1e-6
            else:
                assert np.linalg.norm(e[:3]) <= 1e-6 and np.linalg.norm(e[3:]) <= 1e-6
            assert np.all(out.q[i] >= r.q_min) and np.all(out.q[i] <= r.q_max)
    if spec in ("lm", "qp", "nlp", "rtb_ik_lm"):
        assert oc.metrics["success_rate"] >= 0.9
    assert set(oc.series) == {"dist/time_s", "dist/iterations"}


def test_targets_initial_guess_and_restarts_identical_and_reachable():
    a, _ = _inst("panda_100", seed=7)
    case._INSTANCE_CACHE.clear()
    b, _ = _inst("panda_100", seed=7)
    c, _ = _inst("panda_100", seed=8)
    assert a is not b
    for f in ("targets", "q0", "q_restart"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
        assert not np.array_equal(getattr(a, f), getattr(c, f))
    r = a.robot
    for q, T in zip(a.q_true, a.targets):
        assert r.within_limits(q) and np.allclose(r.fk(q), T)
    assert np.all(a.q_restart >= r.q_min) and np.all(a.q_restart <= r.q_max)


def test_methods_see_the_same_start_configurations():
    """Record every attempt's start q for two methods: the sequences coincide."""
    inst, _ = _inst("puma560_100", targets=5)
    seen = {}
    for name in ("A", "B"):
        starts = []

        def attempt(Td, q0, _s=starts):
            _s.append(q0.copy())
            return q0, len(_s) % 3 == 0, 1

        ikg._run_targets(inst, attempt)
        seen[name] = np.array(starts)
    assert np.array_equal(seen["A"], seen["B"])
    assert np.array_equal(seen["A"][0], inst.q0[0]) and np.array_equal(seen["A"][1],
                                                                        inst.q_restart[0, 0])


@pytest.mark.parametrize("robot", ["planar3r", "puma560", "iiwa14", "panda", "ur5"])
def test_rtb_model_has_the_same_kinematics(robot):
    pytest.importorskip("roboticstoolbox")
    r = load_robot(robot)
    ets = rtb_ets(r)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = r.random_q(rng)
        assert np.abs(ets.fkine(q).A - r.fk(q)).max() < 1e-9
    assert np.allclose(ets.qlim, np.vstack([r.q_min, r.q_max]))


def test_peer_skipped_when_extra_missing(monkeypatch):
    m = ikg.METHODS["rtb_ik_lm"]
    monkeypatch.setattr(m, "requires", ("roboticstoolbox_not_installed_xyz",))
    res = run_inline("ik_targets", "panda_100", "rtb_ik_lm")
    assert res.row["status"] == "skipped"
    assert "roboticstoolbox_not_installed_xyz" in res.row["message"]


def test_wrap_into_limits_keeps_pose():
    r = load_robot("ur5")
    q = np.array([0.5, -1.0, 1.0, 4.0, 5.5, -7.0])
    w = wrap_into_limits(q, r.q_min, r.q_max, np.ones(6, bool))
    assert r.within_limits(w) and np.allclose(r.fk(w), r.fk(q))


def test_bad_robot_rejected():
    from bench.registry import InputError

    with pytest.raises(InputError):
        ikg.FAMILY.resolve_params({"robot": "stanford"}, "t")
