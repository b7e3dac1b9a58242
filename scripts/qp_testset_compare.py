"""qpbenchmark's verdict beside the suite's on the same exported QPs, solver by solver.

Takes a test set written by ``trajbench export qp-testset --out DIR``; runs qpbenchmark's
own command line on it for each solver whose rows its results file lacks (offline,
unchanged), reads qpbenchmark's results with qpbenchmark's own ``Results`` (success rate at
its tolerances; runtime shifted geometric mean, shift 10 s, a failure charged the test set's
time limit, as a ratio to the best), then solves the same problems (read through qpbenchmark's
``ParquetTestSet``) with the suite's ``qpsolvers:<solver>`` backends — the same
``qpsolvers.solve_problem`` path — judged by the suite (its residuals within the preset's
tolerance: 1e-6 at ``default``, where qpbenchmark accepts 1.0) and aggregated as the report
does (success share; sgm over the solved problems; qpbenchmark's charged sgm). Usage::

    .venv/bin/python scripts/qp_testset_compare.py DIR --solvers daqp,proxqp,osqp,quadprog
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from bench.backends.qp import QP, qp_backend
from bench.settings import SETTINGS_TOL
from report.aggregate import QPBENCH_SHIFT_S, nice_shift, sgm, sgm_charged

NAME = "trajbench_qp"


def qpbenchmark_results(d: Path, solvers: list[str]) -> tuple[pd.DataFrame, object]:
    """Run qpbenchmark for the solvers its results file lacks; (its rows, the test set)."""
    from qpbenchmark.benchmark import load_test_set

    res = d / "results" / f"{NAME}.csv"
    have = set(pd.read_csv(res)["solver"]) if res.is_file() else set()
    exe = Path(sys.executable).with_name("qpbenchmark")
    for s in solvers:
        if s in have:
            continue
        cmd = [str(exe), f"{NAME}.py", "--results-path", f"results/{NAME}.csv", "run",
               "--solver", s, "--author", "trajbench"]  # fmt: skip
        print("+", " ".join(cmd), file=sys.stderr)
        subprocess.run(cmd, cwd=d, check=True, stdout=subprocess.DEVNULL)
    return pd.read_csv(res), load_test_set(str(d / f"{NAME}.py"))


def qpbenchmark_verdict(d: Path, solvers: list[str]) -> pd.DataFrame:
    """Per (solver, settings): success % and runtime shm ratio as qpbenchmark computes them."""
    from qpbenchmark.results import Results

    _, ts = qpbenchmark_results(d, solvers)
    r = Results(str(d / "results" / f"{NAME}.csv"), ts)
    r.df = r.df[r.df["solver"].isin(solvers)]
    tol = ts.tolerances
    succ = r.build_success_rate_df(
        {s: t.primal for s, t in tol.items()},
        {s: t.dual for s, t in tol.items()},
        {s: t.gap for s, t in tol.items()},
    )
    shm = r.build_shgeom_df("runtime", QPBENCH_SHIFT_S, {s: t.runtime for s, t in tol.items()})
    rows = []
    for solver in solvers:
        for settings in succ.columns:
            g = r.df[(r.df["solver"] == solver) & (r.df["settings"] == settings)]
            rows.append(
                {
                    "solver": solver,
                    "settings": settings,
                    "qpb_tol": tol[settings].primal,
                    "qpb_success_pct": succ.at[solver, settings],
                    "qpb_shm_ratio": shm.at[solver, settings],
                    "qpb_mean_us": 1e6 * g["runtime"].mean(),
                    "qpb_median_us": 1e6 * g["runtime"].median(),
                }
            )
    return pd.DataFrame(rows)


def suite_verdict(d: Path, solvers: list[str], presets: list[str], limit: float) -> pd.DataFrame:
    """Per (solver, preset): the suite's own QP comparison on the same problems."""
    from qpbenchmark.benchmark import load_test_set

    problems = [
        QP(p.P, p.q, p.G, p.h, p.A, p.b, p.lb, p.ub) for p in load_test_set(str(d / f"{NAME}.py"))
    ]
    rows = []
    for solver in solvers:
        for preset in presets:
            b = qp_backend(f"qpsolvers:{solver}", preset, limit)
            t, ok, call = [], [], []
            for qp in problems:
                res = b.solve(qp)
                ok.append(res.is_optimal(SETTINGS_TOL[preset]))
                t.append(res.solve_time_s)
                call.append(res.call_time_s)
            t, ok = np.asarray(t), np.asarray(ok)
            solved = t[ok]
            rows.append(
                {
                    "solver": solver,
                    "settings": preset,
                    "suite_tol": SETTINGS_TOL[preset],
                    "suite_success_pct": 100.0 * ok.mean(),
                    "suite_sgm_solved_us": 1e6 * sgm(solved, nice_shift(solved))
                    if len(solved)
                    else np.nan,
                    "suite_median_us": 1e6 * float(np.median(t)),
                    # the whole backend call (Problem built, solve_problem, x checked): what
                    # qpbenchmark's runtime (perf_counter around solve_problem) comes closer to
                    "suite_call_median_us": 1e6 * float(np.median(call)),
                    "suite_charged_sgm_s": sgm_charged(t, ok, limit),
                }
            )
    df = pd.DataFrame(rows)
    for s, g in df.groupby("settings"):  # qpbenchmark's form: a ratio to the best
        df.loc[g.index, "suite_charged_ratio"] = (
            g["suite_charged_sgm_s"] / g["suite_charged_sgm_s"].min()
        )
    return df


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--solvers", default="daqp,proxqp,osqp,quadprog")
    ap.add_argument("--settings", default="default,high_accuracy,low_accuracy")
    ap.add_argument("--out", type=Path, help="write the table as CSV here too")
    a = ap.parse_args()
    solvers = a.solvers.split(",")
    presets = a.settings.split(",")
    info = json.loads((a.dir / "data" / f"{NAME}.json").read_text())
    qpb = qpbenchmark_verdict(a.dir, solvers)
    ours = suite_verdict(a.dir, solvers, presets, float(info["runtime_limit_s"]))
    table = qpb.merge(ours, on=["solver", "settings"], how="outer")
    n = len(pd.read_csv(a.dir / "data" / f"{NAME}_meta.csv"))
    print(f"{n} QPs ({info['problems']}); qpbenchmark time limit {info['runtime_limit_s']} s")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(table.sort_values(["settings", "solver"]).to_string(index=False, float_format="%.4g"))
    if a.out:
        table.to_csv(a.out, index=False)


if __name__ == "__main__":
    main()
