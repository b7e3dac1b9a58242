"""ik_targets: suite-judged success, identical targets/restarts across methods, the rtb peer."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import dataclasses

import pinocchio as pin

import bench.case as case
from bench.case import run_inline
from problems.ik import codegen
from problems.ik.common import rtb_ets, wrap_into_limits
from problems.ik.targets import lm
from problems.ik.targets.attempts import run_targets
from problems.ik.targets.evaluate import evaluate
from problems.ik.targets.family import FAMILY, SUITES
from problems.ik.targets.instance import IkTargetsOutput
from problems.robots import load_robot

#: a time budget no test reaches: results never depend on the machine's speed or load
SMALL = {"targets": 12, "restarts": 20, "time_budget": 60.0}


def _inst(name, **kw):
    fam = FAMILY
    p = fam.resolve_params({**fam.instances.get(name, {}), **SMALL, **kw}, name)
    return case.get_instance(fam, name, p), p


def _prep(name, spec, backend=None, **kw):
    from bench.registry import Ctx, resolve_method

    inst, p = _inst(name, **kw)
    m, mp, _ = resolve_method(FAMILY, spec)
    ctx = Ctx(FAMILY, name, inst, p, m, mp, backend or m.default_backend, "default")
    return ctx, m.prepare(ctx)


def _reached(inst, q: np.ndarray) -> np.ndarray:
    """Per target, reached by an independent check of the answer (not the suite's kernel):
    pinocchio's frame placement of ``tool`` computed here, the orientation error as scipy's
    rotation angle of R_d Rᵀ, and the joint limits compared directly."""
    m = inst.robot.model
    d = m.createData()
    fid = m.getFrameId("tool")
    ok = np.zeros(len(q), bool)
    for i, qi in enumerate(q):
        if not np.isfinite(qi).all():
            continue
        pin.framesForwardKinematics(m, d, qi)
        T, Td = d.oMf[fid].homogeneous, inst.targets[i]
        dp = Td[:3, 3] - T[:3, 3]
        rot = Rotation.from_matrix(Td[:3, :3] @ T[:3, :3].T).as_rotvec()
        if inst.planar:
            ep, er = np.hypot(dp[0], dp[1]), abs(rot[2])
        else:
            ep, er = np.linalg.norm(dp), np.linalg.norm(rot)
        lim = np.all(qi >= m.lowerPositionLimit - 1e-9) and np.all(
            qi <= m.upperPositionLimit + 1e-9
        )
        ok[i] = ep <= inst.tol_pos and er <= inst.tol_rot and lim
    return ok


@pytest.mark.parametrize(
    "spec,backend",
    [
        ("newton_pinv", None),
        ("dls", None),
        ("lm", None),
        ("lm(schedule=wampler)", None),
        ("lm(schedule=sugihara)", None),
        ("qp", "direct:daqp"),
        ("nlp", None),
        ("rtb_ik_lm", None),
    ],
)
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
    oc = evaluate(ctx, out)
    inst = ctx.instance
    r = inst.robot
    detail = oc.tables["ik_targets_detail"]
    assert len(detail) == inst.n_targets
    # the suite's verdict per target is the independent check (all within SMALL's budget)
    ref = _reached(inst, out.q)
    assert [row["success"] for row in detail] == ref.tolist()
    assert oc.metrics["success_rate"] == ref.mean()
    assert np.all(out.q[ref] >= r.q_min) and np.all(out.q[ref] <= r.q_max)
    if spec in ("lm", "qp", "nlp", "rtb_ik_lm"):
        assert ref.mean() >= 0.9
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


def test_start_configurations_are_the_documented_draws():
    """Reference independent of the code under test: the documented seeded draws (numpy
    generators [seed, 1] for the initial guesses, [seed, 2] for the restarts, uniform in the
    limits) and, for an attempt that converges inside the limits on its k-th call, exactly
    q0[i], q_restart[i, 0], …, q_restart[i, k−2] in that order and k − 1 restarts used."""
    inst, p = _inst("puma560_100", targets=5, restarts=4)
    r = inst.robot
    rng0, rngr = np.random.default_rng([p["seed"], 1]), np.random.default_rng([p["seed"], 2])
    q0_ref = np.array([r.random_q(rng0) for _ in range(5)])
    qr_ref = r.q_min + (r.q_max - r.q_min) * rngr.random((5, 4, r.n))
    np.testing.assert_array_equal(inst.q0, q0_ref)
    np.testing.assert_array_equal(inst.q_restart, qr_ref)
    need = [1, 3, 5, 7, 2]  # the call on which target i's attempt converges (7: never)
    starts: list[list[np.ndarray]] = [[] for _ in range(5)]

    def attempt(Td, q_start, deadline_ns):
        i = next(k for k in range(5) if np.array_equal(Td, inst.targets[k]))
        starts[i].append(q_start.copy())
        return q_start, len(starts[i]) == need[i], 1

    out = run_targets(inst, attempt)
    for i in range(5):
        k = min(need[i], 5)  # at most the initial attempt and 4 restarts
        expect = [q0_ref[i], *qr_ref[i, : k - 1]]
        assert len(starts[i]) == k
        for a, b in zip(starts[i], expect):
            np.testing.assert_array_equal(a, b)
        assert out.restarts[i] == k - 1 and out.claimed[i] == (need[i] <= 5)
        assert out.iterations[i] == k


def test_time_budget_stops_the_restarts():
    """With a budget shorter than one Python iteration (1 µs), lm runs the initial attempt
    only and stops it at its first check: no step, no restart."""
    _, solve = _prep("panda_100", "lm", targets=12, time_budget=1e-6)
    out = solve()
    assert np.all(out.restarts == 0) and np.all(out.iterations == 0)
    if codegen.probe()[0]:
        _, solve_c = _prep("panda_100", "lm", "casadi:codegen", targets=12, time_budget=1e-6)
        assert np.all(solve_c().restarts == 0)


def test_success_is_an_answer_within_the_budget():
    """Issue 25 §1. Twelve answers the test writes, each with its time: exact answers (q the
    target was made from) at ½, 1 and 1.5 × the budget, an answer 1 mrad off, and the exact
    pose one turn outside a joint's limits. Successes are the exact answers with time ≤ budget
    (6), an exact answer after the budget is late (2, no success), whatever the method claims."""
    inst, _ = _inst("ur5_100", targets=12, time_budget=0.005)
    ctx = type("Ctx", (), {"instance": inst})()
    b = inst.time_budget
    q = inst.q_true.copy()
    q[8:10, 1] += 1e-3  # 1 mrad on the shoulder: off by ≈ 0.4 mm
    q[10:12, 2] += 2 * np.pi  # the same pose, elbow outside its ±π range
    t = np.array([0.5, 0.5, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5, 0.1, 0.1, 0.1, 0.1]) * b
    claimed = np.ones(12, bool)
    out = IkTargetsOutput(q, t, np.ones(12, int), np.zeros(12, int), claimed)
    oc = evaluate(ctx, out)
    assert oc.metrics["success_rate"] == 6 / 12
    assert oc.metrics["reached_late"] == 2 and oc.metrics["over_budget"] == 2
    assert oc.metrics["limit_violations"] == 2
    assert [r["success"] for r in oc.tables["ik_targets_detail"]] == [True] * 6 + [False] * 6
    assert [r["late"] for r in oc.tables["ik_targets_detail"]] == [False] * 6 + [True] * 2 + [
        False
    ] * 4
    assert not oc.meets_task  # 50 % < pass_rate
    assert not oc.solved  # it claimed the four wrong answers: false claims
    assert oc.metrics["false_claims"] == 4  # a late exact answer is no false claim


def test_rtb_cpp_answers_after_the_budget_are_not_successes():
    """rtb's C++ restart loop cannot be stopped: with a 1 µs budget every answer comes late.
    The targets it reaches (independent FK) are counted in reached_late, none as a success."""
    pytest.importorskip("roboticstoolbox")
    ctx, solve = _prep("panda_100", "rtb_ik_lm", targets=12, time_budget=1e-6)
    out = solve()
    oc = evaluate(ctx, out)
    ref = _reached(ctx.instance, out.q)
    assert ref.sum() >= 10  # it does reach them, after the budget
    assert oc.metrics["success_rate"] == 0.0
    assert oc.metrics["reached_late"] == ref.sum()


# tiago_pro: a prismatic torso and a revolute joint about an unaligned axis
@pytest.mark.parametrize("robot", ["planar3r", "puma560", "iiwa14", "panda", "ur5", "tiago_pro"])
def test_rtb_model_has_the_same_kinematics(robot):
    pytest.importorskip("roboticstoolbox")
    r = load_robot(robot)
    ets = rtb_ets(r)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = r.random_q(rng)
        assert np.abs(ets.fkine(q).A - r.fk(q)).max() < 1e-9
    assert np.allclose(ets.qlim, np.vstack([r.q_min, r.q_max]))


@pytest.mark.parametrize("method", ["rtb_ik_lm", "tracik"])
def test_peer_skipped_when_extra_missing(monkeypatch, method):
    m = FAMILY.methods[method]
    monkeypatch.setattr(m, "requires", ("roboticstoolbox_not_installed_xyz",))
    res = run_inline("ik_targets", "panda_100", method)
    assert res.row["status"] == "skipped"
    assert "roboticstoolbox_not_installed_xyz" in res.row["message"]


def test_wrap_into_limits_keeps_pose():
    r = load_robot("ur5")
    q = np.array([0.5, -1.0, 1.0, 4.0, 5.5, -7.0])
    w = wrap_into_limits(q, r.q_min, r.q_max, np.ones(6, bool))
    assert r.within_limits(w) and np.allclose(r.fk(w), r.fk(q))


def test_bad_robot_rejected():
    """An unknown robot is refused; any robot the suite loads is accepted (issue 19: the
    Stanford arm, prismatic joint 3, solves with every method)."""
    from bench.registry import InputError

    with pytest.raises(InputError, match="unknown robot 'stanfrd'; did you mean 'stanford'"):
        FAMILY.resolve_params({"robot": "stanfrd"}, "t")
    assert FAMILY.resolve_params({"robot": "stanford"}, "t")["robot"] == "stanford"


def test_fewer_joints_than_pose_components():
    """A 3-DoF leg (example-robot-data a1) on 6-D pose targets made from its own
    configurations: the over-determined IK is consistent, and lm reaches its targets
    (independent FK), as the planar 2R reaches its (x, y, φ) targets."""
    for robot in ("a1", "planar2r"):
        ctx, solve = _prep(f"{robot}_set", "lm", "numpy", robot=robot, targets=20)
        assert ctx.instance.robot.n < (3 if ctx.instance.planar else 6)
        assert _reached(ctx.instance, solve().q).mean() >= 0.9


# ------------------------------------------------------------------ lm on casadi:codegen


def _need_codegen():
    ok, _, reason = codegen.probe()
    if not ok:
        pytest.skip(f"casadi:codegen unavailable: {reason}")
    return codegen


def _lm_cfg(inst, **kw):
    """The default lm's configuration on ``inst`` with the given parameters changed."""
    mp = {p.name: p.default for p in lm.LM_PARAMS}
    mp.update(kw)
    return lm.lm_config(inst, mp)


@pytest.mark.parametrize("name", ["panda_100", "puma560_100", "planar3r_100"])
@pytest.mark.parametrize("limits", ["active", "reject"])
def test_codegen_attempt_has_the_numpy_iterates(name, limits):
    """The compiled attempt stopped after m steps (m = 1, 2, ...) is the numpy lm's attempt
    with max_iter = m (q to 1e-8: LAPACK's and our Cholesky round differently, and little
    damping amplifies it; the same flag and count), and so is the full attempt."""
    cg = _need_codegen()
    inst, _ = _inst(name, targets=6)
    lib = cg.load(inst.robot, inst.planar)
    cfg = _lm_cfg(inst, limits=limits)
    c = cfg.vector(inst)
    compared = 0
    for i in range(inst.n_targets):
        Td, qs = inst.targets[i], inst.q0[i]
        for m in range(1, inst.max_iter + 1):
            q_ref, conv_ref, it_ref = lm.lm_attempt(dataclasses.replace(inst, max_iter=m), cfg)(
                Td, qs, 0
            )
            q_c, st, it_c = lib.attempt(Td, qs, c, m, inst.revolute)
            assert st == int(conv_ref) and it_c == it_ref, (i, m)
            assert np.abs(q_c - q_ref).max() < 1e-8, (i, m)
            compared += 1
            if it_ref < m:  # converged or gave up before m steps: the attempt is complete
                break
    assert compared >= 20


@pytest.mark.parametrize("name", ["panda_100", "puma560_100", "planar3r_100"])
@pytest.mark.parametrize("spec", ["lm", "lm(schedule=sugihara)", "lm(limits=reject,stall=0)"])
def test_codegen_lm_equals_numpy_lm(name, spec):
    """Same targets, restarts, iterations and answers as lm/numpy; success judged against
    FK computed independently (pinocchio here, scipy's rotation angle)."""
    _need_codegen()
    ctx_n, solve_n = _prep(name, spec, "numpy", targets=30)
    ctx_c, solve_c = _prep(name, spec, "casadi:codegen", targets=30)
    a, b = solve_n(), solve_c()
    assert np.array_equal(a.iterations, b.iterations)
    assert np.array_equal(a.restarts, b.restarts)
    assert np.array_equal(a.claimed, b.claimed)
    # the same answers up to rounding: little damping (Chan k = 0.003) leaves the redundant
    # arm's self-motion to the rounding of each side, and free steps (limits=reject) pass
    # near singular configurations, which amplify it; every count above is equal
    assert np.abs(a.q - b.q)[a.claimed].max() < (1e-7 if "reject" not in spec else 1e-4)
    oa, ob = evaluate(ctx_n, a), evaluate(ctx_c, b)
    ref = _reached(ctx_c.instance, b.q)  # every time within SMALL's 60 s budget
    assert ob.metrics["success_rate"] == oa.metrics["success_rate"] == ref.mean()
    if "sugihara" not in spec:
        assert ref.mean() >= 0.9


def test_codegen_cholesky_failure_falls_back_to_numpy(monkeypatch):
    """A negative damping makes the compiled factorisation refuse (status 2): the target is
    then solved by the numpy path (least squares where its factorisation fails), so the
    answers are still the numpy lm's."""
    cg = _need_codegen()
    inst, _ = _inst("puma560_100", targets=3)
    lib = cg.load(inst.robot, inst.planar)
    monkeypatch.setattr(lm, "lm_coefficients", lambda s, k: (-1e3, 0.0))
    c = _lm_cfg(inst).vector(inst)
    _, st, _ = lib.attempt(inst.targets[0], inst.q0[0], c, 30, inst.revolute)
    assert st == 2
    ctx_c, solve_c = _prep("puma560_100", "lm", "casadi:codegen", targets=3)
    _, solve_n = _prep("puma560_100", "lm", "numpy", targets=3)
    b, a = solve_c(), solve_n()
    assert "3 targets fell back" in b.solver_status
    assert np.array_equal(a.q, b.q) and np.array_equal(a.iterations, b.iterations)


# ------------------------------------------------------------------ lm's defaults (issue 24)


def _stanford_dh(s: float) -> dict:
    """The Stanford arm (catalog: standard DH, prismatic joint 3) as a user DH table with
    every length and the prismatic joint's range scaled by ``s``."""
    pi, inch = np.pi, 0.0254
    return {
        "name": f"stanford_x{s:g}",
        "dh": [
            [0.0, -pi / 2, 0.412 * s, 0.0],
            [0.0, pi / 2, 0.154 * s, 0.0],
            [0.0203 * s, 0.0, 0.0, -pi / 2],
            [0.0, -pi / 2, 0.0, 0.0],
            [0.0, pi / 2, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0],
        ],
        "joints": "RRPRRR",
        "q_limits": [[-2.9, 2.9], [-2.9, 2.9], [12 * inch * s, 50 * inch * s], [-2.9, 2.9]]
        + [[-1.5, 1.5], [-2.9, 2.9]],
    }


@pytest.mark.parametrize("scale,same", [("reach", True), ("none", False)])
def test_lm_is_scale_free(scale, same):
    """A robot scaled by s = 3 (lengths and prismatic travel), with the position tolerance
    scaled alike, is the same problem: the same targets in scaled units, the same starts.
    With ``scale = reach`` (the default) lm runs the same iterates on it (revolute joints
    equal, the prismatic one × s, the same iterations and restarts per target); with
    ``scale = none`` (errors in m and rad) it does not."""
    runs = []
    for s in (1.0, 3.0):
        kw = {"robot": _stanford_dh(s), "tolerance": [1e-6 * s, 1e-6], "targets": 20}
        ctx, solve = _prep(f"stanford_x{s:g}", f"lm(scale={scale})", "numpy", **kw)
        runs.append((ctx.instance, solve()))
    (i1, a), (i3, b) = runs
    np.testing.assert_allclose(i3.q_true[:, 2], 3.0 * i1.q_true[:, 2], rtol=1e-12)
    assert a.claimed.all() and b.claimed.all()
    if same:
        assert np.array_equal(a.iterations, b.iterations)
        assert np.array_equal(a.restarts, b.restarts)
        unscaled = b.q.copy()
        unscaled[:, 2] /= 3.0
        assert np.abs(unscaled - a.q).max() < 1e-9
    else:
        assert not np.array_equal(a.iterations, b.iterations)


def test_lm_active_set_keeps_iterates_inside_the_limits():
    """With ``limits = active`` every iterate of an attempt is inside the joint limits (the
    attempt stopped after m = 1..8 steps), and a single attempt from the initial guess reaches
    far more Panda targets than free steps whose answers outside the limits are rejected
    (measured 64 % against 19 % on 100 targets)."""
    inst, _ = _inst("panda_100", targets=60, restarts=0)
    r = inst.robot
    outside = {"active": 0, "reject": 0}
    for limits in outside:
        cfg = _lm_cfg(inst, limits=limits)
        for i in range(10):
            for m in range(1, 9):
                q, _, _ = lm.lm_attempt(dataclasses.replace(inst, max_iter=m), cfg)(
                    inst.targets[i], inst.q0[i], 0
                )
                outside[limits] += not (np.all(q >= r.q_min) and np.all(q <= r.q_max))
    assert outside["active"] == 0 and outside["reject"] > 0
    rates = {}
    for limits in ("active", "reject"):
        ctx, solve = _prep("panda_100", f"lm(limits={limits})", "numpy", targets=60, restarts=0)
        rates[limits] = _reached(ctx.instance, solve().q).mean()
    assert rates["active"] >= rates["reject"] + 0.15, rates


@pytest.mark.parametrize("stall,expect", [(5, 5), (8, 8), (0, 30)])
def test_lm_stall_gives_an_attempt_up(stall, expect):
    """A target 10 × the reach away cannot be approached: E never halves, so the attempt
    gives up after exactly ``stall`` iterations (never with stall = 0: max_iter = 30)."""
    inst, _ = _inst("puma560_100", targets=1)
    Td = inst.targets[0].copy()
    Td[:3, 3] *= 10 * inst.robot.reach / np.linalg.norm(Td[:3, 3])
    q, conv, its = lm.lm_attempt(inst, _lm_cfg(inst, stall=stall))(Td, inst.q0[0], 0)
    assert not conv and its == expect


def test_lm_starts_no_iteration_after_the_deadline():
    """A deadline already past (1 ns after the clock's origin): both paths check the error
    once, take no step and return the start (1 mrad from the target's own q, from where the
    attempt converges without the deadline)."""
    inst, _ = _inst("panda_100", targets=1)
    cfg = _lm_cfg(inst)
    Td, qs = inst.targets[0], inst.q_true[0] + 1e-3
    q, conv, its = lm.lm_attempt(inst, cfg)(Td, qs, 1)
    assert (conv, its) == (False, 0) and np.array_equal(q, qs)
    assert lm.lm_attempt(inst, cfg)(Td, qs, 0)[1]
    if codegen.probe()[0]:
        lib = codegen.load(inst.robot, inst.planar)
        args = (Td, qs, cfg.vector(inst), 30, inst.revolute)
        q_c, st, its_c = lib.attempt(*args, deadline_ns=1)
        assert (st, its_c) == (0, 0) and np.array_equal(q_c, qs)
        assert lib.attempt(*args)[1] == 1


def test_codegen_unavailable_without_compiler(monkeypatch):
    # the probe is cached per (TRAJBENCH_NO_CODEGEN, CC, PATH): a changed environment is probed
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.delenv("CC", raising=False)
    ok, _, reason = codegen.probe()
    assert not ok and "no C compiler" in reason
    monkeypatch.setenv("TRAJBENCH_NO_CODEGEN", "1")
    assert not codegen.probe()[0]


def test_codegen_backend_skipped_when_unavailable(monkeypatch):
    import bench.backends as bk

    table = [
        b
        if b.name != "casadi:codegen"
        else type(b)(b.name, b.kind, False, "", "no C compiler found")
        for b in bk.backend_table()
    ]
    monkeypatch.setattr(bk, "_TABLE", table)
    res = run_inline(
        "ik_targets", "panda_100", "lm", backend="casadi:codegen", overrides={"targets": 2}
    )
    assert res.row["status"] == "skipped" and "no C compiler" in res.row["message"]


def test_codegen_compiles_into_cache_once(tmp_path, monkeypatch):
    cg = _need_codegen()
    monkeypatch.setenv("TRAJBENCH_CODEGEN_DIR", str(tmp_path))
    r = load_robot("planar3r")
    src = cg.generate_source(r, True)
    so = cg.compile_library(src)
    assert so.parent == tmp_path and so.suffix == ".so"
    mtime = so.stat().st_mtime_ns
    assert cg.compile_library(src) == so and so.stat().st_mtime_ns == mtime
    assert [p.name for p in tmp_path.iterdir()] == [so.name]  # no temporary left behind


def test_suites_run_lm_on_codegen():
    sel = [s for s in SUITES["quick"] if "casadi:codegen" in s.get("backends", [])]
    assert sel and "lm" in sel[0]["methods"]
    night = [s for s in SUITES["nightly"] if "lm" in s["methods"]]
    assert night and "backends" not in night[0]  # every available backend
    assert {f"{r}_1000" for r in ("panda", "ur5", "iiwa14", "puma560")} <= set(
        night[0]["instances"]
    )
    big = [s for s in night if "tracik" in s["methods"] and "panda_10000" in s["instances"]]
    assert big and "casadi:codegen" in big[0]["backends"]  # our best against TRAC-IK


# ------------------------------------------------------------------ peers on equal terms

#: our lm run as rtb's ik_LM runs: free steps (a converged answer outside the limits
#: rejected), no stall test, the error in m and rad, Chan k = 0.1 (rtb_ik_lm's default)
RTB_LIKE_LM = "lm(limits=reject,stall=0,scale=none,k=0.1)"


@pytest.mark.parametrize("name", ["panda_100", "puma560_100", "ur5_100", "planar3r_100"])
def test_rtb_parity_iteration_counts(name):
    """rtb ik_LM (ilimit = max_iter + 1, one call per attempt from our starts) against our lm
    with the same combined stop test, schedule and gain: on every target both solve the
    iteration and restart counts are equal, and no target is solved by one side only."""
    pytest.importorskip("roboticstoolbox")
    kw = {"targets": 60, "stop_test": "combined"}
    _, solve_ours = _prep(name, RTB_LIKE_LM, "numpy", **kw)
    _, solve_rtb = _prep(name, "rtb_ik_lm(restarts=python)", **kw)
    a, b = solve_ours(), solve_rtb()
    both = a.claimed & b.claimed
    assert both.sum() >= 50
    assert np.array_equal(a.claimed, b.claimed)
    assert np.array_equal(a.iterations[both], b.iterations[both])
    assert np.array_equal(a.restarts[both], b.restarts[both])


def test_rtb_cpp_restarts_first_search_matches():
    """rtb's own C++ restart loop (one call, slimit): its first search is exactly ours, so on
    targets both solve from the initial guess the counts are equal."""
    pytest.importorskip("roboticstoolbox")
    kw = {"targets": 60, "stop_test": "combined"}
    ctx, solve_ours = _prep("panda_100", RTB_LIKE_LM, "numpy", **kw)
    _, solve_rtb = _prep("panda_100", "rtb_ik_lm", **kw)
    a, b = solve_ours(), solve_rtb()
    first = a.claimed & b.claimed & (a.restarts == 0) & (b.restarts == 0)
    assert first.sum() >= 15
    assert np.array_equal(a.iterations[first], b.iterations[first])
    assert np.array_equal(a.claimed & (a.restarts == 0), b.claimed & (b.restarts == 0))
    assert evaluate(ctx, b).solved  # everything it claims, the suite's FK confirms


@pytest.mark.parametrize("robot", ["panda", "ur5", "iiwa14", "puma560", "stanford"])
def test_tracik_chain_has_our_kinematics(robot):
    """TRAC-IK's KDL FK of its chain (the robot's URDF, or the URDF written from the DH
    model) equals ours to 1e-9, and its limits are ours."""
    pytracik = pytest.importorskip("pytracik")
    from problems.ik.targets.tracik_peer import make_solver

    r = load_robot(robot)
    s = make_solver(r, 0.005, 1e-6)
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = r.random_q(rng)
        assert np.abs(np.asarray(pytracik.fk(s, q)) - r.fk(q)).max() < 1e-9
    np.testing.assert_array_equal(pytracik.get_joint_lower_bounds(s), r.q_min)
    np.testing.assert_array_equal(pytracik.get_joint_upper_bounds(s), r.q_max)


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_urdf_written_from_a_urdf_model_reproduces_it(robot):
    """The URDF writer (used for DH and user robots) on the two URDF robots: pinocchio reads
    back the same FK, an independent path from the DH check above."""
    import pinocchio as pin

    from problems.ik.targets.urdf_export import TIP, chain_urdf

    r = load_robot(robot)
    m = pin.buildModelFromXML(chain_urdf(r))
    d = m.createData()
    fid = m.getFrameId(TIP)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = r.random_q(rng)
        pin.framesForwardKinematics(m, d, q)
        assert np.abs(d.oMf[fid].homogeneous - r.fk(q)).max() < 1e-12


@pytest.mark.parametrize("solve_type", ["Speed", "Distance"])
def test_tracik_is_judged_by_the_suite(solve_type):
    """TRAC-IK's answers are judged by independent FK and by their time: a success is an
    answer reached within the budget. Distance uses its whole timeout on every call, so its
    answers come at the timeout or after it (then late, not successes)."""
    pytest.importorskip("pytracik")
    # Distance and Manip1 use their whole timeout on every call: a short budget, not SMALL's
    ctx, solve = _prep("ur5_100", f"tracik(solve_type={solve_type})", targets=8, time_budget=0.05)
    out = solve()
    oc = evaluate(ctx, out)
    assert np.isnan(oc.metrics["iterations_mean"]) and np.isnan(oc.metrics["time_per_attempt_s"])
    ref = _reached(ctx.instance, out.q)
    assert ref.sum() >= 6
    in_time = out.time_s <= 0.05
    assert oc.metrics["success_rate"] * 8 == (ref & in_time).sum()
    assert oc.metrics["reached_late"] == (ref & ~in_time).sum()
    assert not np.isfinite(out.q[~out.claimed]).any()  # a failed call's q is never used


@pytest.mark.parametrize(
    ("solve_type", "share"),
    [("Speed", 1.0), ("Distance", 0.9), ("Manip1", 0.9), ("Distance=1", 1.0)],
)
def test_tracik_timeout_leaves_the_whole_timeout_solve_types_time_to_answer(
    solve_type, share, monkeypatch
):
    """Distance and Manip1 search until TRAC-IK's timeout and then answer: their timeout is
    0.9 of the budget (timeout_share), Speed's the whole budget; an explicit share wins."""
    pytest.importorskip("pytracik")
    import problems.ik.targets.tracik_peer as tp

    seen = []
    real = tp.make_solver
    monkeypatch.setattr(tp, "make_solver", lambda r, t, *a: seen.append(t) or real(r, t, *a))
    st, _, explicit = solve_type.partition("=")
    spec = f"tracik(solve_type={st}" + (f",timeout_share={explicit})" if explicit else ")")
    ctx, solve = _prep("ur5_100", spec, targets=2, time_budget=0.05)
    assert seen == [pytest.approx(share * 0.05, rel=1e-12)]
    assert f"timeout {share * 0.05:g} s" in solve().solver_status


def test_tracik_refuses_planar_robots():
    pytest.importorskip("pytracik")
    res = run_inline("ik_targets", "planar3r_100", "tracik", overrides={"targets": 2})
    assert res.row["status"] == "error" and "planar" in res.row["message"]
