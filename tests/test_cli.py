"""The command line as a new user meets it (issue 19 §3, §7, §8): filters select what exists,
every name gets a "did you mean", an empty selection says where the filters would match, the
listings are complete and copyable, a listing piped into ``head`` ends quietly, ``run
--report`` builds the report.

Selections and suite files are checked in-process through the functions ``run`` calls
(``load_suite``, ``expand``: every error there reaches the user as one line, exit 2, which
tests/test_cli_errors.py checks through the real CLI); argument errors through ``main``."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib

import pytest

from bench import backends as bk
from bench.cli import main
from bench.registry import InputError, families
from bench.suites import Filters, expand, load_suite
from tests.helpers import ROOT, bench_run

GOOD = (
    '[[case]]\nfamily = "min_time"\ninstances = ["single_joint_trapezoid"]\nmethods = ["toppra"]\n'
)


def _select(suite: str | None = None, **kw):
    flt = Filters(**kw)
    return expand(load_suite(suite, flt), flt)


def _error(fn, *a, **kw) -> str:
    with pytest.raises(InputError) as e:
        fn(*a, **kw)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


# ---------------------------------------------------------------- selections


def test_without_suite_the_filters_select_from_every_available_backend():
    """The issue's example: redundancy × panda_line_coarse × qp runs on every available QP
    backend, not on the quick suite's three."""
    jobs = _select(family=["redundancy"], instance=["panda_line_coarse"], method=["qp"])
    assert {j.backend for j in jobs} == set(bk.expand(("qp",)))
    assert len({j.backend for j in jobs}) > 3
    assert {j.settings for j in jobs} == {"default"}


def test_without_suite_an_instance_of_the_nightly_runs():
    jobs = _select(instance=["panda_line"])  # not in the quick suite
    assert {(j.family, j.instance) for j in jobs} == {("redundancy", "panda_line")}
    fam = families()["redundancy"]
    assert {j.method.split("(")[0] for j in jobs} == set(fam.methods)


def test_without_any_filter_run_is_the_quick_suite():
    assert load_suite(None, Filters()).name == "quick"
    assert load_suite(None, Filters(repeat=3, timeout=5.0)).name == "quick"
    assert load_suite(None, Filters(backend=["direct:daqp"])).name == "all"


@pytest.mark.parametrize(
    ("kw", "words"),
    [
        (
            {"suite": "quick", "family": ["redundancy"], "instance": ["panda_line"]},
            ["no case of suite quick", "--suite nightly holds", "drop --suite"],
        ),
        (
            {"suite": "quick", "backend": ["qpsolvers:osqp"]},
            ["no case of suite quick", "--suite nightly holds", "drop --suite"],
        ),
        (
            {"family": ["redundancy"], "instance": ["panda_100"]},
            ["no built-in case", "instance panda_100 is of family ik_targets, not redundancy"],
        ),
        ({"backend": ["casadi:hpipm"]}, ["casadi:hpipm is not available here"]),
        (
            {"method": ["lm"], "backend": ["toppra:seidel"]},
            ["no selected method runs on backend toppra:seidel", "min_time.toppra"],
        ),
        (
            {"family": ["min_time"], "method": ["dls"]},
            ["method dls is of family", "ik_targets", "not min_time"],
        ),
    ],
)
def test_an_empty_selection_says_where_it_searched_and_what_would_match(kw, words):
    msg = _error(_select, **kw)
    assert msg.startswith("the selection is empty")
    for w in words:
        assert w in msg, (w, msg)


@pytest.mark.parametrize(
    ("kw", "words"),
    [
        ({"family": ["redundncy"]}, ["unknown family 'redundncy'", "did you mean 'redundancy'?"]),
        (
            {"instance": ["panda_lin"]},
            ["did you mean 'panda_line'?", "accepted (redundancy):", "panda_line_coarse"],
        ),
        ({"method": ["dsl"]}, ["unknown method 'dsl'", "did you mean 'dls'?"]),
        (
            {"method": ["lm(schedul=chan)"]},
            ["unknown parameter 'schedul'", "did you mean 'schedule'?"],
        ),
        ({"backend": ["qpsolvers:osq"]}, ["did you mean 'qpsolvers:osqp'?"]),
        ({"settings": ["hgh_accuracy"]}, ["did you mean 'high_accuracy'?"]),
        ({"suite": "nightlly"}, ["unknown suite 'nightlly'", "did you mean 'nightly'?"]),
    ],
)
def test_every_name_gets_a_did_you_mean(kw, words):
    msg = _error(_select, **kw)
    for w in words:
        assert w in msg, (w, msg)


def test_an_unknown_instance_without_a_near_miss_is_listed_per_family():
    msg = _error(_select, instance=["zzzz"])
    for f in families().values():
        assert f"({f.name})" in msg


# ---------------------------------------------------------------- suite files with robots

ROBOT_ERRORS = {
    "no_source": ('[[robot]]\nname = "arm"\n' + GOOD, ["[[robot]] #1", "exactly one of"]),
    "unknown_key": (
        '[[robot]]\nname = "arm"\nexample_robot_data = "ur10"\ntol = "tool0"\n' + GOOD,
        ["unknown key 'tol'", "did you mean 'tool'?"],
    ),
    "missing_file": (
        '[[robot]]\nname = "arm"\nurdf = "nowhere.urdf"\n' + GOOD,
        ["nowhere.urdf", "does not exist"],
    ),
    "bad_link": (
        '[[robot]]\nname = "arm"\nexample_robot_data = "ur10"\ntool = "tool1"\n' + GOOD,
        ["tool link 'tool1'", "did you mean 'tool0'?"],
    ),
    "unknown_erd": (
        '[[robot]]\nname = "arm"\nexample_robot_data = "xarm8"\n' + GOOD,
        ["example_robot_data 'xarm8'", "did you mean 'xarm7'?", "list robots --available"],
    ),
    "builtin_name": (
        '[[robot]]\nname = "panda"\nexample_robot_data = "ur10"\n' + GOOD,
        ["robot name 'panda'", "built-in"],
    ),
    "twice": (
        '[[robot]]\nname = "a"\nexample_robot_data = "ur10"\n' * 2 + GOOD,
        ["[[robot]] #2", "already defined"],
    ),
    "dh_without_limits": (
        '[[robot]]\nname = "arm"\ndh = [[1, 0, 0, 0], [1, 0, 0, 0]]\n' + GOOD,
        ["needs 'q_limits'"],
    ),
    "dh_bad_joints": (
        '[[robot]]\nname = "arm"\ndh = [[1, 0, 0, 0]]\njoints = "RX"\nq_limits = [[-1, 1]]\n'
        + GOOD,
        ["'joints' must be 1 letters R"],
    ),
    "unknown_robot": (
        (
            '[[instance]]\nfamily = "ik_targets"\nname = "mine"\nrobot = "ur1"\n'
            '[[case]]\nfamily = "ik_targets"\ninstances = ["mine"]\n'
        ),
        ["unknown robot 'ur1'", "did you mean 'ur10'?", "[[robot]] table of the suite"],
    ),
    "not_redundant": (
        (
            '[[robot]]\nname = "arm"\nexample_robot_data = "ur10"\n'
            '[[instance]]\nfamily = "redundancy"\nname = "mine"\nrobot = "arm"\ntask = "pose"\n'
            '[[case]]\nfamily = "redundancy"\ninstances = ["mine"]\n'
        ),
        ["robot arm", "no redundancy"],
    ),
    "waypoint_outside": (
        (
            '[[instance]]\nfamily = "min_time"\nname = "mine"\nrobot = "ur5"\n'
            "waypoints = [[0, 0, 0, 0, 0, 0], [0, 0, 4, 0, 0, 0]]\n"
            '[[case]]\nfamily = "min_time"\ninstances = ["mine"]\n'
        ),
        ["waypoint 1", "joint 3 (elbow_joint) = 4", "[-3.14159, 3.14159] rad"],
    ),
    "urdf_path_as_robot": (
        (
            '[[instance]]\nfamily = "ik_targets"\nname = "mine"\nrobot = "urdf:arm.urdf"\n'
            '[[case]]\nfamily = "ik_targets"\ninstances = ["mine"]\n'
        ),
        ["is a URDF file, not a robot name", "[[robot]] table", 'urdf = "arm.urdf"'],
    ),
    "case_key_typo": (GOOD + 'method = ["qp"]\n', ["did you mean 'methods'?"]),
    "instance_in_case_typo": (
        GOOD.replace("single_joint_trapezoid", "single_joint_trapezod"),
        ["did you mean 'single_joint_trapezoid'?", "family min_time"],
    ),
}


@pytest.mark.parametrize("name", sorted(ROBOT_ERRORS))
def test_a_bad_suite_file_is_one_line_naming_the_file(tmp_path, name):
    text, words = ROBOT_ERRORS[name]
    f = tmp_path / "suite.toml"
    f.write_text(text)

    def load():
        s = load_suite(str(f))
        expand(s, Filters())

    msg = _error(load)
    for w in [str(f)] * (name != "instance_in_case_typo") + words:
        assert w in msg, (w, msg)


def test_a_suite_robot_is_found_beside_the_suite_file(tmp_path, monkeypatch):
    from tests.test_user_robots import UR10

    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.urdf").write_bytes(UR10.read_bytes())
    f = tmp_path / "suite.toml"
    f.write_text(
        '[[robot]]\nname = "arm"\nurdf = "robots/arm.urdf"\ntool = "tool0"\n'
        '[[instance]]\nfamily = "ik_targets"\nname = "mine"\nrobot = "arm"\ntargets = 5\n'
        '[[case]]\nfamily = "ik_targets"\ninstances = ["mine"]\nmethods = ["lm"]\n'
    )
    monkeypatch.chdir(ROOT)  # another working folder: the path is the suite's
    jobs = expand(load_suite(str(f)), Filters())
    robot = dict(jobs[0].params)["robot"]
    assert dict(robot)["urdf"] == str(tmp_path / "robots" / "arm.urdf")


# ---------------------------------------------------------------- listings and arguments


def test_list_instances_is_valid_toml_holding_every_definition_whole(capsys):
    assert main(["list", "instances"]) == 0
    out = capsys.readouterr().out
    listed = {(t["family"], t["name"]): t for t in tomllib.loads(out)["instance"]}
    for f in families().values():
        for name, over in f.instances.items():
            t = dict(listed[(f.name, name)])
            del t["family"], t["name"]
            assert t == {k: v for k, v in over.items() if v is not None}, (f.name, name)


def test_list_backends_shows_each_available_backend_once(capsys):
    assert main(["list", "backends"]) == 0
    lines = capsys.readouterr().out.splitlines()[1:-1]
    names = [ln.split()[0] for ln in lines]
    assert len(names) == len(set(names))
    assert set(names) == {b.name for b in bk.backend_table() if b.available}
    assert "casadi:hpipm" not in names
    assert main(["list", "backends", "--all"]) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("casadi:fatrop ")]
    assert len(rows) == 1 and "qp, nlp" in rows[0] and "as nlp" in rows[0]
    assert "casadi:hpipm" in out


def test_list_robots_available_names_example_robot_data_urdfs_with_joint_counts(capsys):
    assert main(["list", "robots", "--available"]) == 0
    out = capsys.readouterr().out
    rows = {ln.split()[0]: ln for ln in out.splitlines() if ln.startswith(("ur10_robot", "xarm7"))}
    assert rows["ur10_robot"].split()[1] == "6" and "(also: ur10)" in rows["ur10_robot"]
    assert rows["xarm7"].split()[1] == "7"
    assert any(ln.startswith("panda* ") for ln in out.splitlines())  # robot = "panda": built in
    assert "qdd_max   15, 7.5, 10, 12.5, 15, 20, 20" in out  # the Panda's


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["run", "--famly", "redundancy"], ["--famly redundancy", "did you mean '--family'?"]),
        (["run", "--bogus"], ["unrecognized argument: --bogus", "trajbench run --help"]),
        (["list", "robts"], ["invalid choice: 'robts'", "did you mean 'robots'?"]),
        (["rn"], ["invalid choice: 'rn'", "did you mean 'run'?"]),
        (["run", "--repeat", "two"], ["argument --repeat: invalid int value: 'two'"]),
    ],
)
def test_argument_errors_are_one_line_without_a_doubled_prefix(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajbench: error: ")
    assert not err[0].startswith("trajbench: error: trajbench")
    for w in words:
        assert w in err[0], (w, err[0])


def test_run_help_says_what_run_without_suite_does(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "Without --suite, the filters select from every built-in instance" in out
    assert "with no filter at all, run runs the quick suite" in out


@pytest.mark.parametrize("what", ["instances", "robots", "backends"])
def test_a_listing_into_a_closed_pipe_ends_quietly(what):
    """`trajbench list ... | head`: the reader is gone before the first line is written."""
    r, w = os.pipe()
    os.close(r)
    try:
        p = subprocess.run(
            [sys.executable, "-m", "bench", "list", what],
            stdout=w,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
            timeout=120,
            check=False,
        )
    finally:
        os.close(w)
    assert p.returncode == 0 and p.stderr == "", p.stderr


def test_run_report_builds_the_report(tmp_path):
    p = bench_run(
        "run", "--family", "testqp", "--instance", "box", "--backend", "direct:daqp",
        "--executor", "serial", "--no-rerun", "--out", str(tmp_path), "--run-id", "r",
        "--report",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    assert (tmp_path / "r" / "report" / "index.md").is_file()
    assert (tmp_path / "r" / "report" / "index.html").is_file()
    assert "report:" in p.stdout
