"""How much each measure against noise at the source lowers the between-run spread of a case's
median (issue 26 §3): repeats spread over two worker processes, workers pinned to cores.

    .venv/bin/python scripts/bench_noise_source.py --out /tmp/noise-src \\
        --family synthesis --instance sin_m50,exp_m50 --repeat 6 --runs 3

For each setting — ``one process`` (TRAJBENCH_GENERATIONS=1 TRAJBENCH_PIN=0: the old
runner), ``two processes`` (the default, unpinned), and on machines with ≥ 3 cores ``two
processes, pinned`` — ``--runs`` runs of the selection (``--executor``, default process with
``--workers``), then:

- **between runs**: the robust spread (MAD-σ) of the drift-corrected log ratios of the case
  medians over each pair of consecutive runs, its median over the pairs — what the gate sees;
- **within a run** (two-process runs only): per case, the log ratio of the median of the
  repeats in its second worker process over that in its first, corrected for the run's
  median of it; its robust spread over cases, less the part the repeats' own scatter
  explains, is √2 σ_p, σ_p the spread of one process's effect on a case. A median over one
  process carries σ_p², over two σ_p²/2: the within-run figure predicts the reduction
  without a second run (a measurement that a shared machine cannot spoil as much as a
  between-run one).

Prints a table, writes ``noise_source.json`` in ``--out``. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SETTINGS = {
    "one process": {"TRAJBENCH_GENERATIONS": "1", "TRAJBENCH_PIN": "0"},
    "two processes": {"TRAJBENCH_PIN": "0"},
    "two processes, pinned": {},
}


def run(out: Path, rid: str, args, env: dict) -> Path:
    cmd = [sys.executable, "-m", "bench", "run", "--out", str(out), "--run-id", rid, "--no-rerun"]
    cmd += ["--suite", args.suite, "--repeat", str(args.repeat), "--executor", args.executor]
    if args.executor != "serial":
        cmd += ["--workers", str(args.workers)]
    for k in ("family", "instance", "method", "backend"):
        if getattr(args, k):
            cmd += [f"--{k}", getattr(args, k)]
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=ROOT, env={**os.environ, **env}, capture_output=True,
                       text=True, check=False)  # fmt: skip
    print(f"  {rid}: exit {p.returncode}, {time.monotonic() - t0:.0f} s", flush=True)
    if p.returncode != 0:
        print(p.stderr[-2000:])
    return out / rid


def medians(d: Path) -> dict:
    from bench.gate.compare import load_run

    out = {}
    for k, c in load_run(d).cases.items():
        t = c.cpu_times or c.times
        if c.status == "ok" and len(t):
            out[k] = math.log(float(np.median(t)))
    return out


def between(dirs: list[Path]) -> float:
    from bench.gate.robust import mad_sigma

    ms = [medians(d) for d in dirs]
    spreads = []
    for a, b in zip(ms, ms[1:]):
        ks = sorted(set(a) & set(b))
        r = np.array([b[k] - a[k] for k in ks])
        spreads.append(mad_sigma(r - np.median(r)))
    return float(np.median(spreads)) if spreads else math.nan


def within(d: Path) -> dict:
    """σ_p from the two worker processes of each case in one run (module doc)."""
    import pandas as pd

    from bench.gate.robust import mad_sigma, median_var

    diffs, rep = [], []
    for p in d.glob("*.csv"):
        df = pd.read_csv(p)
        if "worker" not in df or "solve_time_s" not in df:
            continue
        df = df[df["status"] == "ok"]
        t = df["solve_proc_cpu_s"].fillna(df["solve_time_s"])
        df = df.assign(y=np.log(t.clip(lower=1e-12)))
        for _, g in df.groupby(["family", "instance", "method", "backend", "settings"]):
            ws = list(dict.fromkeys(g.sort_values("repeat")["worker"]))
            if len(ws) < 2:
                continue
            a, b = g[g["worker"] == ws[0]]["y"], g[g["worker"] == ws[1]]["y"]
            if len(a) < 2 or len(b) < 2:
                continue
            diffs.append(float(np.median(b) - np.median(a)))
            n = min(len(a), len(b))
            s = mad_sigma(np.concatenate([a - np.median(a), b - np.median(b)]))
            rep.append(2 * s * s * median_var(n))  # variance of the difference from repeats
    if len(diffs) < 5:
        return {}
    x = np.array(diffs)
    total = mad_sigma(x - np.median(x)) ** 2
    sp2 = max(0.0, (total - float(np.median(rep))) / 2.0)
    return {"cases": len(x), "sd_of_difference": math.sqrt(total), "sigma_process": math.sqrt(sp2),
            "repeats_part": math.sqrt(float(np.median(rep)))}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--suite", default="nightly")
    ap.add_argument("--family", default="synthesis")
    ap.add_argument("--instance")
    ap.add_argument("--method")
    ap.add_argument("--backend")
    ap.add_argument("--repeat", type=int, default=6)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--executor", default="process", choices=["serial", "process"])
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cores = len(os.sched_getaffinity(0))
    res: dict = {"args": vars(args), "cores": cores, "settings": {}}
    for name, env in SETTINGS.items():
        if name.endswith("pinned") and cores < 3:
            res["settings"][name] = "not measured: pinning needs 3 cores or more"
            continue
        print(name, flush=True)
        tag = name.replace(" ", "-").replace(",", "")
        dirs = [run(out, f"{tag}-{i}", args, env) for i in range(args.runs)]
        rec = {"between_runs_sigma": between(dirs)}
        if name != "one process":
            w = [within(d) for d in dirs]
            w = [x for x in w if x]
            if w:
                sp = float(np.median([x["sigma_process"] for x in w]))
                rec["within_run"] = w
                rec["sigma_process"] = sp
        res["settings"][name] = rec
    one = res["settings"].get("one process", {})
    two = res["settings"].get("two processes", {})
    print("\nsetting                   between-run σ of a case's median (drift removed)")
    for name, rec in res["settings"].items():
        if isinstance(rec, str):
            print(f"  {name:24s} {rec}")
            continue
        extra = (
            f"  (σ of one process's effect {rec['sigma_process']:.3f})"
            if "sigma_process" in rec
            else ""
        )
        print(f"  {name:24s} {rec['between_runs_sigma']:.3f}{extra}")
    if one and two and isinstance(one, dict) and isinstance(two, dict):
        b1, b2 = one["between_runs_sigma"], two["between_runs_sigma"]
        res["two_over_one"] = b2 / b1 if b1 > 0 else math.nan
        print(f"two processes / one process: × {res['two_over_one']:.2f} (between runs)")
        if "sigma_process" in two:  # predicted from within runs: σ_p²/2 instead of σ_p²
            sp = two["sigma_process"]
            rest = max(b1 * b1 / 2 - sp * sp, 0.0)  # a run's variance less one process's
            pred = math.sqrt((rest + sp * sp / 2) * 2) / b1 if b1 > 0 else math.nan
            res["two_over_one_predicted"] = pred
            print(f"  predicted from within runs: × {pred:.2f}")
    (out / "noise_source.json").write_text(json.dumps(res, indent=2, default=str))
    print(f"written: {out / 'noise_source.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
