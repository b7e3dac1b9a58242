"""The report (issue 8): built from small real runs made here with the harness.

One run covers every family (a TOML suite of small, fast cases, plus the hidden ``testqp``
family with injected failures), one run has a single family. Checks: every family has its
section, every image the Markdown and HTML reference exists, table rows match the CSV's cases,
bad input is one clear error, and the HTML opens in headless Chromium with every image loaded
and no console message (skipped with a message only where Chromium is absent).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.registry import InputError
from tests.helpers import ENV, SOLVER_STACK, bench_run

ROOT = Path(__file__).resolve().parents[1]
FAMILIES = ["redundancy", "ik_tracking", "ik_targets", "synthesis", "min_time"]

SUITE = """
name = "report-test"
repeat = 1

[[instance]]
family = "ik_targets"
name = "panda_20"
robot = "panda"
targets = 20

[[case]]
family = "redundancy"
instances = ["planar3r_line"]
methods = ["pinv", "gradient_projection", "qp"]
backends = ["numpy", "direct:daqp", "qpsolvers:daqp"]

[[case]]
family = "redundancy"
instances = ["panda_line"]
methods = ["pinv", "pink"]
backends = ["numpy", "qpsolvers:daqp"]

[[case]]
family = "ik_tracking"
instances = ["planar3r_shoulder_e0.1", "planar3r_shoulder_e0.01", "planar3r_shoulder_e0.001"]
methods = ["jacobian_inverse", "dls"]

[[case]]
family = "ik_targets"
instances = ["planar3r_100", "panda_20"]
methods = ["newton_pinv", "dls", "rtb_ik_lm"]

[[case]]
family = "synthesis"
instances = ["sin_m10", "crank_rocker_pairs", "sin_m3"]
methods = ["exact", "svd", "qp_ls", "nlp_minimax"]
backends = ["numpy", "direct:daqp", "casadi:ipopt"]

[[case]]
family = "min_time"
instances = ["single_joint_trapezoid", "panda_spline"]
methods = ["toppra(gridpoints=50)", "toppra(gridpoints=100)", "cycloidal"]

[[case]]
family = "testqp"
instances = ["box", "equality"]
methods = ["qp"]
backends = ["direct:daqp", "test:raise", "test:nan"]
"""


def _bench(args: list[str], cwd: Path) -> None:
    env = {**ENV, "MPLBACKEND": "Agg"}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    p = bench_run("run", *args, "--no-rerun", cwd=cwd, env=env, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]


#: built in a fresh process, which then reports the solver and engine modules it had loaded
BUILD = (
    "import json, sys\n"
    "from report.build import build_report\n"
    "md = build_report(sys.argv[1])\n"
    f"heavy = {set(SOLVER_STACK)!r}\n"
    "print(json.dumps({'md': str(md), 'loaded': sorted(\n"
    "    {m.split('.')[0] for m in sys.modules} & heavy)}))\n"
)


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    d = tmp_path_factory.mktemp("full")
    (d / "suite.toml").write_text(SUITE)
    _bench(["--suite", "suite.toml", "--out", "out", "--run-id", "r", "--timeout", "120"], d)
    p = subprocess.run(
        [sys.executable, "-c", BUILD, str(d / "out" / "r")],
        check=False,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    res = json.loads(p.stdout.strip().splitlines()[-1])
    return d / "out" / "r", Path(res["md"]), res["loaded"]


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    d = tmp_path_factory.mktemp("single")
    _bench(
        [
            "--suite",
            "quick",
            "--family",
            "synthesis",
            "--instance",
            "crank_rocker_pairs,sin_m10",
            "--method",
            "svd,qp_ls",
            "--backend",
            "numpy,direct:daqp",
            "--repeat",
            "2",
            "--out",
            "out",
            "--run-id",
            "s",
        ],
        d,
    )
    from report.build import build_report

    return d / "out" / "s", build_report(d / "out" / "s")


# ---------------------------------------------------------------- helpers


def md_tables(md: str) -> list[tuple[str, list[str], list[list[str]]]]:
    """(the nearest heading above, header, rows) of every pipe table (report/consistency.py
    reads them so for its checks)."""
    from report.consistency import tables

    return [(t.heading, t.header, t.rows) for t in tables(md)]


def family_md(md: str, fam: str) -> str:
    m = re.search(rf"^## Family `{fam}`$(.*?)(?=^## |\Z)", md, re.DOTALL | re.MULTILINE)
    assert m, f"no section for {fam}"
    return m.group(1)


def strip_peer(s: str) -> str:
    return s.replace(" *(peer)*", "")


def csv_cases(run: Path, fam: str) -> set[tuple]:
    df = pd.read_csv(run / f"{fam}.csv", dtype=str)
    return set(map(tuple, df[["instance", "method", "backend", "settings"]].to_numpy()))


def images_referenced(report: Path) -> tuple[list[str], list[str]]:
    md = (report / "index.md").read_text()
    html = (report / "index.html").read_text()
    return (re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md), re.findall(r'<img src="([^"]+)"', html))


# ---------------------------------------------------------------- tests


def test_every_family_has_its_section_and_figures(full):
    _, md_path, _ = full
    md = md_path.read_text()
    for fam in FAMILIES + ["testqp"]:
        sec = family_md(md, fam)
        for part in ("### Solvers", "### Algorithms", "### Runs", "### Quality"):
            assert part in sec, (fam, part)
        assert "cases not successful" in sec, fam
    # 120 targets: the algorithms are compared in a profile; ik_tracking's methods meet the
    # task on 2 of its 3 instances only: fewer than 3 problems, a table and no profile
    assert "Dolan–Moré" in family_md(md, "ik_targets")
    assert "fewer than 3" in family_md(md, "ik_tracking")
    assert "could not be built" not in md
    for needle in [
        "ik_tracking_qd_peak_vs_eps.png",
        "ik_targets_success_vs_time.png",
        "ik_targets_time_dist.png",
        "synthesis_error_vs_psi.png",
        "min_time_phase.png",
        "min_time_grid.png",
        "redundancy_ts_planar3r_line.png",
        "synthesis_linkage_",
    ]:
        assert needle in md, needle
    # header: commit, machine, command to reproduce
    assert "reproduce" in md and "--suite suite.toml" in md and "commit" in md
    # peers labelled, published numbers outside measured tables
    assert "rtb_ik_lm *(peer)*" in md and "pink *(peer)*" in md
    for _, hdr, rows in md_tables(md):
        assert not any("published" in c.lower() for r in rows for c in r)


def test_every_caption_names_its_verdict(full):
    _, md_path, _ = full
    md = md_path.read_text()
    n_tables = len(md_tables(md))
    n_figs = len(re.findall(r"^!\[", md, re.MULTILINE))
    tables = re.findall(r"^\*Table \d+\. (.{40,})\*$", md, re.MULTILINE)
    figs = re.findall(r"^\*Figure \d+\. (.{40,})\*$", md, re.MULTILINE)
    assert len(tables) == n_tables and len(figs) == n_figs
    for cap in tables + figs:
        assert re.search(r"Verdicts?: (none|`(solved|meets_task|success)`|per target)", cap), cap


def test_no_figure_has_more_than_eight_lines(full):
    """What every figure held as the report drew it (report/figures.json): per panel at most
    eight curves told apart by the legend and at most eight without a legend entry."""
    run, _, _ = full
    stats = json.loads((run / "report" / "figures.json").read_text())
    md_imgs, _ = images_referenced(run / "report")
    assert set(stats) == set(md_imgs)
    for name, st in stats.items():
        for ax in st["axes"]:
            assert ax["legend"] <= 8, (name, ax)
            assert ax["unlabelled"] <= 8, (name, ax)
            assert ax["curves"] - ax["unlabelled"] <= 8, (name, ax)


def test_fewer_than_three_problems_get_a_table_not_a_profile(full):
    run, md_path, _ = full
    sec = family_md(md_path.read_text(), "testqp")  # qp on 3 backends, 2 instances
    solvers = [h for _, h, _ in md_tables(sec) if any(c.startswith("qpbenchmark sgm") for c in h)]
    assert solvers, "no solver table"
    assert "fewer than 3" in sec and "Dolan–Moré" not in sec
    assert not list((run / "report").glob("testqp_*profile*")) and not list(
        (run / "report").glob("testqp_solvers_*.png")
    )


def test_overview_ranks_per_method_and_per_instance(full):
    run, md_path, _ = full
    md = md_path.read_text()
    ov = re.search(r"^## Overview$(.*?)(?=^## )", md, re.DOTALL | re.MULTILINE).group(1)
    assert "fastest of the most successful" not in md
    tabs = md_tables(ov)
    solvers = next(rows for _, h, rows in tabs if "best backend" in h)
    algos = next(rows for _, h, rows in tabs if "best method · backend" in h)
    # failure counts beside the times, never folded into them; nothing crowned that failed
    for r in solvers:
        # counts name their unit (issue 28 §4): "92/100 targets solved", "2/2 instances solved"
        assert re.fullmatch(r"[1-9]\d*/\d+ (instance|target)s? solved", r[3]) or (
            r[2].startswith("none") and re.fullmatch(r"0/\d+ \w+ solved", r[3])
        ), r
    for r in algos:
        if r[2].startswith("none: the instance is infeasible"):
            assert r[3].endswith("methods answer infeasible: correct"), r
            continue
        if r[2].startswith("none"):
            assert r[6].startswith("closest: "), r
            continue
        m = re.fullmatch(r"meets task (\d+) %", r[3])
        assert m and int(m.group(1)) >= 50, r  # the crown meets the task in most repeats
    # one best algorithm per instance of each family; "none" only where no case met the task
    # with an answer of its own and its primary metric measured
    prim = {
        f: d.get("primary", "")
        for f, d in json.loads((run / "run.json").read_text())["families"].items()
    }
    for fam in FAMILIES:
        df = pd.read_csv(run / f"{fam}.csv")
        assert {r[1] for r in algos if r[0] == fam} == set(df["instance"]), fam
        ok = df["meets_task"].astype(float)
        if "improved" in df:
            ok = ok * (df["improved"].astype(str).str.lower() != "false")
        if prim.get(fam):
            ok = ok * np.isfinite(pd.to_numeric(df[prim[fam]], errors="coerce"))
        met = df.assign(_ok=ok).groupby(["instance", "method", "backend", "settings"])["_ok"].mean()
        best = met.groupby("instance").max()
        for r in algos:
            if r[0] == fam and r[2].startswith("none"):
                assert best[r[1]] < 0.5, r


def test_images_exist_and_all_are_used(full, single):
    for report in (full[0] / "report", single[0] / "report"):
        md_imgs, html_imgs = images_referenced(report)
        assert md_imgs and sorted(md_imgs) == sorted(html_imgs)
        for name in md_imgs:
            assert (report / name).is_file() and (report / name).stat().st_size > 1000, name
        pngs = {p.name for p in report.glob("*.png")} - {"screenshot.png"}
        assert pngs == set(md_imgs)


@pytest.mark.parametrize("fam", FAMILIES + ["testqp"])
def test_table_rows_match_csv_cases(full, fam):
    run, md_path, _ = full
    sec = family_md(md_path.read_text(), fam)
    cases = csv_cases(run, fam)
    tables = md_tables(sec)
    quality = [
        rows
        for _, h, rows in tables
        if h[:5] == ["instance", "method", "backend", "settings", "status"]
    ]
    assert len(quality) == 1
    got = [(r[0], strip_peer(r[1]), r[2], r[3]) for r in quality[0]]
    assert len(got) == len(set(got)) and set(got) == cases
    summary = [rows for _, h, rows in tables if "cases not successful" in h]
    assert len(summary) == 1
    solvers = {(strip_peer(r[0]), r[1], r[2]) for r in summary[0]}
    assert solvers == {c[1:] for c in cases}
    assert len(summary[0]) == len(solvers)
    status = [rows for _, h, rows in tables if "total" in h]
    df = pd.read_csv(run / f"{fam}.csv")
    assert sum(int(r[-1]) for r in status[0]) == len(df)
    # the verdict counts of the summary are the CSV's
    hdr = next(h for _, h, _ in tables if "cases not successful" in h)
    for col in ("solved", "meets_task", "success"):
        i = hdr.index("meets task" if col == "meets_task" else col)
        assert sum(int(r[i]) for r in summary[0]) == int(df[col].sum()), col


def test_failures_are_shown(full):
    _, md_path, _ = full
    sec = family_md(md_path.read_text(), "testqp")
    assert "injected failure" in sec and "| error |" in sec.replace("| 2 |", "")
    hdr = next(h for _, h, _ in md_tables(sec) if "total" in h)
    assert "error" in hdr and "failed" in hdr


def test_single_family_run(single):
    run, md_path = single
    md = md_path.read_text()
    assert re.findall(r"^## Family `(\w+)`", md, re.MULTILINE) == ["synthesis"]
    sec = family_md(md, "synthesis")
    q = next(
        rows
        for _, h, rows in md_tables(sec)
        if h[:5] == ["instance", "method", "backend", "settings", "status"]
    )
    assert {(r[0], r[1], r[2], r[3]) for r in q} == csv_cases(run, "synthesis")
    assert (run / "report" / "index.html").is_file()


def test_hooks_changes_and_extra_sections(full, tmp_path):
    import matplotlib.pyplot as plt

    from report.build import build_report

    run = full[0]
    png = tmp_path / "trend_solve.png"
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([1, 2, 3])
    fig.savefig(png)
    plt.close(fig)
    md = build_report(
        run,
        baseline=run,
        changes_md="| case | change |\n|---|---|\n| a | **b** |\n",
        extra_sections=[("Trends", "Key medians over the last runs.", [png])],
    )
    text = md.read_text()
    html = md.with_suffix(".html").read_text()
    assert "## Changes since baseline" in text and "| a | **b** |" in text
    assert "<td><strong>b</strong></td>" in html
    assert "## Trends" in text and (md.parent / "trend_solve.png").is_file()
    # rebuild without the hook so the other tests see the plain report
    build_report(run)


def test_bad_input(tmp_path):
    from report.build import cmd_report

    class A:
        baseline = None
        run_dir = str(tmp_path / "missing")

    with pytest.raises(InputError, match="does not exist"):
        cmd_report(A)
    A.run_dir = str(tmp_path)
    with pytest.raises(InputError, match="not a run folder"):
        cmd_report(A)
    p = subprocess.run(
        [sys.executable, "-m", "bench", "report", str(tmp_path / "missing")],
        cwd=ROOT,
        check=False,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2 and "Traceback" not in p.stderr and p.stderr.count("\n") == 1


def test_the_report_is_built_without_the_solver_stack(full):
    """A run folder renders from run.json and the CSVs: no solver or engine gets imported."""
    assert full[2] == []


def test_run_json_describes_every_family(full):
    from bench.registry import COMMON_COLUMNS, families

    run = full[0]
    meta = json.loads((run / "run.json").read_text())
    recs = meta["families"]
    assert list(recs) == [f for f in [*families(), "testqp"] if (run / f"{f}.csv").exists()]
    for name, rec in recs.items():
        cols = pd.read_csv(run / f"{name}.csv", nrows=0).columns[len(COMMON_COLUMNS) :]
        assert [m["name"] for m in rec["metrics"]] == list(cols)
        for m in rec["metrics"]:
            keys = {"name", "unit", "direction", "caption"}
            assert set(m) - keys <= {"tolerance", "trials"} and keys <= set(m) and m["caption"]
            if "trials" in m:  # a clock-dependent count of trials: the column holding n
                assert m["direction"] and m["trials"] in {x["name"] for x in rec["metrics"]}
            assert m["direction"] in ("lower", "higher", "")
            if "tolerance" in m:  # compare's (rel, abs) for a directed metric
                assert m["direction"] and len(m["tolerance"]) == 2
        assert set(rec["instances"]) == set(pd.read_csv(run / f"{name}.csv")["instance"])
    assert recs["redundancy"]["peers"] == ["pink"] and recs["ik_targets"]["peers"] == [
        "rtb_ik_lm",
        "tracik",
    ]
    assert recs["redundancy"]["report"] == "problems.redundancy.report"
    assert recs["testqp"]["report"] == "" and recs["testqp"]["peers"] == []
    det = recs["ik_targets"]["tables"]["ik_targets_detail"]
    assert det["problem"] == "target" and det["time"] == "time_s" and "success" in det["columns"]
    # resolved parameters: the built-in instance's defaults and overrides, the TOML one's own
    fam = families()["ik_tracking"]
    name = "planar3r_shoulder_e0.01"
    assert recs["ik_tracking"]["instances"][name] == fam.resolve_params(fam.instances[name], name)
    assert recs["ik_targets"]["instances"]["panda_20"]["targets"] == 20
    assert recs["ik_targets"]["instances"]["panda_20"]["restarts"] == 100  # the default


def test_a_family_without_its_section_gets_the_generic_table(single, tmp_path):
    from report.build import build_report

    run = tmp_path / "run"
    shutil.copytree(single[0], run, ignore=shutil.ignore_patterns("report"))
    meta = json.loads((run / "run.json").read_text())
    meta["families"]["synthesis"]["report"] = "problems.no_such_module"
    (run / "run.json").write_text(json.dumps(meta))
    sec = family_md(build_report(run).read_text(), "synthesis")
    # issue 25 §7: the record's entry is never imported; the installed section is drawn
    assert "does not import" not in sec and "no_such_module" not in sec
    assert "Structural error φ(ψ) − φ̄(ψ)" in sec and "Per case of `synthesis`" not in sec
    meta.pop("families")  # a run folder from before run.json described its families
    (run / "run.json").write_text(json.dumps(meta))
    sec = family_md(build_report(run).read_text(), "synthesis")
    assert "Per case of `synthesis`" in sec and "structural_error_max_deg" in sec


def test_aggregates():
    from report.aggregate import profile_curve, profile_ratios, sgm

    assert sgm([1.0, 1.0], 0.1) == pytest.approx(1.0)
    assert sgm([1.0, 4.0], 0.0) == pytest.approx(2.0)
    t = pd.DataFrame({"a": [1.0, 2.0, np.inf], "b": [2.0, 1.0, 3.0]})
    r = profile_ratios(t)
    assert list(r["a"]) == [1.0, 2.0, np.inf] and list(r["b"]) == [2.0, 1.0, 1.0]
    _, rho = profile_curve(r["a"])
    assert rho[0] == pytest.approx(1 / 3) and rho[-1] == pytest.approx(2 / 3)


def test_qpbenchmark_sgm_charges_the_time_limit():
    from report.aggregate import sgm_charged

    # shift 10 s: exp((ln 11 + ln 110) / 2) − 10 = √1210 − 10
    assert sgm_charged([1.0, 2.0], [True, False], 100.0) == pytest.approx(1210**0.5 - 10)
    assert sgm_charged([1.0, 1.0], [True, True], 100.0) == pytest.approx(1.0)


def _problems(rows):
    from report.comparisons import Problems

    tab = pd.DataFrame(rows, columns=["method", "backend", "problem", "ok", "t"])
    tab = tab.assign(settings="default", instance=tab["problem"])
    return Problems(tab, "instance", "test times", "solved")


def test_a_profile_keeps_eight_lines_and_bands_the_rest(tmp_path):
    from report import figures
    from report.comparisons import profile_figures

    rng = np.random.default_rng(0)
    rows = [
        ("m", f"b{j:02d}", f"p{i}", bool(rng.random() > 0.1), float(rng.uniform(1, 10)))
        for j in range(25)
        for i in range(12)
    ]
    figs, notes = profile_figures(_problems(rows), lambda k: k[1], tmp_path, "x", "t", "w")
    assert len(figs) == 1 and not notes
    st = figures.STATS[figs[0].path]
    assert st["max_legend"] == 8 and st["axes"][0]["bands"] == 1
    assert "grey band" in figs[0].caption and "18" in figs[0].caption


def _record(primary="err"):
    from bench.registry import Metric
    from bench.results import FamilyRecord

    mets = (Metric("err", "deg", "lower", "err"), Metric("improved", "bool", "higher", "imp"))
    return FamilyRecord("f", "", mets, (), frozenset(), {}, "", {}, primary)


def _runs(rows):
    cols = ["instance", "method", "meets_task", "solved", "err", "improved", "solve_time_s"]
    df = pd.DataFrame(rows, columns=cols)
    return df.assign(family="f", backend="numpy", settings="default", status="ok")


def test_the_overview_never_crowns_a_failing_method_or_a_returned_start():
    """issue 19 §5: the fastest method is not crowned when it misses the task; a method that
    returned its start unimproved is not credited with the start's (better) result."""
    from report.comparisons import algorithm_picks, algorithm_ranking

    nan = float("nan")
    df = _runs(
        [
            ("a", "fast_wrong", False, True, 9.0, nan, 1e-4),
            ("a", "slow_right", True, True, 2.0, nan, 1e-2),
            ("b", "ls", True, True, 3.0, nan, 1e-4),
            ("b", "nlp_kept_start", True, True, 1.0, False, 1e-3),  # the start's design...
            ("b", "nlp_own", True, True, 2.5, True, 1e-2),
            ("c", "fast_wrong", False, True, 9.0, nan, 1e-4),
            ("c", "slow_wrong", False, False, 5.0, nan, 1e-2),
        ]
    )
    rank = algorithm_ranking(df, _record())
    order = {i: list(g["method"]) for i, g in rank.groupby("instance")}
    assert order["a"] == ["slow_right", "fast_wrong"]
    assert order["b"] == ["nlp_own", "ls", "nlp_kept_start"]  # own answers first, by err
    picks = {p.what: p for p in algorithm_picks("f", df, _record())}
    assert picks["a"].best.startswith("slow_right") and picks["a"].verdict == "meets task 100 %"
    assert picks["b"].best.startswith("nlp_own")
    assert picks["c"].best.startswith("none") and picks["c"].runner_up.startswith("closest: ")


def test_the_overview_never_crowns_a_backend_that_solved_nothing():
    from report.comparisons import solver_picks

    rows = [("m", b, f"p{i}", False, 1.0 + j) for j, b in enumerate("xy") for i in range(3)]
    rows += [("n", "x", f"p{i}", True, 2.0) for i in range(3)]
    rows += [("n", "y", f"p{i}", i == 0, 1.0) for i in range(3)]
    picks = {p.what: p for p in solver_picks("f", _problems(rows), 60.0)}
    assert picks["m"].best.startswith("none") and picks["m"].verdict == "0/3 problems solved"
    # most solved first (qpbenchmark's charge), although y is faster where it solved
    assert picks["n"].best == "x" and picks["n"].runner_up == "y"


def test_backends_that_share_no_problem_are_not_ranked():
    """A method on two backends that ran disjoint problems (the nightly's generated share
    beside a built-in sweep) has no group to rank: no pick, no crash (the full nightly's
    report lost its solver comparison to ``max()`` of an empty list)."""
    from report.comparisons import solver_picks, solver_ranking

    rows = [("m", "x", f"p{i}", True, 1.0) for i in range(2)]
    rows += [("m", "y", f"q{i}", True, 2.0) for i in range(2)]
    rows += [("n", b, f"p{i}", True, 1.0 + j) for j, b in enumerate("xy") for i in range(2)]
    P = _problems(rows)
    assert set(solver_ranking(P, 60.0)) == {("n", "default")}
    assert [p.what for p in solver_picks("f", P, 60.0)] == ["n"]


def test_one_problem_gets_no_profile(tmp_path):
    from report.comparisons import profile_figures

    rows = [("m", f"b{j:02d}", "p0", True, 1.0 + j) for j in range(25)]
    figs, notes = profile_figures(_problems(rows), lambda k: k[1], tmp_path, "x", "t", "w")
    assert figs == [] and len(notes) == 1 and "fewer than 3" in notes[0]
    assert not list(tmp_path.glob("*.png"))


def test_profiles_are_drawn_over_shared_problems_only(tmp_path):
    """issue 13 §6: `fast` ran on 3 problems only, `slow` on 5; judged on the 3 both ran,
    `fast` is fastest on every one of them (ρ(1) = 1), not punished for the other two."""
    from report.comparisons import profile_figures, shared_sets

    rows = [("m", "fast", f"p{i}", True, 1.0) for i in range(3)]
    rows += [("m", "slow", f"p{i}", True, 2.0) for i in range(5)]
    rows += [("m", "other", f"p{i}", True, 3.0) for i in range(5)]
    groups = shared_sets(
        {
            "fast": {"p0", "p1", "p2"},
            "slow": set(map("p{}".format, range(5))),
            "other": set(map("p{}".format, range(5))),
        }
    )
    assert groups[0] == (["slow", "other"], ["p0", "p1", "p2", "p3", "p4"])
    assert groups[1] == (["fast", "slow", "other"], ["p0", "p1", "p2"])
    figs, _ = profile_figures(_problems(rows), lambda k: k[1], tmp_path, "x", "t", "w")
    assert len(figs) == 2 and "over the 3 problems" in figs[1].caption


def test_html_in_headless_chromium(full):
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        pytest.skip("chromium not installed (apt-get install chromium); HTML not checked")
    report = full[0] / "report"
    url = (report / "index.html").resolve().as_uri()
    base = [
        exe,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={report.parent / '.chromium'}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=5000",
    ]
    dom = subprocess.run(
        base + ["--dump-dom", url], check=False, capture_output=True, text=True, timeout=120
    )
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert "<title>images-ok</title>" in dom.stdout, re.findall(r"<title>.*?</title>", dom.stdout)
    shot = subprocess.run(
        base + [f"--screenshot={report / 'screenshot.png'}", "--window-size=1280,2000", url],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert shot.returncode == 0 and (report / "screenshot.png").stat().st_size > 10_000
    for err in (dom.stderr, shot.stderr):
        assert not re.findall(r":CONSOLE\(?\d*\)?[:\]].*", err), err[-2000:]
    shutil.rmtree(report.parent / ".chromium", ignore_errors=True)


def test_one_legend_is_true_of_every_panel(tmp_path):
    """A label drawn in two panels with different styles: the legend (outside the data) gives
    it its first style everywhere (min_time's phase plane had toppra in two colours)."""
    from report.figures import figure_stats, legend, save, style, subplots

    fig, axes = subplots(2, ncols=2)
    x = np.linspace(0.0, 1.0, 20)
    axes[0].plot(x, x, label="a", **style(0))
    axes[0].plot(x, x**2, label="b", **style(1))
    axes[1].plot(x, x**2, label="b", **style(0))
    axes[1].plot(x, x, label="a", **style(1))
    legend(axes[-1])
    by = [
        {ln.get_label(): (ln.get_color(), ln.get_linestyle()) for ln in a.get_lines()} for a in axes
    ]
    assert by[0] == by[1]
    leg = axes[-1].get_legend()
    assert [t.get_text() for t in leg.get_texts()] == ["a", "b"]
    assert leg.get_bbox_to_anchor().x0 > axes[-1].get_window_extent().x1 - 1  # outside
    assert figure_stats(fig)["max_unlabelled"] == 0
    save(fig, tmp_path, "x.png")


def test_the_report_reads_back_without_a_contradiction(full, single):
    """issue 28 §3–4 on a real run's report: no bold or rank-1 row fails its verdict, shares,
    counts, units, ratios, shifts and abbreviations agree with their captions
    (report/consistency.py; tests/test_report_captions.py plants each fault it finds)."""
    from report.consistency import check_markdown

    for md in (full[1], single[1]):
        assert check_markdown(md.read_text()) == []
