"""Method parameters from the command line, the API and a suite file (issue 28 §1): a spec is
resolved in the family the filters name or imply, and its error names that family's
parameters; a list of specs splits outside parentheses; a spec with parameters as a filter
runs that variant on what the other filters select; the sweep shorthand; labels that state
what ran. Selections are expanded in-process (nothing runs)."""

from __future__ import annotations

import shlex
from collections import Counter

import pytest

from bench import api
from bench.cli import build_parser
from bench.registry import InputError
from bench.suites import Filters, expand, load_suite, parse_toml_suite


def _jobs(cmdline: str):
    """The jobs ``trajbench run CMDLINE`` would run, parsed as the CLI parses them."""
    a = build_parser().parse_args(["run", *shlex.split(cmdline)])
    flt = Filters.from_args(a)
    return expand(load_suite(a.suite, flt), flt)


def _labels(cmdline: str) -> Counter:
    return Counter((j.family, j.method_label) for j in _jobs(cmdline))


def _error(cmdline: str) -> str:
    with pytest.raises(InputError) as e:
        _jobs(cmdline)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    ("family", "spec", "other"),
    [("ik_tracking", "dls(k=0.01)", "ik_targets"), ("ik_targets", "dls(lam=0.1)", "ik_tracking")],
)
def test_dls_parameters_work_with_their_family_and_name_it_without(family, spec, other):
    assert set(_labels(f'--family {family} --method "{spec}"')) == {(family, spec)}
    # without --family: one line that says whose spec it is and each family's parameters
    msg = _error(f'--method "{spec}"')
    assert f"is {family}" in msg and f"--family {family}" in msg, msg
    assert "k (float" in msg and "lam (float" in msg, msg
    # with the other family: that family's parameters, and where the spec belongs
    msg = _error(f'--family {other} --method "{spec}"')
    assert msg.startswith(f"family {other}: method dls: unknown parameter"), msg
    own = "lam" if other == "ik_targets" else "k"
    assert "accepted: " in msg and f"{own} (float" in msg.split("accepted: ", 1)[1], msg
    assert f"--family {family}" in msg, msg


def test_an_instance_implies_the_family_of_a_spec():
    labels = _labels('--instance planar3r_shoulder_e0.01 --method "dls(k=0.01)"')
    assert set(labels) == {("ik_tracking", "dls(k=0.01)")}


def test_specs_split_at_commas_outside_parentheses_and_run_on_every_selected_case():
    labels = _labels('--suite quick --method "qp_tube(k_w=10),qp_tube(k_w=100,tube=0.9)"')
    quick = _labels("--suite quick --method qp_tube")
    assert set(labels) == {
        ("redundancy", "qp_tube(k_w=10)"),
        ("redundancy", "qp_tube(k_w=100,tube=0.9)"),
    }
    # each variant runs where the quick suite runs qp_tube: same instances and backends
    where = {(j.instance, j.backend) for j in _jobs("--suite quick --method qp_tube")}
    for lab in labels:
        assert labels[lab] == sum(quick.values())
    assert {
        (j.instance, j.backend) for j in _jobs('--suite quick --method "qp_tube(k_w=10)"')
    } == where


def test_a_variant_as_a_filter_runs_without_suite_too():
    jobs = _jobs('--family redundancy --instance planar3r_line --method "qp_tube(k_w=10)"')
    assert jobs and {j.method_label for j in jobs} == {"qp_tube(k_w=10)"}


def test_a_spec_the_suite_holds_selects_only_its_own_cases():
    jobs = _jobs('--suite quick --method "lm(schedule=sugihara)"')
    assert {j.method_label for j in jobs} == {"lm(schedule=sugihara)"}
    assert {j.backend for j in jobs} == {"numpy"}  # not lm's casadi:codegen case of quick


def test_a_sweep_runs_each_value_and_its_rows_say_what_they_ran():
    labels = _labels('--suite quick --method "qp_tube(k_w=10|100|1000)"')
    assert set(labels) == {("redundancy", f"qp_tube(k_w={v})") for v in (10, 100, 1000)}
    toml = {
        "case": [
            {"family": "redundancy", "instances": ["planar3r_line"],
             "methods": ["qp_tube(k_w=10|1000)", "pinv"], "backends": ["direct:daqp"]}
        ]
    }  # fmt: skip
    suite = parse_toml_suite(toml, "sweep.toml")
    got = {j.method_label for j in expand(suite, Filters())}
    assert got == {"qp_tube(k_w=10)", "qp_tube(k_w=1000)", "pinv"}


def test_a_suite_file_spec_is_checked_in_its_family_naming_the_table():
    toml = {
        "case": [{"family": "ik_targets", "instances": ["panda_100"], "methods": ["dls(k=0.01)"]}]
    }
    with pytest.raises(InputError) as e:
        parse_toml_suite(toml, "bad.toml")
    msg = str(e.value)
    assert msg.startswith("bad.toml: [[case]] #1: family ik_targets: method dls"), msg
    assert "accepted: lam (float" in msg


def test_the_api_splits_a_string_of_specs_as_the_cli_does():
    assert api.names("qp_tube(k_w=10,tube=0.9),dls") == ["qp_tube(k_w=10,tube=0.9)", "dls"]
    assert api.names(["a(x=1,y=2)", "b,c"]) == ["a(x=1,y=2)", "b", "c"]


def test_compare_matches_a_label_of_before_with_the_label_that_states_the_default(tmp_path):
    """A run of before issue 28 wrote ``qp_ls`` for ``qp_ls(orientation=task)`` (the default):
    compared with a run that states it, the case matches — no case "gone" (a regression when
    it was successful) and none "added"."""
    import json
    import shutil

    import pandas as pd

    from bench.gate.compare import compare_runs
    from tests.helpers import bench_run

    p = bench_run(
        *("run", "--family", "synthesis", "--instance", "sin_m10", "--method"),
        *("qp_ls(orientation=task)", "--backend", "direct:daqp", "--executor", "serial"),
        *("--no-rerun", "--out", str(tmp_path), "--run-id", "new"),
    )
    assert p.returncode == 0, p.stderr[-2000:]
    new, old = tmp_path / "new", tmp_path / "old"
    shutil.copytree(new, old)
    df = pd.read_csv(old / "synthesis.csv", dtype=str, keep_default_na=False)
    assert set(df["method"]) == {"qp_ls(orientation=task)"}
    df["method"] = "qp_ls"  # as an older run labelled it
    df.to_csv(old / "synthesis.csv", index=False)
    meta = json.loads((old / "run.json").read_text())
    del meta["families"]["synthesis"]["method_params"]  # an older run.json
    (old / "run.json").write_text(json.dumps(meta))
    kinds = {c.kind for c in compare_runs(old, new).changes}
    assert not kinds & {"gone", "added"}, kinds
