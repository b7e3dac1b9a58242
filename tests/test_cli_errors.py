"""Bad input (CLI flags and TOML suites) exits 2 with exactly one stderr line naming the problem.

Each case runs ``python -m bench`` in a subprocess (TRAJBENCH_TEST_BACKENDS=1) and checks: exit
code 2, one non-empty line on stderr starting ``trajbench: error:``, the expected words in it,
no traceback, and no run folder left behind for errors caught before the run starts.
"""

from __future__ import annotations

import subprocess

import pytest

from tests.helpers import ROOT, bench_popen

RUN = ["run", "--family", "testqp", "--executor", "serial"]

GOOD_CASE = '[[case]]\nfamily = "testqp"\ninstances = ["box"]\nmethods = ["qp"]\n'


def _float_param():
    """(family, parameter) of some registered family's float parameter, for non-finite tests."""
    from bench.registry import families  # the real families: no test backends needed

    for fam in families().values():
        for p in fam.params:
            if p.type == "float":
                return fam.name, p.name
    return None


FP = _float_param()

TOML = {
    "malformed": (
        'name = "x"\nrepeat = 2\n[[case]\nfamily = "testqp"\n',
        ["malformed TOML", "line 3"],
    ),
    "unknown_family": (
        '[[case]]\nfamily = "nope"\ninstances = ["box"]\n',
        ["unknown family 'nope'", "testqp"],
    ),
    "unknown_instance": (
        '[[case]]\nfamily = "testqp"\ninstances = ["cube"]\n',
        ["unknown instance 'cube'", "box"],
    ),
    "wrong_type_repeat": ('repeat = "five"\n' + GOOD_CASE, ["'repeat'", "positive integer"]),
    "zero_repeat": ("repeat = 0\n" + GOOD_CASE, ["'repeat'", "positive integer"]),
    "nan_repeat": ("repeat = nan\n" + GOOD_CASE, ["'repeat'", "positive integer"]),
    "missing_instances": (
        '[[case]]\nfamily = "testqp"\nmethods = ["qp"]\n',
        ["missing required key 'instances'"],
    ),
    "missing_family": ('[[case]]\ninstances = ["box"]\n', ["missing required key 'family'"]),
    "no_cases": ('name = "empty"\n', ["no [[case]]"]),
    "unknown_case_key": (GOOD_CASE + 'solver = "x"\n', ["unknown key 'solver'"]),
    "unknown_top_key": ('colour = "red"\n' + GOOD_CASE, ["unknown top-level key 'colour'"]),
    "wrong_type_instances": (
        '[[case]]\nfamily = "testqp"\ninstances = 3\n',
        ["'instances'", "list of strings"],
    ),
    "instance_bad_choice": (
        '[[instance]]\nfamily = "testqp"\nname = "mine"\nproblem = "cube"\n'
        + GOOD_CASE.replace('"box"', '"mine"'),
        ["parameter 'problem'", "box, equality, inequality"],
    ),
    "instance_unknown_param": (
        '[[instance]]\nfamily = "testqp"\nname = "mine"\nsize = 3\n' + GOOD_CASE,
        ["unknown parameter 'size'"],
    ),
    "instance_wrong_type": (
        '[[instance]]\nfamily = "testqp"\nname = "mine"\nproblem = 3\n' + GOOD_CASE,
        ["parameter 'problem'", "got 3"],
    ),
    "unknown_settings": ('settings = ["fastest"]\n' + GOOD_CASE, ["unknown settings 'fastest'"]),
    "unknown_backend": (GOOD_CASE + 'backends = ["magic:qp"]\n', ["unknown backend 'magic:qp'"]),
    "unknown_method": (
        '[[case]]\nfamily = "testqp"\ninstances = ["box"]\nmethods = ["newton"]\n',
        ["unknown method 'newton'", "qp"],
    ),
}
if FP:
    fam, prm = FP
    TOML["non_finite_inf"] = (
        f'[[instance]]\nfamily = "{fam}"\nname = "mine"\n{prm} = inf\n'
        f'[[case]]\nfamily = "{fam}"\ninstances = ["mine"]\n',
        [f"parameter '{prm}'", "finite", "inf"],
    )
    TOML["non_finite_nan"] = (
        f'[[instance]]\nfamily = "{fam}"\nname = "mine"\n{prm} = nan\n'
        f'[[case]]\nfamily = "{fam}"\ninstances = ["mine"]\n',
        [f"parameter '{prm}'", "finite", "nan"],
    )

FLAGS = {
    "unknown_family": (["run", "--family", "nope"], ["unknown family 'nope'"]),
    "unknown_instance": (RUN + ["--instance", "cube"], ["unknown instance 'cube'"]),
    "unknown_method": (RUN + ["--method", "newton"], ["unknown method 'newton'"]),
    "unknown_method_param": (
        RUN + ["--method", "qp(speed=3)"],
        ["unknown parameter 'speed'", "method qp"],
    ),
    "malformed_method": (RUN + ["--method", "qp(speed)"], ["malformed method", "key=value"]),
    "unknown_backend": (RUN + ["--backend", "magic:qp"], ["unknown backend 'magic:qp'"]),
    "unknown_settings": (
        RUN + ["--settings", "fastest"],
        ["unknown settings 'fastest'", "default"],
    ),
    "unknown_suite": (["run", "--suite", "weekly"], ["unknown suite 'weekly'", "quick"]),
    "missing_suite_file": (["run", "--suite", "nowhere.toml"], ["'nowhere.toml' does not exist"]),
    "negative_repeat": (RUN + ["--repeat", "-1"], ["--repeat", "positive integer"]),
    "non_integer_repeat": (RUN + ["--repeat", "two"], ["--repeat", "invalid int value"]),
    "negative_timeout": (RUN + ["--timeout", "-5"], ["--timeout", "positive"]),
    "zero_timeout": (RUN + ["--timeout", "0"], ["--timeout", "positive"]),
    "inf_timeout": (RUN + ["--timeout", "inf"], ["--timeout", "positive"]),
    "nan_timeout": (RUN + ["--timeout", "nan"], ["--timeout", "positive"]),
    "text_timeout": (RUN + ["--timeout", "soon"], ["--timeout", "invalid float value"]),
    "zero_workers": (RUN + ["--workers", "0"], ["--workers", "positive integer"]),
    "scheduler_without_dask": (
        RUN + ["--scheduler", "tcp://127.0.0.1:8786"],
        ["--scheduler needs --executor dask"],
    ),
    "unknown_executor": (["run", "--executor", "cloud"], ["--executor", "serial"]),
    "empty_selection": (
        RUN + ["--suite", "quick", "--settings", "low_accuracy"],
        ["selection is empty", "suite quick", "drop --suite"],
    ),
    "bad_run_id": (RUN + ["--run-id", "a/b"], ["--run-id 'a/b'"]),
    "resume_nothing": (
        RUN + ["--resume", "--run-id", "never-ran"],
        ["--resume", "no interrupted run"],
    ),
    "unknown_list": (["list", "planets"], ["invalid choice: 'planets'"]),
    "compare_missing": (["compare", "/nonexistent/a", "/nonexistent/b"], ["does not exist"]),
    "compare_not_run": (
        ["compare", str(ROOT / "bench"), str(ROOT / "tests")],
        ["not a run folder"],
    ),
    "nightly_bad_baseline": (["nightly", "--baseline", "/nonexistent/base"], ["does not exist"]),
}


def _run(args, cwd):
    return bench_popen(*args, cwd=cwd)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Every bad input at once (4 at a time): name -> (CompletedProcess, out folder)."""
    from concurrent.futures import ThreadPoolExecutor

    def one(item):
        kind, name, d = item
        if kind == "toml":
            f = d / "suite.toml"
            f.write_text(TOML[name][0])
            args = ["run", "--suite", str(f), "--executor", "serial"]
        else:
            args = list(FLAGS[name][0])
        if args[0] in ("run", "nightly"):
            args += ["--out", str(d / "out")]
        pr = _run(args, d)
        out, err = pr.communicate(timeout=60)
        return (kind, name), (subprocess.CompletedProcess(args, pr.returncode, out, err), d)

    # folders made here, one at a time: tmp_path_factory is not thread-safe (parallel first
    # calls each create a base folder and then reject each other's paths)
    items = [
        (k, n, tmp_path_factory.mktemp(f"{k}_{n}"))
        for k, n in [("toml", n) for n in TOML] + [("flag", n) for n in FLAGS]
    ]
    with ThreadPoolExecutor(4) as ex:
        return dict(ex.map(one, items))


def _check(p, words):
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith("trajbench: error: "), lines[0]
    assert not lines[0].startswith("trajbench: error: trajbench"), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_enough_cases():
    assert len(FLAGS) + len(TOML) >= 15
    assert FP is not None, "no registered family has a float parameter to test inf/nan on"


@pytest.mark.parametrize("name", sorted(TOML))
def test_bad_toml(results, name):
    p, d = results[("toml", name)]
    located = name not in (
        "unknown_backend",
        "unknown_settings",
        "unknown_instance",
        "unknown_method",
        "unknown_family",
    )  # these name the value, not file
    _check(p, [str(d / "suite.toml")] * located + TOML[name][1])
    assert not (d / "out").exists()


@pytest.mark.parametrize("name", sorted(FLAGS))
def test_bad_flags(results, name):
    p, d = results[("flag", name)]
    _check(p, FLAGS[name][1])
    assert not (d / "out").exists() or not any((d / "out").iterdir())
