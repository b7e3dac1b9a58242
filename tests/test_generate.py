"""Generated held-out instances (bench/generate.py, problems/*/generate.py): the same seed
gives the same suite file, an instance does not depend on the rest of the request, every
instance passes the family's own checks read back from the file, the TOML round trip is
exact, the command line refuses bad input in one line, and the built-in suite is listed.

Kept small: planar3r and ur5 (catalog robots, no URDF to parse beyond the UR5's), a few
instances each."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from bench.cli import main
from bench.generate import GENERATED_SEED, generate_set, instance_name
from bench.registry import InputError, get_family
from bench.suites import parse_toml_suite
from problems.robots import load_robot

FAST = ["min_time", "synthesis", "ik_targets"]


@pytest.fixture(scope="module")
def small():
    """Two instances per family on planar3r and ur5 (ik_tracking on planar3r only: its
    singularity search is the slowest generator), seed 7."""
    a = generate_set(FAST, ["planar3r", "ur5"], count=2, seed=7)
    b = generate_set(["ik_tracking"], ["planar3r"], count=1, seed=7)
    return a, b


def test_same_seed_same_file(small):
    a, b = small
    assert generate_set(FAST, ["planar3r", "ur5"], count=2, seed=7).toml() == a.toml()
    assert generate_set(["ik_tracking"], ["planar3r"], count=1, seed=7).toml() == b.toml()
    assert generate_set(FAST, ["planar3r", "ur5"], count=2, seed=8).toml() != a.toml()


def test_instance_independent_of_the_request(small):
    """Instance k of (family, robot, seed) is the same whatever else is asked: another count,
    other robots, another order — so two seeds are two disjoint sets (issue 27)."""
    a, _ = small
    one = generate_set(["min_time"], ["ur5"], count=1, seed=7)
    mine = {g.name: g.params for g in a.instances}
    assert one.instances[0].name == instance_name("min_time", "ur5", 7, 0)
    assert one.instances[0].params == mine["min_time-ur5-s7-0"]
    other = generate_set(["min_time"], ["ur5"], count=1, seed=8)
    assert other.instances[0].params["waypoints"] != mine["min_time-ur5-s7-0"]["waypoints"]


def test_names_and_skips(small):
    a, b = small
    names = [g.name for g in a.instances + b.instances]
    assert len(set(names)) == len(names)
    assert "ik_targets-ur5-s7-1" in names and "synthesis-s7-0" in names
    assert "ik_tracking-planar3r-s7-0" in names
    assert not a.skipped and not b.skipped  # planar3r and ur5 run every family asked
    c = generate_set(["ik_tracking", "ik_targets"], ["planar2r", "planar3r"], count=1, seed=7)
    assert [(g.family, g.robot) for g in c.instances] == [
        ("ik_tracking", "planar3r"),
        ("ik_targets", "planar2r"),  # ik_targets runs any robot (an over-determined IK)
        ("ik_targets", "planar3r"),
    ]
    assert [(s.family, s.robot) for s in c.skipped] == [("ik_tracking", "planar2r")]
    assert "2 joints" in c.skipped[0].reason


def _read_back(gs):
    return parse_toml_suite(tomllib.loads(gs.toml("t")), "t.toml")


def test_toml_round_trip(small):
    for gs in small:
        suite = _read_back(gs)
        assert suite.name == "t"
        assert {k: v for k, v in suite.user_instances.items()} == {
            (g.family, g.name): g.params for g in gs.instances
        }
        want = [(c["family"], c["instances"], c["methods"], c["backends"]) for c in gs.selections()]
        got = [(s.family, s.instances, s.methods, s.backends) for s in suite.selections]
        assert got == want
    fams = {s.family for s in _read_back(small[0]).selections}
    for f in fams:  # every method of the family once, each on its default backend
        fam = get_family(f)
        sels = [s for s in _read_back(small[0]).selections if s.family == f]
        assert sorted(m for s in sels for m in s.methods) == sorted(fam.methods)
        for s in sels:
            assert all(fam.methods[m].default_backend == s.backends[0] for m in s.methods)


def test_every_instance_valid(small):
    """Read back from the file, every instance passes its family's validate (parse_toml_suite
    resolves it), and what each generator promises holds, checked on the robot model."""
    for gs in small:
        _read_back(gs)  # raises InputError on an instance its family refuses
    for f in FAST:  # the generators' own draws pass validate (no redraw hides a bad one)
        fam = get_family(f)
        for robot in ("planar3r", "ur5"):
            for k in range(3):
                fam.resolve_params(fam.generate(np.random.default_rng([9, k]), robot), f)
    a, b = small
    for g in a.instances:
        if g.family == "min_time":
            r = load_robot(g.params["robot"])
            W = np.asarray(g.params["waypoints"])
            assert 2 <= len(W) <= 5
            assert all(r.within_limits(w) for w in W)
            assert g.params["velocity_scale"] == 1.0 and g.params["torque_scale"] == 1.0
        if g.family == "synthesis":
            lo, hi = g.params["x_range"]
            assert lo < hi and 0.5 <= g.params["tolerance_deg"] <= 5.0
    (t,) = b.instances
    r = load_robot("planar3r")
    p = t.params
    assert p["path"] == "line" and r.within_limits(p["start_q"])
    inst = get_family("ik_tracking").build(p)
    # the line passes through a singular configuration at its middle, or ends at one (a
    # workspace boundary): IK along it (the suite's own LM, problems/ik/tracking/instance.py)
    # meets a task Jacobian of inverse condition ≈ 0 at one of the two
    from problems.ik.tracking.instance import _local_ik

    K = len(inst.t) - 1
    q, conds = inst.q0.copy(), {}
    for k in [*range(0, K, 10), K // 2, K]:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = inst.R, inst.p[k]
        q = _local_ik(r, T, q, inst.rows)
        s = np.linalg.svd(r.jacobian(q)[inst.rows], compute_uv=False)
        conds[k] = s[-1] / s[0]
    assert min(conds[K // 2], conds[K]) < 1e-4, (conds[K // 2], conds[K])
    assert min(conds[k] for k in range(0, K // 4, 10)) > 1e-2  # not singular at the start


def test_settings_and_bad_input():
    gs = generate_set(
        ["ik_targets", "synthesis"], ["ur5"], count=1, seed=1, settings={"targets": 7}
    )
    by = {g.family: g.params for g in gs.instances}
    assert by["ik_targets"]["targets"] == 7 and "targets" not in by["synthesis"]
    bad = [
        {"family": ["nope"]},
        {"robot": ["no_such_robot"]},
        {"count": 0},
        {"seed": -1},
        {"settings": {"no_such_param": 1}},
        {"settings": {"targets": "many"}},
        {"family": ["ik_tracking"], "robot": ["planar2r"]},  # only robots that cannot run it
    ]
    for kw in bad:
        with pytest.raises(InputError):
            generate_set(**{"family": FAST, "robot": ["ur5"], **kw})


@pytest.mark.parametrize(
    "args, words",
    [
        (["--count", "0"], ["--count", "positive"]),
        (["--family", "nope"], ["unknown family 'nope'"]),
        (["--robot", "nope_arm"], ["unknown robot 'nope_arm'"]),
        (["--set", "targets"], ["KEY=VALUE"]),
        (["--set", "colour=1"], ["no selected family has a parameter 'colour'"]),
        (["--robot", "planar2r"], ["no ik_tracking instance", "2 joints"]),
        (["--seed", "x"], ["--seed", "invalid int"]),
    ],
)
def test_cli_bad_input(capsys, args, words):
    robot = [] if "--robot" in args else ["--robot", "ur5"]
    rc = main(["generate", "--family", "synthesis,ik_tracking", *robot, *args])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2 and not out
    assert len(lines) == 1 and lines[0].startswith("trajbench: error: "), lines
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_cli_writes_the_suite_and_skips_in_one_line(capsys):
    rc = main(
        ["generate", "--family", "ik_tracking", "--robot", "planar2r,planar3r", "--seed", "3"]
    )
    out, err = capsys.readouterr()
    assert rc == 0
    assert err.strip().splitlines() == [
        "trajbench: ik_tracking on planar2r: skipped: 2 joints: the tracked line is a x, y, φ "
        "pose task (at least 3 joints)"
    ]
    data = tomllib.loads(out)
    assert [i["name"] for i in data["instance"]] == ["ik_tracking-planar3r-s3-0"]
    api = tomllib.loads(generate_set(["ik_tracking"], ["planar2r", "planar3r"], seed=3).toml())
    assert data["instance"] == api["instance"] and data["case"] == api["case"]


def test_suite_listed(capsys):
    assert main(["list", "suites"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("generated:"))
    assert f"seed {GENERATED_SEED}" in line


def test_generated_suite_and_the_nightlys_share(monkeypatch):
    """The built-in suite ``generated`` is the fixed-seed set; the nightly runs the same cases
    (its repeat), beside its built-in selections (a small set stands in for the roster's)."""
    import bench.generate as bg
    import bench.suites as bs

    calls = []

    def small_set():
        calls.append(1)
        return generate_set(["synthesis", "min_time"], ["planar2r"], seed=GENERATED_SEED)

    monkeypatch.setattr(bg, "generated_set", small_set)
    monkeypatch.setattr(bs, "_GENERATED", None)
    gen = bs.load_suite("generated")
    names = {n for _, n in gen.user_instances}
    assert names == {f"synthesis-s{GENERATED_SEED}-0", f"min_time-planar2r-s{GENERATED_SEED}-0"}
    night = bs.builtin_suite("nightly")
    assert len(calls) == 1 and not night.user_instances  # drawn when expanded, not to name it
    night.complete()
    mine = [s for s in night.selections if set(s.instances) <= names]
    assert mine and all(s.repeat == bs.NIGHTLY_GENERATED_REPEAT for s in mine)
    assert night.user_instances == gen.user_instances
    assert {s.family for s in night.selections} > {s.family for s in mine}  # and the built-ins
    assert len(calls) == 1  # drawn once per process
    assert not bs.builtin_suite("nightly", generated=False).complete().user_instances
    jobs = bs.expand(bs.builtin_suite("nightly"), bs.Filters(family=["synthesis"]))
    assert f"synthesis-s{GENERATED_SEED}-0" in {j.instance for j in jobs}


def test_roster_covers_every_example_robot_data_file():
    """Every URDF the installed example-robot-data ships is in the roster or left out with a
    reason (none unreviewed); the roster loads, prismatic torsos included."""
    from problems.robots.erd import erd_urdfs
    from problems.robots.roster import ERD_ARMS, left_out, roster

    out = left_out()
    files = {e.name for e in erd_urdfs().values()}
    assert files == (files & set(ERD_ARMS)) | set(out)
    assert not [k for k, v in out.items() if "not yet reviewed" in v or not v]
    joints = {r.name: r.joints for r in roster()}
    assert {"tiago_no_hand", "pr2", "panda", "ur5"} <= set(joints)
    assert joints["tiago_no_hand"].startswith("P") and "P" in joints["stanford"]


def test_a_generator_that_gives_up_leaves_out_the_instance_not_the_robot(monkeypatch):
    fam = get_family("synthesis")
    real, calls = fam.generate, []

    def flaky(rng, robot):
        calls.append(1)
        if 2 <= len(calls) <= 4:  # every draw of instance 1 gives up
            raise ValueError("unlucky")
        return real(rng, robot)

    monkeypatch.setattr(fam, "generate", flaky)
    gs = generate_set(["synthesis"], count=3, seed=5)
    assert [g.index for g in gs.instances] == [0, 2]
    assert [(s.index, s.reason) for s in gs.skipped] == [(1, "unlucky")]

    def never(rng, robot):
        raise ValueError("cannot")

    monkeypatch.setattr(fam, "generate", never)
    with pytest.raises(InputError, match="cannot"):
        generate_set(["synthesis"], count=3, seed=5)
