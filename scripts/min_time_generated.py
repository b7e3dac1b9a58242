"""Issue 24's min_time target on a generated set: every time-optimal method that meets the
task is within 0.5 % of the best verified duration, or its miss is labelled (the message says
why: problems/min_time/evaluate.py ``_gap_label``). Generates ``--count`` instances per roster
robot from ``--seed``, runs every method at its defaults on its default backend (collocation
without compiling its NLP unless ``--codegen``: the same answer to 1e-9, tests/
test_min_time_scale.py, without a C compile per instance), and tabulates per method.

    .venv/bin/python scripts/min_time_generated.py --seed 7001 --count 2 --workers 2
    .venv/bin/python scripts/min_time_generated.py --seed 7001 --count 2 --table DIR
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from bench import api

TIME_OPTIMAL = ("toppra", "convex", "collocation", "drake_toppra", "ruckig")
LABEL = "gap above"


def _table(run_dir: Path) -> None:
    df = api.load(run_dir).frame("min_time")
    df = df.assign(base=df["method"].str.replace(r"\(.*\)", "", regex=True))
    n_inst = df["instance"].nunique()
    robots = {re.sub(r"^min_time-(.*)-s\d+-\d+$", r"\1", i) for i in df["instance"].unique()}
    print(f"{n_inst} instances over {len(robots)} robots ({run_dir})\n")
    print("| method | cases | meet the task | of them ≤ 0.5 % | > 0.5 %, labelled | "
          "> 0.5 %, unlabelled | largest gap met (%) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    unlabelled = []
    for m in TIME_OPTIMAL + ("poly345", "cycloidal"):
        g = df[df["base"] == m]
        if g.empty:
            continue
        met = g[g["meets_task"]]
        near = met[met["gap_vs_best_pct"] <= 0.5]
        far = met[met["gap_vs_best_pct"] > 0.5]
        lab = far[far["message"].fillna("").str.contains(LABEL, regex=False)]
        unl = far.drop(lab.index)
        unlabelled += [(m, r["instance"], r["gap_vs_best_pct"]) for _, r in unl.iterrows()]
        top = met["gap_vs_best_pct"].max() if len(met) else float("nan")
        print(
            f"| {m} | {len(g)} | {len(met)} | {len(near)} | {len(lab)} | {len(unl)} | {top:.3g} |"
        )
    print("\nLabels of the cases met further than 0.5 %:")
    for _, r in df[df["meets_task"] & (df["gap_vs_best_pct"] > 0.5)].iterrows():
        why = [p for p in str(r["message"]).split("; ") if p.startswith(LABEL)]
        print(f"- {r['instance']} · {r['method']}: {why[0] if why else '(unlabelled)'}")
    print("\nCases not meeting the task (time-optimal methods), by reason:")
    bad = df[df["base"].isin(TIME_OPTIMAL) & ~df["meets_task"]]
    for _, r in bad.iterrows():
        print(f"- {r['instance']} · {r['method']}: {r['status']}: {str(r['message'])[:160]}")
    print(f"\nunlabelled misses: {len(unlabelled)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=7001)
    ap.add_argument("--count", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="/tmp/min_time_generated")
    ap.add_argument("--codegen", action="store_true", help="collocation compiles its NLP")
    ap.add_argument("--table", help="a run folder of this script: print its table only")
    a = ap.parse_args()
    if a.table:
        _table(Path(a.table))
        return
    gs = api.generate("min_time", count=a.count, seed=a.seed)
    text = gs.toml(f"min_time-s{a.seed}")
    if not a.codegen:
        text = text.replace('"collocation"', '"collocation(codegen=false)"')
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    suite = out / f"min_time-s{a.seed}.toml"
    suite.write_text(text)
    run = api.run(str(suite), workers=a.workers, out=out, run_id=f"mt-s{a.seed}", rerun=False)
    _table(run.path)


if __name__ == "__main__":
    main()
