"""``trajbench nightly`` end to end on a small suite (the harness's testqp family) — a planted
× 20 slowdown is flagged and confirmed, smoke runs never become the full suite's baseline, the
history store grows and ``--keep`` prunes recordings but never history rows — and the
nightly's decisions over history (the base, the window a confirmed change restarts, the group
step of a backend) on synthetic nightlies whose timings the test writes. No assertion here
depends on the machine's load: end to end only the × 20 (far beyond any noise) and files are
checked, never what the screen flags on unchanged code."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import ENV, bench_run

BACKENDS = ["direct:daqp", "direct:quadprog", "direct:osqp", "qpsolvers:daqp", "qpsolvers:quadprog"]
SUITE = f"""
name = "testqp-nightly"
repeat = 5
timeout = 60

[[case]]
family = "testqp"
instances = ["box", "equality", "inequality"]
methods = ["qp"]
backends = {json.dumps(BACKENDS)}
"""


def nightly(out: Path, suite: Path, run_id: str, *extra, env=None):
    p = bench_run(
        "nightly", "--suite", str(suite), "--out", str(out), "--run-id", run_id,
        "--workers", "2", "--confirm-budget", "600", *extra, env=env or ENV, timeout=900,
    )  # fmt: skip
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"trajbench nightly {run_id}:"), p.stdout
    return p


@pytest.fixture(scope="module")
def nightlies(tmp_path_factory):
    out = tmp_path_factory.mktemp("nightly")
    suite = out.parent / f"{out.name}-suite.toml"
    suite.write_text(SUITE)
    runs = {"n1": nightly(out, suite, "n1"), "n2": nightly(out, suite, "n2")}
    runs["smoke"] = nightly(out, suite, "smoke", "--repeat", "2")
    runs["n3"] = nightly(
        out,
        suite,
        "n3",
        "--keep",
        "1",
        env={**ENV, "TRAJBENCH_SLOWDOWN": "direct:osqp=20"},
    )
    return out, runs


def meta(out: Path, rid: str) -> dict:
    return json.loads((out / rid / "run.json").read_text())


def test_a_nightly_compares_with_the_last_and_writes_its_files(nightlies):
    """n2 takes n1 as its baseline and writes changes.md, compare.json, the report and its
    verdict in run.json (which verdict unchanged code gets on this machine is the gate's
    statistics, tested on synthetic runs in test_noise.py: not asserted here)."""
    out, runs = nightlies
    assert runs["n1"].returncode == 0 and "no baseline yet" in runs["n1"].stdout
    p = runs["n2"]
    assert p.returncode in (0, 1), p.stdout + p.stderr[-3000:]
    m = meta(out, "n2")["nightly"]
    assert m["baseline"].endswith("n1") and not m["smoke"]
    assert m["regression"] == (p.returncode == 1)
    assert "15 cases matched" in p.stdout
    assert "### Comparison `n1` → `n2`" in p.stderr  # the details go to stderr (the log)
    assert (out / "n2" / "changes.md").is_file() and (out / "n2" / "compare.json").is_file()
    assert (out / "n2" / "report" / "index.md").is_file()
    assert m["confirmation"]["budget_s"] == 600


def test_a_smoke_run_is_never_the_full_suites_baseline(nightlies):
    out, runs = nightlies
    assert runs["smoke"].returncode == 0
    sm = meta(out, "smoke")
    assert sm["nightly"]["smoke"] and sm["nightly"]["selection"] == {"repeat": 2}
    assert sm["nightly"]["baseline"] == ""  # no earlier smoke run of that selection
    assert meta(out, "n3")["nightly"]["baseline"].endswith("n2")  # not the smoke run


def test_a_planted_slowdown_is_flagged_and_confirmed(nightlies):
    """× 20 on direct:osqp's three cases: each flagged and confirmed by its re-run in fresh
    worker processes, exit 1 (whatever else a loaded machine makes the screen flag is not
    asserted: it may differ from night to night)."""
    out, runs = nightlies
    p = runs["n3"]
    assert p.returncode == 1, p.stdout + p.stderr[-3000:]
    assert "REGRESSION" in p.stdout
    cmp = json.loads((out / "n3" / "compare.json").read_text())
    osqp = [
        c for c in cmp["changes"]
        if c["severity"] == "regression" and c["key"]["backend"] == "direct:osqp"
    ]  # fmt: skip
    conf = meta(out, "n3")["nightly"]["confirmation"]
    assert {c["key"]["instance"] for c in osqp} == {"box", "equality", "inequality"}, json.dumps(
        conf, indent=1
    ) + "\n".join(f"{c['key']} {c['severity']} {c['detail']}" for c in cmp["changes"])
    assert all(c["kind"] == "timing" and "confirmed: re-run ×" in c["detail"] for c in osqp)
    assert {k for k in conf["confirmed"] if "direct:osqp" in k} == {
        f"testqp · {i} · qp · direct:osqp · default" for i in ("box", "equality", "inequality")
    }
    assert conf["controls"] and conf["elapsed_s"] > 0 and conf["processes"] >= 3
    assert meta(out, "n3")["planted_slowdown"] == {"direct:osqp": 20.0}
    assert any("planted slowdown" in n for n in cmp["notes"])


def test_history_store_and_keep(nightlies):
    out, _ = nightlies
    import pandas as pd

    from bench.gate.history import read_history

    df = read_history(out)
    assert sorted(set(df["run_id"])) == ["n1", "n2", "n3", "smoke"]
    assert len(df[df["run_id"] == "n2"]) == 15
    flags = df[(df["run_id"] == "n3") & (df["backend"] == "direct:osqp")]["timing_flag"]
    assert set(flags) == {"regression"}  # × 20, confirmed
    row = df[(df["run_id"] == "n2") & (df["instance"] == "box")].iloc[0]
    assert len(row["times"]) == 5 and json.loads(row["params"]) == {"problem": "box"}
    assert isinstance(df, pd.DataFrame)
    # --keep 1 on n3: the older folders lost recordings and series, never their CSVs
    for rid in ("n1", "n2", "smoke"):
        d = out / rid
        assert not list(d.glob("*.rrd")) and not (d / "series").exists(), rid
        assert json.loads((d / "pruned.json").read_text())["removed"]
        assert (d / "testqp.csv").is_file()
    assert list((out / "n3").glob("*.rrd")) and (out / "n3" / "series").is_dir()


def test_history_command_prints_a_case(nightlies):
    out, _ = nightlies
    p = bench_run(
        "history", "--out", str(out), "--family", "testqp", "--instance", "box",
        "--backend", "direct:osqp",
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0] == "testqp · box · qp · direct:osqp · default"
    body = [ln for ln in lines[2:] if ln.strip()]
    assert [ln.split()[0] for ln in body] == ["n1", "n2", "smoke", "n3"]
    assert "regression ×" in body[-1]
    bad = bench_run("history", "--out", str(out), "--family", "testqp", "--instance", "nope")
    assert bad.returncode == 2 and "no history row matches" in bad.stderr


def test_bad_nightly_options_exit_2(tmp_path):
    for args, words in (
        (["--keep", "0"], "--keep must be a positive integer"),
        (["--confirm-budget", "-1"], "--confirm-budget must be seconds"),
    ):
        p = bench_run("nightly", "--out", str(tmp_path), *args)
        assert p.returncode == 2 and words in p.stderr and "Traceback" not in p.stderr
    p = bench_run(
        "nightly", "--out", str(tmp_path), env={**ENV, "TRAJBENCH_SLOWDOWN": "direct:osqp=x"}
    )
    assert p.returncode == 2 and "is not <backend>=<factor>" in p.stderr
    # a resume completes the run's own selection: other filters are refused, not dropped
    cut = tmp_path / "n-cut"
    cut.mkdir()
    (cut / "run.json").write_text(
        json.dumps({"status": "interrupted", "selection": {"family": ["synthesis"]}})
    )
    p = bench_run(
        "nightly",
        "--out",
        str(tmp_path),
        "--resume",
        "--run-id",
        "n-cut",
        "--family",
        "ik_tracking",
    )
    assert p.returncode == 2 and "with its own selection" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1


COUNT_SUITE = """
name = "ik-counts"
repeat = 1
timeout = 120

[[instance]]
family = "ik_targets"
name = "tight"
robot = "panda"
targets = 30
time_budget = 1e-6

[[case]]
family = "ik_targets"
instances = ["tight"]
methods = ["lm"]
backends = ["numpy"]
"""


def test_a_worse_clock_dependent_count_is_re_counted_before_it_fails(tmp_path):
    """ik_targets' targets over the per-pose budget move with the load of the moment, so
    the nightly re-counts a worse count on a re-run of its case. A 1 µs budget puts every
    target over it in every run; a baseline edited to claim none over it makes the new run's
    30 of 30 worse, and the re-run confirms it (30 of 30 again): a regression, exit 1."""
    import pandas as pd

    suite = tmp_path / "suite.toml"
    suite.write_text(COUNT_SUITE)
    out = tmp_path / "out"
    nightly(out, suite, "c1")
    p = out / "c1" / "ik_targets.csv"
    df = pd.read_csv(p, dtype=str, keep_default_na=False)
    assert set(df["over_budget"].astype(float)) == {30.0}  # every target over 1 µs
    df["over_budget"] = "0"
    df.to_csv(p, index=False)
    r = nightly(out, suite, "c2")
    assert r.returncode == 1, r.stdout + r.stderr[-3000:]
    cmp = json.loads((out / "c2" / "compare.json").read_text())
    regs = [c for c in cmp["changes"] if c["severity"] == "regression"]
    assert [(c["kind"], c["what"]) for c in regs] == [("quality", "over_budget")], regs
    assert "confirmed: re-run 30/30 against the base's 0/30" in regs[0]["detail"]
    conf = meta(out, "c2")["nightly"]["confirmation"]
    assert list(conf["counts_confirmed"]) == [
        "ik_targets · tight · lm · numpy · default over_budget"
    ]


def test_a_clock_dependent_count_the_re_run_does_not_confirm_is_not_a_regression():
    """The other side of the same rule, on the comparison's own objects: a worse count the
    re-run did not reproduce is "not confirmed", and the verdict it had moved becomes a
    change."""
    from bench.gate.compare import Change, Comparison
    from bench.gate.confirm import Confirmation, apply_confirmation

    k = ("ik_targets", "panda_10000", "tracik", "trac_ik:pytracik", "default")
    cmp = Comparison(
        base=None, new=None, notes=[], matched=1,
        changes=[
            Change("quality", "regression", k, "over_budget", "240", "380", "Fisher", clock=True),
            Change("success", "regression", k, "success rate", "100%", "0%", ""),
        ],
    )  # fmt: skip
    conf = Confirmation(180.0, 10)
    conf.counts_flagged = [(k, "over_budget")]
    conf.counts_not_confirmed = {(k, "over_budget"): "re-run 251/10000 against the base's 240"}
    apply_confirmation(cmp, conf)
    assert [c.severity for c in cmp.changes] == ["not confirmed", "change"]
    assert "not confirmed: re-run 251/10000" in cmp.changes[0].detail


# ---------------------------------------------------------------- decisions over history


def _history(tmp_path, nights: list[dict], flags: list | None = None, keys=None):
    """Synthetic nightlies ``n1..`` under ``tmp_path/out`` from log times {key: y} per night,
    each appended to the history store with its flags; returns (out, [run folders])."""
    from bench.gate.compare import load_run
    from bench.gate.history import append_history
    from tests.gate_folders import repeats, write_run

    out = tmp_path / "out"
    rng = np.random.default_rng(0)
    dirs = []
    for i, ys in enumerate(nights):
        rid = f"n{i + 1}"
        d = write_run(
            out / rid,
            {k: repeats(y, rng, 5, 0.01) for k, y in ys.items()},
            meta={"date": f"2026-01-{i + 1:02d}T00:00:00", "suite": "synthetic",
                  "machine": {"fingerprint": "fp", "hostname": "h", "cpu": "c"}},
        )  # fmt: skip
        dirs.append(d)
        if flags is None or i < len(flags):
            append_history(out, load_run(d), (flags or [{}] * len(nights))[i])
    return out, dirs


def test_the_base_is_the_median_of_the_last_nightlies_and_only_a_confirmed_change_restarts_it(
    tmp_path,
):
    """Three nightlies: the base of each case is the median of its three (on the baseline's
    scale); a case whose timing the last of them confirmed slower, or whose group it
    confirmed slower, starts its window there (its base is that night alone); one flagged
    "improvement" (never confirmed) keeps its median of three."""
    from bench.gate.compare import load_run
    from bench.gate.history import levels_for

    keys = [("f", f"i{i}", "m", "b", "default") for i in range(20)]
    y = {k: math.log(1e-3) for k in keys}
    nights = [
        {k: v + 0.02 * ((j + i) % 3 - 1) for i, (k, v) in enumerate(y.items())} for j in range(3)
    ]
    reg, grp, imp = keys[0], keys[1], keys[2]
    for k in (reg, grp, imp):
        nights[2][k] += math.log(2.0)
    flags = [{}, {}, {reg: ("regression", 2.0), grp: ("group regression", math.nan),
                      imp: ("improvement", 0.5)}]  # fmt: skip
    out, dirs = _history(tmp_path, nights + [y], flags)
    lv = levels_for(out, load_run(dirs[2]), load_run(dirs[3]))
    for k in keys[3:]:
        got, m = lv[k]["cpu"]
        assert m == 3 and got == pytest.approx(float(np.median([n[k] for n in nights])), abs=1e-9)
    assert reg not in lv and grp not in lv  # their window is n3 alone: the baseline run decides
    assert lv[imp]["cpu"][1] == 3


def test_a_backend_slowed_by_a_fifth_is_a_group_step_within_two_nightlies(tmp_path):
    """Eight nightlies of 651 cases (case noise 0.127 per night, σ 0.18 between two; each
    backend and instance drifting by up to ±3 % per night, a quiet machine), then × 1.2 on
    one backend: not established after the first night, established as a step of that
    backend's group after the second, and no other group steps."""
    from bench.gate.compare import load_run
    from bench.gate.history import group_steps_for
    from tests.gate_folders import simulate, synthesis_like_keys

    keys = synthesis_like_keys()
    rng = np.random.default_rng(21)
    y0, _ = simulate(keys, rng)
    nights = []
    for j in range(10):
        plant = {k: 1.2 for k in keys if k[3] == "qp:b05"} if j >= 8 else {}
        _, yn = simulate(keys, rng, sigma=0.127, drift=0.0, group_drift=0.03, plant=plant)
        nights.append({k: y0[k] + (yn[k] - _[k]) for k in keys})
    out, dirs = _history(tmp_path, nights, [{}] * 8)
    first = group_steps_for(out, load_run(dirs[8]))
    assert not [s for s in first if s.group.label == "qp:b05"]
    from bench.gate.history import append_history

    append_history(out, load_run(dirs[8]), {})
    second = group_steps_for(out, load_run(dirs[9]))
    assert [(s.group.factor, s.group.label) for s in second] == [("backend", "qp:b05")]
    assert second[0].step.factor == pytest.approx(1.2, rel=0.08)
