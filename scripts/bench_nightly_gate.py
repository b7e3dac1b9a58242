"""Measure the regression gate's targets (issues 17 and 26) with the suite itself, on a quiet
machine; one command per target:

    # plain compare of unchanged runs: N + 1 runs of `--suite nightly --family synthesis
    # --repeat 5`, each consecutive pair compared (target: exit 0 on 5 of 5 pairs)
    .venv/bin/python scripts/bench_nightly_gate.py --out /tmp/g-pairs --compare-pairs 5
    # one backend planted at × 1.5, a different one each try, each planted run compared with
    # an unchanged one (target: exit 1, that backend a group regression, nothing else, 5 of 5)
    .venv/bin/python scripts/bench_nightly_gate.py --out /tmp/g-planted --compare-planted 1.5
    # three unchanged full nightlies (0 confirmed regressions, folder sizes, ≤ 20 min each),
    # then × 1.5 and two nightlies of × 1.2 on one backend (reported within two nightlies)
    .venv/bin/python scripts/bench_nightly_gate.py --out /tmp/gate
    .venv/bin/python scripts/bench_nightly_gate.py --out /tmp/gate-syn --family synthesis

In ``--out``, in this order, with ``--workers`` worker processes (default 2):

1. ``--unchanged`` nightlies (default 3) of the unchanged code, ``--keep 1``: the exit code,
   the timing regressions, the "not confirmed" count, the elapsed time of each (confirmation
   pass included) beside the CPU time of the nightly and its workers over ``--workers`` (what
   it would take on idle cores: on a shared machine the elapsed time is not the nightly's),
   and the size of a run folder (the latest with recordings, older ones pruned);
2. from a copy of that folder, one nightly with ``TRAJBENCH_SLOWDOWN=<--slow>=1.5``: which
   cases were flagged against the cases of that backend whose base solve is ≥ 20 µs;
3. from another copy, two nightlies with ``×1.2`` (``--persist``): whether the second flags a
   step (or a confirmed regression) on that backend;
4. with ``--curve F1,F2,...``: one planted nightly per factor, each from a copy of ``--out``
   after the unchanged nightlies (reused when ``gate.json`` already records them): how many
   of the backend's cases each factor flags, and how many of the others — the smallest
   factor found in ≥ 90 % of the backend's cases ≥ 20 µs in one night, measured;
5. from the last two unchanged nightlies, a replay: each QP backend's cases shifted by a
   factor in the comparison's own drift-corrected residuals, judged by the nightly's first
   pass (bench/gate/noise.py); the smallest factor that flags ≥ 90 % of a backend's cases ≥ 20 µs,
   median over the backends (the confirmation pass is not replayed: it re-runs cases).

Prints one table and writes ``gate.json`` in ``--out``. Nothing is asserted: these are
measurements (timings on a shared machine vary; say so beside them).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

MIN_SOLVE_S = 20e-6  # the "every case of that backend with a solve ≥ 20 µs"


def nightly(out: Path, run_id: str, args, env_extra: dict | None = None) -> dict:
    """One ``trajbench nightly`` in ``out``: exit code, elapsed s, the comparison's figures."""
    cmd = [sys.executable, "-m", "bench", "nightly", "--out", str(out), "--run-id", run_id]
    cmd += ["--workers", str(args.workers), "--keep", "1"]
    for f in args.family or []:
        cmd += ["--family", f]
    if args.repeat:
        cmd += ["--repeat", str(args.repeat)]
    env = {**os.environ, **(env_extra or {})}
    load0, r0 = os.getloadavg()[0], resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    elapsed = time.monotonic() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    (out / f"{run_id}.log").write_text(p.stderr)
    rec = {"run_id": run_id, "exit": p.returncode, "elapsed_s": round(elapsed, 1)}
    # CPU seconds of the nightly and all its workers: on a shared machine, cpu_s / workers is
    # what the nightly would take on that many idle cores (a lower bound: waits not counted)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    rec["cpu_s"] = round(cpu, 1)
    rec["cpu_s_per_worker"] = round(cpu / args.workers, 1)
    rec["load_avg_1min"] = [round(load0, 2), round(os.getloadavg()[0], 2)]
    rec["summary"] = p.stdout.strip()
    meta_p = out / run_id / "run.json"
    if meta_p.is_file():
        m = json.loads(meta_p.read_text()).get("nightly", {})
        conf = m.get("confirmation", {})
        rec["confirm_s"] = conf.get("elapsed_s", 0.0)
        rec["confirmed"] = list(conf.get("confirmed", {}))
        rec["folder_mb"] = m.get("folder_mb")
    cmp_p = out / run_id / "compare.json"
    if cmp_p.is_file():
        cmp = json.loads(cmp_p.read_text())
        ch = cmp["changes"]
        rec["regressions"] = [
            (c["kind"], " · ".join(c["key"].values())) for c in ch if c["severity"] == "regression"
        ]
        rec["timing_regressions"] = sum(
            1
            for c in ch
            if c["severity"] == "regression" and c["kind"] in ("timing", "step", "group")
        )
        rec["not_confirmed"] = sum(1 for c in ch if c["severity"] == "not confirmed")
        rec["matched"] = cmp["matched_cases"]
    print(
        f"  {run_id}: exit {p.returncode}, {elapsed / 60:.1f} min "
        f"(CPU {cpu / 60:.1f} min = {cpu / args.workers / 60:.1f} min per worker, load "
        f"{load0:.1f}) "
        f"(confirmation {rec.get('confirm_s', 0):.0f} s), "
        f"{rec.get('timing_regressions', '–')} timing regressions, "
        f"{rec.get('not_confirmed', '–')} not confirmed",
        flush=True,
    )
    return rec


def folder_sizes(out: Path) -> dict:
    from bench.gate.history import folder_bytes

    return {d.name: round(folder_bytes(d) / 2**20, 1) for d in sorted(out.iterdir()) if d.is_dir()}


def typical_times(out: Path, run_ids: list[str]) -> dict:
    """{case key: median over the given runs of its median wall time per call}: a case's
    typical solve time, steadier than one run's (which decides whether it is ≥ 20 µs)."""
    import numpy as np

    from bench.gate.compare import load_run

    per: dict = {}
    for rid in run_ids:
        if not (out / rid / "run.json").is_file():
            continue
        for k, c in load_run(out / rid).cases.items():
            if c.status == "ok" and len(c.times):
                per.setdefault(k, []).append(float(np.median(c.times)))
    return {k: float(np.median(v)) for k, v in per.items()}


def planted_check(
    out: Path, base_id: str, run_id: str, backend: str, typical: dict | None = None
) -> dict:
    """Which cases the planted run flagged (regression, confirmed) against those it should:
    the backend's cases whose typical solve (``typical``, else the base run's) is ≥ 20 µs."""
    from bench.gate.compare import load_run

    base = load_run(out / base_id)
    cmp = json.loads((out / run_id / "compare.json").read_text())
    flagged = set()
    groups = []
    for c in cmp["changes"]:
        if c["severity"] != "regression" or c["kind"] not in ("timing", "step", "group"):
            continue
        if c.get("cases"):  # a group's regression or step: its cases
            flagged |= {tuple(k) for k in c["cases"]}
            groups.append(c["what"])
        else:
            flagged.add(tuple(c["key"].values()))
    should = set()
    for k, c in base.cases.items():
        if k[3] == backend and c.status == "ok" and len(c.times):
            t = (typical or {}).get(k, float(sorted(c.times)[len(c.times) // 2]))
            if t >= MIN_SOLVE_S:
                should.add(k)
    others = [k for k in base.cases if k[3] != backend]
    return {
        "should": len(should),
        "backend_cases": sum(1 for k in base.cases if k[3] == backend),
        "flagged_of_backend": sum(1 for k in flagged if k[3] == backend),
        "other_cases": len(others),
        "flagged_of_those": len(should & flagged),
        "missed": sorted(" · ".join(k) for k in should - flagged),
        "flagged_elsewhere": sorted(" · ".join(k) for k in flagged - should),
        "flagged_other_backends": sorted(" · ".join(k) for k in flagged if k[3] != backend),
        "groups": groups,
    }


def replay(out: Path, base_id: str, new_id: str, factors) -> dict:
    """The smallest factor at which a QP backend is flagged as a group (or in ≥ 90 % of its
    cases; see the module doc)."""
    from dataclasses import replace

    from bench.gate import noise
    from bench.gate.compare import load_run, timing_input
    from bench.gate.history import noise_for

    base, new = load_run(out / base_id), load_run(out / new_id)
    hist = noise_for(out, base, new)
    timed = {}
    for k in sorted(set(base.cases) & set(new.cases)):
        ti = timing_input(base.cases[k], new.cases[k], hist.get(k), backend=k[3])
        if ti is not None:
            timed[k] = ti[1]
    backends = sorted({k[3] for k in timed if k[3].split(":")[0] in ("direct", "qpsolvers")})
    d0 = noise.drift(timed)
    per_backend = {}
    for b in backends:
        mine = [k for k in timed if k[3] == b and math.exp(timed[k].y_base) >= MIN_SOLVE_S]
        if not mine:
            continue
        found = None
        for f in factors:
            cases = {
                k: replace(c, y_new=c.y_new + math.log(f)) if k in mine else c
                for k, c in timed.items()
            }
            j = noise.judge(cases, d=d0, fdr=noise.SCREEN_FDR)
            hit = any(g.group.label == b and g.severity == "regression" for g in j.groups)
            share = sum(j.cases[k].severity == "regression" for k in mine) / len(mine)
            if hit or share >= 0.9:
                found = f
                break
        per_backend[b] = found
    got = sorted(f for f in per_backend.values() if f is not None)
    return {
        "per_backend": per_backend,
        "median": got[len(got) // 2] if got else None,
        "worst": got[-1] if got else None,
        "not_reached": [b for b, f in per_backend.items() if f is None],
    }


def curve(out: Path, args, last: str) -> list:
    """One planted nightly per factor of ``--curve``, each from a copy of ``out``."""
    typical = typical_times(out, [f"u{i}" for i in range(1, args.unchanged + 1)])
    rows = []
    for f in [float(x) for x in args.curve.split(",")]:
        c_out = out.parent / f"{out.name}-curve-{f:g}"
        shutil.rmtree(c_out, ignore_errors=True)
        shutil.copytree(out, c_out)
        print(f"planted × {f:g} on {args.slow} in {c_out}", flush=True)
        env = {"TRAJBENCH_TEST_BACKENDS": "1", "TRAJBENCH_SLOWDOWN": f"{args.slow}={f:g}"}
        rec = nightly(c_out, "c1", args, env)
        rec["factor"] = f
        rec["check"] = planted_check(c_out, last, "c1", args.slow, typical)
        ch = rec["check"]
        print(
            f"    × {f:g}: {ch['flagged_of_those']} of {ch['should']} cases ≥ 20 µs flagged, "
            f"{ch['flagged_of_backend']} of the backend's {ch['backend_cases']}, "
            f"{len(ch['flagged_other_backends'])} of the other backends' {ch['other_cases']}",
            flush=True,
        )
        rows.append(rec)
    return rows


def run_once(out: Path, run_id: str, args, env_extra: dict | None = None) -> dict:
    """One ``trajbench run --suite nightly --family ... --repeat ...`` into ``out``."""
    cmd = [sys.executable, "-m", "bench", "run", "--suite", "nightly", "--out", str(out)]
    cmd += ["--run-id", run_id, "--workers", str(args.workers), "--no-rerun"]
    for f in args.family or ["synthesis"]:
        cmd += ["--family", f]
    cmd += ["--repeat", str(args.repeat or 5)]
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=ROOT, env={**os.environ, **(env_extra or {})},
                       capture_output=True, text=True, check=False)  # fmt: skip
    (out / f"{run_id}.log").write_text(p.stderr)
    print(f"  run {run_id}: exit {p.returncode}, {(time.monotonic() - t0) / 60:.1f} min",
          flush=True)  # fmt: skip
    return {"run_id": run_id, "exit": p.returncode}


def compare_once(out: Path, base: str, new: str) -> dict:
    """``trajbench compare`` of two run folders: exit code and what it flagged."""
    p = subprocess.run(
        [sys.executable, "-m", "bench", "compare", str(out / base), str(out / new), "--json"],
        cwd=ROOT, capture_output=True, text=True, check=False,
    )  # fmt: skip
    rec = {"base": base, "new": new, "exit": p.returncode}
    try:
        js = json.loads(p.stdout)
    except ValueError:
        rec["error"] = p.stderr[-500:]
        return rec
    rec["drift"] = js.get("drift")
    rec["regressions"] = [
        {"kind": c["kind"], "key": " · ".join(c["key"].values()), "what": c["what"],
         "detail": c["detail"][:200]}
        for c in js["changes"] if c["severity"] == "regression"
    ]  # fmt: skip
    rec["improvements"] = sum(1 for c in js["changes"] if c["severity"] == "improvement")
    return rec


def compare_pairs(out: Path, args) -> dict:
    """``--compare-pairs N``: N + 1 unchanged runs, each consecutive pair compared."""
    runs = [run_once(out, f"r{i}", args) for i in range(args.compare_pairs + 1)]
    pairs = [compare_once(out, f"r{i}", f"r{i + 1}") for i in range(args.compare_pairs)]
    for p in pairs:
        print(f"  {p['base']} → {p['new']}: exit {p['exit']}, regressions {p['regressions']}")
    ok = sum(p["exit"] == 0 for p in pairs)
    print(f"unchanged pairs: exit 0 on {ok} of {len(pairs)}")
    return {"runs": runs, "pairs": pairs, "exit0": ok}


def compare_planted(out: Path, args) -> dict:
    """``--compare-planted F``: one unchanged run, then ``--tries`` runs each with one QP
    backend planted at × F (the backends with the most cases, a different one each time),
    each compared with the unchanged run: did it exit 1 with exactly that backend's group?"""
    from bench.gate.compare import load_run

    run_once(out, "base", args)
    base = load_run(out / "base")
    count: dict = {}
    for k, c in base.cases.items():
        if c.status == "ok" and k[3] != "numpy":
            count[k[3]] = count.get(k[3], 0) + 1
    backends = sorted(count, key=lambda b: -count[b])[: args.tries]
    rows = []
    for i, be in enumerate(backends):
        env = {"TRAJBENCH_TEST_BACKENDS": "1", "TRAJBENCH_SLOWDOWN": f"{be}={args.compare_planted}"}
        run_once(out, f"p{i}", args, env)
        rec = compare_once(out, "base", f"p{i}")
        rec["planted"] = be
        regs = rec.get("regressions", [])
        rec["ok"] = (
            rec["exit"] == 1
            and len(regs) == 1
            and regs[0]["kind"] == "group"
            and regs[0]["what"].startswith(f"backend {be}:")
        )
        print(f"  × {args.compare_planted:g} on {be} ({count[be]} cases): exit {rec['exit']}, "
              f"as required: {rec['ok']}, regressions {regs}", flush=True)  # fmt: skip
        rows.append(rec)
    ok = sum(r["ok"] for r in rows)
    print(f"planted × {args.compare_planted:g}: reported as that backend's group alone on "
          f"{ok} of {len(rows)}")  # fmt: skip
    return {"tries": rows, "as_required": ok}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="an empty folder for the nightlies")
    ap.add_argument("--family", action="append", help="only these families (a smoke selection)")
    ap.add_argument("--repeat", type=int)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--unchanged", type=int, default=3)
    ap.add_argument("--slow", default="direct:daqp", help="the QP backend slowed down")
    ap.add_argument("--factor", type=float, default=1.5)
    ap.add_argument("--persist", type=float, default=1.2)
    ap.add_argument("--skip-planted", action="store_true")
    ap.add_argument("--skip-persist", action="store_true", help="the planted ×1.5 night only")
    ap.add_argument(
        "--curve",
        help="comma-separated factors: one planted nightly each (from a copy of --out after "
        "the unchanged nightlies, reused when gate.json records them): the share of the "
        "backend's cases flagged per factor",
    )
    ap.add_argument("--compare-pairs", type=int, help="N + 1 unchanged runs, N pairs compared")
    ap.add_argument("--compare-planted", type=float, help="× F on one backend per try")
    ap.add_argument("--tries", type=int, default=5, help="planted tries (--compare-planted)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.compare_pairs or args.compare_planted:
        res = (compare_pairs if args.compare_pairs else compare_planted)(out, args)
        (out / "gate.json").write_text(json.dumps(res, indent=2, default=str))
        print(f"written: {out / 'gate.json'}")
        return 0
    res: dict = {"args": vars(args), "unchanged": []}
    last, prev = f"u{args.unchanged}", f"u{args.unchanged - 1}"
    gate = out / "gate.json"
    if args.curve and gate.is_file() and (out / last / "run.json").is_file():
        res = json.loads(gate.read_text())  # the unchanged nightlies are there: reuse them
        print(f"reusing the {args.unchanged} unchanged nightlies in {out}", flush=True)
        res["curve"] = curve(out, args, last)
        gate.write_text(json.dumps(res, indent=2, default=str))
        print(json.dumps(res["curve"], indent=1))
        return 0
    print(f"unchanged code, {args.unchanged} nightlies in {out}", flush=True)
    for i in range(1, args.unchanged + 1):
        res["unchanged"].append(nightly(out, f"u{i}", args))
    res["sizes_mb"] = folder_sizes(out)
    typical = typical_times(out, [f"u{i}" for i in range(1, args.unchanged + 1)])
    if args.curve:
        res["curve"] = curve(out, args, last)
    if args.unchanged >= 2:
        res["replay"] = replay(out, prev, last, [1.05, 1.1, 1.15, 1.2, 1.3, 1.5, 2, 3, 5])
    if not args.skip_planted:
        env = {"TRAJBENCH_TEST_BACKENDS": "1"}
        p_out = out.parent / f"{out.name}-planted"
        shutil.rmtree(p_out, ignore_errors=True)
        shutil.copytree(out, p_out)
        print(f"planted × {args.factor:g} on {args.slow} in {p_out}", flush=True)
        rec = nightly(
            p_out, "p1", args, {**env, "TRAJBENCH_SLOWDOWN": f"{args.slow}={args.factor}"}
        )
        rec["check"] = planted_check(p_out, last, "p1", args.slow, typical)
        res["planted"] = rec
    if not args.skip_planted and not args.skip_persist:
        q_out = out.parent / f"{out.name}-persist"
        shutil.rmtree(q_out, ignore_errors=True)
        shutil.copytree(out, q_out)
        print(f"planted × {args.persist:g} on {args.slow}, two nightlies, in {q_out}", flush=True)
        slow = {**env, "TRAJBENCH_SLOWDOWN": f"{args.slow}={args.persist}"}
        q1 = nightly(q_out, "q1", args, slow)
        q1["check"] = planted_check(q_out, last, "q1", args.slow, typical)
        q2 = nightly(q_out, "q2", args, slow)
        # flagged: steps over q1, q2
        q2["check"] = planted_check(q_out, "q1", "q2", args.slow, typical)
        res["persist"] = [q1, q2]
    (out / "gate.json").write_text(json.dumps(res, indent=2, default=str))
    print("\nsummary")
    for r in res["unchanged"]:
        print(
            f"  {r['run_id']}: exit {r['exit']}, {r['elapsed_s'] / 60:.1f} min "
            f"({r['cpu_s_per_worker'] / 60:.1f} CPU min per worker), "
            f"{r.get('timing_regressions', '–')} timing regressions, regressions "
            f"{r.get('regressions', '–')}"
        )
    print(f"  folder sizes (MiB; the latest keeps its recordings): {res['sizes_mb']}")
    if "replay" in res:
        print(f"  replay, smallest factor flagged in ≥ 90 % of a backend's cases: {res['replay']}")
    for r in [res.get("planted"), *res.get("persist", [])]:
        if r:
            print(f"  {r['run_id']}: exit {r['exit']}, {r['check']}")
    print(f"written: {out / 'gate.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
