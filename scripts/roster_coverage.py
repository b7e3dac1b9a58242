"""Issue 24 §4: does every roster robot run every family its joints allow, from
``robot = "NAME"`` and the defaults? One generated instance per (roster robot, family) — seed
``--seed`` — every method at its defaults on its default backend, run through the harness; then
a table of what ran, what was refused and why (the generator's reason, a method's skip or
error message), and every "out of reach" refusal (there should be none).

    .venv/bin/python scripts/roster_coverage.py --seed 4 --workers 2 [--out /tmp/coverage]
    .venv/bin/python scripts/roster_coverage.py --table /tmp/coverage/cov-s4   # table only
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import pandas as pd

from bench import api

VERDICTS = ("solved", "meets_task")


def _table(run_dir: Path, skipped: list[tuple[str, str, str]]) -> None:
    run = api.load(run_dir)
    frames = {f: run.frame(f) for f in run.meta["families"]}
    robots = {}
    for f, df in frames.items():
        params = run.meta["families"][f]["instances"]
        for inst, g in df.groupby("instance"):
            rb = params.get(inst, {}).get("robot", "")
            rb = rb["name"] if isinstance(rb, dict) else (rb or "(no robot)")
            st = Counter(g["status"])
            ok = int((g["status"] == "ok").sum())
            met = int(g["meets_task"].astype(bool).sum())
            cell = f"{ok}/{len(g)} ran, {met} meet the task"
            other = {k: v for k, v in st.items() if k != "ok"}
            if other:
                cell += " (" + ", ".join(f"{v} {k}" for k, v in sorted(other.items())) + ")"
            robots.setdefault(rb, {})[f] = cell
    for f, rb, why in skipped:
        robots.setdefault(rb or "(no robot)", {})[f] = f"refused: {why}"
    fams = sorted({f for r in robots.values() for f in r})
    print("| robot | " + " | ".join(fams) + " |")
    print("|---" * (len(fams) + 1) + "|")
    for rb in sorted(robots, key=str.lower):
        print(f"| {rb} | " + " | ".join(robots[rb].get(f, "–") for f in fams) + " |")
    print("\nNot run (status other than ok), with the message:")
    reach = 0
    for f, df in frames.items():
        bad = df[df["status"] != "ok"].drop_duplicates(["instance", "method"])
        for _, r in bad.iterrows():
            print(f"- {f} · {r['instance']} · {r['method']}: {r['status']}: {r['message'][:200]}")
        reach += int(df["message"].fillna("").str.contains("out of reach").sum())
    print(f"\n'out of reach' in any message: {reach}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="/tmp/coverage")
    ap.add_argument("--family", help="families (default: every one with a generator)")
    ap.add_argument("--table", help="a run folder of this script: print its table only")
    a = ap.parse_args()
    gs = api.generate(a.family, count=1, seed=a.seed)
    skipped = [(s.family, s.robot, s.reason) for s in gs.skipped]
    if a.table:
        _table(Path(a.table), skipped)
        return
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    suite = out / f"coverage-s{a.seed}.toml"
    suite.write_text(gs.toml(f"coverage-s{a.seed}"))
    run = api.run(str(suite), workers=a.workers, out=out, run_id=f"cov-s{a.seed}", rerun=False)
    pd.set_option("display.width", 200)
    _table(run.path, skipped)


if __name__ == "__main__":
    main()
