"""Equal-budget tuning (bench/tune/, issue 27): declared search spaces checked against their
Params, the study's rules (trial 0 the defaults, an inadmissible trial never wins, the grid
within the budget) on closed-form objectives, and ``trajbench tune`` end to end on a tiny
redundancy instance: trials as normal cases, tuned.toml that ``run`` accepts and that
reproduces the tuned row, the same study on the process and Dask executors."""

from __future__ import annotations

import json
import math
import tomllib

import pandas as pd
import pytest

from bench.registry import (
    Choice,
    IntRange,
    LogRange,
    Param,
    Range,
    families,
    resolve_method,
)
from bench.tune.run import trial_spec
from bench.tune.study import (
    Study,
    TrialRecord,
    TrialResult,
    grid_values,
    make_grid,
    winner,
)
from tests.helpers import bench_run

FAMILY = "redundancy"
INSTANCE = "planar3r_line"  # a 3-joint planar arm, 1000 steps: a case takes ~0.2 s


# ---------------------------------------------------------------- declared spaces


@pytest.mark.parametrize(
    "make, why",
    [
        (lambda: Param("k", "float", 1.0, "", min=0.0, space=LogRange(0.0, 1.0)), "low > 0"),
        (lambda: Param("k", "float", 1.0, "", min=0.0, space=Range(1.0, 1.0)), "low < high"),
        (lambda: Param("k", "float", 1.0, "", max=5.0, space=Range(0.0, 10.0)), "range"),
        (lambda: Param("k", "float", 1.0, "", min=0.5, space=LogRange(0.1, 1.0)), "range"),
        (lambda: Param("n", "int", 3, "", space=Range(0.0, 1.0)), "type float"),
        (lambda: Param("n", "int", 3, "", space=IntRange(1.5, 4)), "integers"),
        (lambda: Param("n", "int", 3, "", min=2, space=IntRange(1, 4)), "range"),
        (lambda: Param("k", "float", 1.0, "", space=IntRange(1, 4)), "type int"),
        (lambda: Param("s", "str", "a", "", choices=("a", "b"), space=Choice("a", "c")), "'c'"),
        (lambda: Param("s", "str", "a", "", space=Choice("a")), "two or more"),
        (lambda: Param("k", "float", 1.0, "", space=Choice(1.0, "x")), "'x'"),
        (lambda: Param("v", "list[float]", [1.0], "", space=Range(0.0, 1.0)), "type float"),
    ],
)
def test_a_space_that_does_not_fit_its_param_is_refused(make, why):
    with pytest.raises(ValueError, match=why):
        make()


def test_spaces_that_fit_are_accepted():
    assert Param("k", "float", 1.0, "", min=0.0, space=LogRange(1e-2, 1e2)).space.low == 1e-2
    assert Param("n", "int", 3, "", min=1, space=IntRange(1, 400, log=True)).space.log
    assert Param("b", "bool", True, "", space=Choice(True, False)).space.values == (True, False)


def _declared():
    for fam in families().values():
        for m in fam.methods.values():
            for p in m.params:
                if p.space is not None:
                    yield fam, m, p


def test_methods_peers_included_declare_spaces():
    """Every family but the harness's test family has tunable methods, and peers declare
    spaces as our methods do (issue 27 §1)."""
    found = {(f.name, m.name, m.peer) for f, m, _ in _declared()}
    fams = {f for f, _, _ in found}
    assert {"redundancy", "ik_tracking", "ik_targets", "synthesis", "min_time"} <= fams
    assert ("redundancy", "pink", True) in found
    assert ("ik_targets", "tracik", True) in found


@pytest.mark.parametrize("fam, method, param", [(f, m, p) for f, m, p in _declared()],
                         ids=lambda x: getattr(x, "name", ""))  # fmt: skip
def test_every_value_of_a_declared_space_runs_as_a_method_spec(fam, method, param):
    """A tuned value reaches the worker as spec text (``qp_tube(k_w=123.4)``): every grid value
    of every declared space is parsed back to itself by the method's own Param."""
    for v in grid_values(param.space, 5):
        rec = TrialRecord(1, {param.name: v}, "sampled")
        target = type("T", (), {"method": method.name, "fixed": {}, "base": method.name})
        spec = trial_spec(target, rec)
        _, params, _ = resolve_method(fam, spec)
        assert params[param.name] == v, spec


def test_grid_stays_within_the_budget_and_spans_each_space():
    g = make_grid({"a": LogRange(1.0, 1e4)}, 29)
    assert len(g["a"]) == 29 and g["a"][0] == 1.0 and g["a"][-1] == 1e4
    ratios = [b / a for a, b in zip(g["a"], g["a"][1:])]
    assert max(ratios) / min(ratios) < 1.01  # geometric (up to the 4-digit rounding)
    g = make_grid({"a": Range(0.0, 1.0), "b": Choice("x", "y", "z")}, 29)
    assert g["b"] == ["x", "y", "z"] and len(g["a"]) == 9  # 9 × 3 = 27 ≤ 29
    g = make_grid({"a": Range(0.0, 1.0), "b": LogRange(1.0, 10.0)}, 29)
    assert len(g["a"]) * len(g["b"]) <= 29 and min(map(len, g.values())) == 5
    assert make_grid({"n": IntRange(1, 3), "b": Choice(True, False)}, 29) == {
        "n": [1, 2, 3],
        "b": [True, False],
    }
    assert make_grid({"a": Range(0, 1), "b": Range(0, 1), "c": Range(0, 1)}, 29) is None


# ---------------------------------------------------------------- the study's rules


def _bowl(params) -> TrialResult:
    """Closed form: value −(log10 a − 1)², best at a = 10, admissible only for a ≤ 5, so the
    constrained optimum is a = 5 with value −(log10 5 − 1)² = −0.0916."""
    a = params["a"]
    return TrialResult(-((math.log10(a) - 1) ** 2), 0.0 if a <= 5 else 1.0, 1e-3, 1e-3)


def _drive(st: Study, f, batch: int = 2) -> Study:
    while not st.exhausted():
        for rec in st.ask(batch):
            prev = st.repeat_of(rec)
            st.tell(rec, prev.result if prev else f(rec.params))
    return st


@pytest.mark.parametrize("sampler", ["tpe", "grid"])
def test_an_inadmissible_trial_never_wins_and_the_constrained_optimum_is_found(sampler):
    st = _drive(Study({"a": LogRange(1e-3, 1e3)}, {"a": 1.0}, "higher", 30, 3, sampler), _bowl)
    assert len(st.records) == 30 and st.kind == sampler
    assert st.records[0].origin == "default" and st.records[0].params == {"a": 1.0}
    best = st.winner()
    assert best.result.admissible and best.params["a"] <= 5
    better = [r for r in st.records if r.result.value > best.result.value]
    assert better and all(not r.result.admissible for r in better)  # the constraint mattered
    assert best.result.value > -0.0916 - 0.1  # near the closed-form constrained optimum


def test_tpe_learns_from_the_constraint():
    """Value log10 a grows to the end of the space, admissible only for a ≤ 1: after its
    random start-up trials, TPE told of the violation samples a > 1 far less often than when
    it is not told (the value alone pulls it to a = 1000)."""

    def share_infeasible(violation_told: bool) -> float:
        def f(p):
            bad = float(p["a"] > 1.0)
            return TrialResult(math.log10(p["a"]), bad if violation_told else 0.0, 1e-3, 1e-3)

        st = _drive(Study({"a": LogRange(1e-3, 1e3)}, {"a": 1e-2}, "higher", 40, 5, "tpe"), f)
        late = st.records[15:]
        return sum(r.params["a"] > 1.0 for r in late) / len(late)

    told, untold = share_infeasible(True), share_infeasible(False)
    assert untold > 0.9 and told < 0.75 * untold, (told, untold)


def test_winner_rules():
    def rec(n, value, violation=0.0, time_s=1.0):
        return TrialRecord(n, {}, "sampled", TrialResult(value, violation, time_s, 0.0))

    recs = [rec(0, 5.0), rec(1, 9.0, violation=0.5), rec(2, 7.0, time_s=2.0), rec(3, 7.0)]
    assert winner(recs, "higher").number == 3  # 9.0 fails its task; 7.0 tied, faster wins
    assert winner(recs, "lower").number == 0
    assert winner([rec(0, 1.0, violation=1.0), rec(1, math.nan)], "higher") is None


def test_a_grid_smaller_than_the_budget_stops_early_and_repeats_are_not_rerun():
    calls = []

    def f(p):
        calls.append(p)
        return TrialResult(float(p["n"]), 0.0, 1.0, 1.0)

    st = _drive(Study({"n": IntRange(1, 3)}, {"n": 2}, "higher", 30, 0, "grid"), f)
    assert len(st.records) == 4  # the defaults + a grid of three points
    assert [r.origin for r in st.records].count("repeat of trial 0") == 1  # n = 2 again
    assert len(calls) == 3 and st.winner().params == {"n": 3}


def test_a_default_outside_the_space_still_competes():
    """A sentinel default (``k = 0``: the schedule's own) lies outside LogRange: trial 0 runs
    it and can win, though optuna is not told of it."""
    st = _drive(
        Study({"k": LogRange(1e-3, 1.0)}, {"k": 0.0}, "lower", 6, 0, "tpe"),
        lambda p: TrialResult(p["k"], 0.0, 1.0, 1.0),
    )
    assert st.records[0].params == {"k": 0.0} and st.winner().number == 0


# ---------------------------------------------------------------- trajbench tune end to end


def _tune(out, *args, timeout=240):
    return bench_run(
        "tune", "--family", FAMILY, "--method", "pinv,gradient_projection", "--out", str(out),
        "--no-rerun", *args, timeout=timeout,
    )  # fmt: skip


@pytest.fixture(scope="module")
def per_instance(tmp_path_factory):
    """A per-instance tune on the serial executor, evaluated by ``run --suite tuned.toml``."""
    out = tmp_path_factory.mktemp("tune")
    p = _tune(out, "--instance", INSTANCE, "--trials", "4", "--seed", "5", "--executor",
              "serial", "--run-id", "serial")  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    return out


def test_tune_records_the_study_and_runs_each_trial_as_a_case(per_instance):
    d = per_instance / "serial"
    meta = json.loads((d / "run.json").read_text())
    assert meta["kind"] == "tune" and meta["status"] == "complete"
    study = meta["study"]
    assert study["split"] == "per instance" and "train = test" in study["label"]
    by = {s["method"]: s for s in study["studies"]}
    assert by["pinv"]["won"] == "nothing to tune" and by["pinv"]["trials"] == 0
    gp = by["gradient_projection"]
    assert gp["budget"] == 4 and gp["trials"] == 4 and gp["sampler"] == "grid"
    assert gp["space"] == {"gain": {"kind": "log", "type": "float", "low": 0.01, "high": 100.0}}
    log = gp["trial_log"]
    assert [t["origin"] for t in log][0] == "default" and len(log) == 4
    rows = pd.read_csv(d / "redundancy.csv")
    # one case per distinct trial, labelled by it (a grid point at the default repeats trial 0)
    distinct = [t for t in log if not t["origin"].startswith("repeat of trial")]
    assert len(rows) == len(distinct) >= 3 and rows["method"].is_unique
    for t in log:  # every trial's value is its case's primary metric
        label = "gradient_projection" if t["params"] == log[0]["params"] else (
            f"gradient_projection(gain={t['params']['gain']:g})"
        )  # fmt: skip
        row = rows[rows["method"] == label].iloc[0]
        assert t["value"] == pytest.approx(row["w_gain_vs_pinv_pct"], rel=1e-12)
        assert t["admissible"] == bool(row["meets_task"])
    best = max((t for t in log if t["admissible"]), key=lambda t: t["value"])
    assert gp["value"] == best["value"]
    assert gp["won"] in ("tuned", "default") and gp["value"] >= log[0]["value"]


def test_tuned_suite_runs_and_reproduces_the_tuned_row(per_instance):
    """The evaluation is ``run --suite tuned.toml`` (bench/run.py): default and tuned rows,
    the tuning recorded in its run.json, the tuned row's value the best trial's."""
    d = per_instance / "serial"
    suite = tomllib.loads((d / "tuned.toml").read_text())
    assert suite["tuning"]["trials"] == 4 and [i["name"] for i in suite["instance"]] == [INSTANCE]
    gp = next(s for s in suite["tuning"]["studies"] if s["method"] == "gradient_projection")
    ev = per_instance / "serial-eval"
    meta = json.loads((ev / "run.json").read_text())
    assert meta["command"].startswith(f"trajbench run --suite {d / 'tuned.toml'}")
    assert meta["tuning"]["studies"][1]["tuned"] == gp["tuned"]  # recorded for the report
    rows = pd.read_csv(ev / "redundancy.csv").set_index("method")
    assert {"pinv", "gradient_projection", gp["tuned"]} <= set(rows.index)
    assert rows.loc[gp["tuned"], "w_gain_vs_pinv_pct"] == pytest.approx(gp["value"], abs=1e-9)
    assert rows.loc["gradient_projection", "w_gain_vs_pinv_pct"] == pytest.approx(
        gp["default_value"], abs=1e-9
    )


def test_tune_over_a_training_set_writes_a_suite_of_the_test_set(tmp_path):
    from bench.suites import Filters, expand, load_suite

    p = _tune(tmp_path, "--tune-on", "planar3r_line", "--evaluate-on", "planar3r_circle",
              "--trials", "3", "--workers", "2", "--run-id", "split", "--no-evaluate")  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    meta = json.loads((tmp_path / "split" / "run.json").read_text())
    assert meta["study"]["split"] == "disjoint" and meta["workers"] == 2
    assert meta["study"]["label"] == "tuned on 1 instance, evaluated on 1 other"
    assert set(pd.read_csv(tmp_path / "split" / "redundancy.csv")["instance"]) == {"planar3r_line"}
    gp = next(s for s in meta["study"]["studies"] if s["method"] == "gradient_projection")
    suite = load_suite(str(tmp_path / "split" / "tuned.toml"))
    jobs = expand(suite, Filters())
    assert {(j.instance, j.method_label) for j in jobs} == {
        ("planar3r_circle", m) for m in ("pinv", "gradient_projection", gp["tuned"])
    }
    assert suite.tuning["split"] == "disjoint" and suite.tuning["test"] == ["planar3r_circle"]


def test_the_same_study_on_dask_asks_and_gets_the_same_trials(per_instance):
    pytest.importorskip("distributed")
    env_args = ("--instance", INSTANCE, "--trials", "4", "--seed", "5", "--executor", "dask",
                "--workers", "1", "--run-id", "dask", "--no-evaluate")  # fmt: skip
    p = _tune(per_instance, *env_args)
    assert p.returncode == 0, p.stderr[-3000:]

    def trials(name):
        meta = json.loads((per_instance / name / "run.json").read_text())
        st = next(s for s in meta["study"]["studies"] if s["method"] == "gradient_projection")
        return [(t["params"], t["value"], t["admissible"]) for t in st["trial_log"]], meta

    a, _ = trials("serial")
    b, meta = trials("dask")
    assert meta["executor"] == "dask" and meta["scheduler"].startswith("local cluster")
    assert a == b


@pytest.mark.parametrize(
    "args, says",
    [
        (("--trials", "0"), "--trials must be a positive integer"),
        (("--evaluate-on", "planar3r_line"), "--evaluate-on needs --tune-on"),
        (("--tune-on", "planar3r_lin"), "did you mean 'planar3r_line'"),
        (("--sampler", "grid", "--method", "qp_tube"), "a grid of 29 points cannot cover"),
        (("--scheduler", "127.0.0.1:1"), "--scheduler needs --executor dask"),
        (("--suite", "quick", "--method", "pinv,ruckig"), "runs no such case"),
    ],
)
def test_bad_input_is_one_line(tmp_path, capsys, args, says):
    from bench.cli import main

    code = main(["tune", "--family", FAMILY, "--instance", INSTANCE, *args, "--out",
                 str(tmp_path)])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and says in err[0], err
    assert not any(tmp_path.iterdir())  # nothing ran


def test_a_family_without_a_primary_metric_cannot_be_tuned(tmp_path, capsys, monkeypatch):
    from bench.cli import main

    monkeypatch.setenv("TRAJBENCH_TEST_BACKENDS", "1")  # the harness's test family joins
    assert main(["tune", "--family", "testqp", "--out", str(tmp_path)]) == 2
    assert "testqp declares no primary metric" in capsys.readouterr().err


def test_the_report_shows_default_and_tuned_rows_and_the_tunings_cost(per_instance):
    from report.build import build_report
    from report.tuning import tuning_tables

    ev, study = per_instance / "serial-eval", per_instance / "serial"
    meta = json.loads((ev / "run.json").read_text())
    df = pd.read_csv(ev / "redundancy.csv", dtype={"meets_task": str})
    (table,) = tuning_tables(meta, FAMILY, df)
    row = next(r for r in table.rows if r[0] == "`gradient_projection`")
    csv = df.set_index("method")["w_gain_vs_pinv_pct"]
    gp = next(s for s in meta["tuning"]["studies"] if s["method"] == "gradient_projection")
    assert row[3] == f"{csv['gradient_projection']:.4g}" and row[4] == f"{csv[gp['tuned']]:.4g}"
    assert row[8].startswith(f"{gp['trials']} (") and "4 trials" in table.caption
    smeta = json.loads((study / "run.json").read_text())
    (cost,) = tuning_tables(smeta, FAMILY, pd.DataFrame())
    row = next(r for r in cost.rows if r[0] == "`gradient_projection`")
    assert row[2] == "4" and row[6] in {str(t) for t in range(4)}
    md = build_report(ev).read_text()
    assert "### Tuning: every method with the same budget" in md
    assert f"`{gp['tuned']}`" in md  # the tuned row is in the report's other tables too
    algos = md.split("### Algorithms", 1)[1].split("\n\n*Table", 1)[0]
    tuned = next(ln for ln in algos.splitlines() if f"{gp['tuned']}" in ln)
    default = next(ln for ln in algos.splitlines() if "| gradient_projection" in ln
                   or "**gradient_projection**" in ln)  # fmt: skip
    pinv = next(ln for ln in algos.splitlines() if "| pinv" in ln or "**pinv**" in ln)
    diff = csv[gp["tuned"]] - csv["gradient_projection"]
    if gp["won"] == "tuned":
        assert f"— tuned (4 trials; {diff:+.3g} vs its default)" in tuned
        assert f"— default (its tuned row: {diff:+.3g})" in default
    assert "— default = tuned (nothing to tune)" in pinv
    from report.consistency import check_markdown

    assert check_markdown(md) == []  # the tuning's tables read back without contradiction
    overview = md.split("### Algorithms", 1)[0]
    best = next(ln for ln in overview.splitlines() if ln.startswith(f"| redundancy | {INSTANCE}"))
    assert " — tuned (" in best or " — default" in best  # which of the two won, and by how much
    figs = json.loads((build_report(study).parent / "figures.json").read_text())
    (fig,) = [v for k, v in figs.items() if "tuning" in k]
    assert fig["max_curves"] == 1 == fig["max_legend"]  # gp's best so far; pinv has no trial
