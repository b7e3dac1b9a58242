"""The timing gate (bench/gate/noise.py ``judge``) on simulated comparisons of the measured size
(tests/gate_folders.py: 651 synthesis-like cases, σ 0.18 per case, drift × 1.35, each backend
and instance drifting within ±10 %): false alarms of unchanged code, and one backend planted.

    .venv/bin/python scripts/bench_gate_sim.py --n 20                 # unchanged, normal noise
    .venv/bin/python scripts/bench_gate_sim.py --n 20 --tails 4       # Student-t(4) case noise
    .venv/bin/python scripts/bench_gate_sim.py --n 20 --plant 1.5     # one backend × 1.5
    # × 1.2 on one backend for two nightlies after eight, per-night group drifts ±6 %: is it
    # a group step after the second (bench/gate/history.py group_steps_for)?
    .venv/bin/python scripts/bench_gate_sim.py --n 6 --persist 1.2 --group-drift 0.06

Prints, per comparison with anything flagged, what was; then the counts (seeds 1000 + i).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.gate import noise, robust  # noqa: E402
from tests.gate_folders import simulate, synthesis_like_keys  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--plant", type=float, help="× F on one QP backend, a different one each")
    ap.add_argument("--tails", type=float, default=math.inf, help="Student-t df of case noise")
    ap.add_argument("--persist", type=float, help="× F for two nightlies after eight")
    ap.add_argument("--group-drift", type=float, default=0.06, help="per night (--persist)")
    args = ap.parse_args()
    keys = synthesis_like_keys()
    if args.persist:
        return persist(args, keys)
    se = 0.03 * math.sqrt(robust.median_var(5))
    exit1 = found = others = 0
    for seed in range(args.n):
        rng = np.random.default_rng(1000 + seed)
        be = f"qp:b{seed % 27:02d}"
        plant = {k: args.plant for k in keys if k[3] == be} if args.plant else {}
        b, n = simulate(keys, rng, df=args.tails, plant=plant)
        cases = {k: noise.CaseTiming(b[k], n[k], se, se, n_repeats=5) for k in keys}
        j = noise.judge(cases)
        groups = [(g.group.name, round(g.ratio, 2), g.severity) for g in j.groups if g.severity]
        flagged = [k for k, v in j.cases.items() if v.severity]
        regs = [g for g in groups if g[2] == "regression"]
        regs += [k for k in flagged if j.cases[k].severity == "regression"]
        exit1 += bool(regs)
        if args.plant:
            hit = any(g[0] == f"backend {be}" and g[2] == "regression" for g in groups)
            found += hit
            others += any(g[0] != f"backend {be}" for g in groups) or bool(flagged)
        if groups or flagged:
            print(f"  seed {1000 + seed}: groups {groups}, cases {len(flagged)}", flush=True)
    print(f"{args.n} comparisons: exit 1 on {exit1}", end="")
    if args.plant:
        print(f"; the planted backend found as a group {found}, anything else flagged {others}")
    else:
        print()
    return 0


def persist(args, keys) -> int:
    """Synthetic nightly histories (case noise 0.127 a night, σ 0.18 between two), × F on one
    backend in the last two: found as that backend's group step after the second?"""
    import shutil
    import tempfile

    from bench.gate.compare import load_run
    from bench.gate.history import append_history, group_steps_for
    from tests.gate_folders import repeats, write_run

    hits = other = 0
    for seed in range(args.n):
        rng = np.random.default_rng(500 + seed)
        y0, _ = simulate(keys, rng)
        out = Path(tempfile.mkdtemp(prefix="gate-sim-"))
        be = f"qp:b{seed % 27:02d}"
        dirs = []
        for night in range(10):
            plant = {k: args.persist for k in keys if k[3] == be} if night >= 8 else {}
            b, n = simulate(keys, rng, sigma=0.127, drift=0.0, group_drift=args.group_drift,
                            plant=plant)  # fmt: skip
            ys = {k: y0[k] + n[k] - b[k] for k in keys}
            meta = {"date": f"2026-01-{night + 1:02d}T00:00:00", "suite": "sim",
                    "machine": {"fingerprint": "sim"}}  # fmt: skip
            d = write_run(out / f"n{night}", {k: repeats(y, rng, 5, 0.01) for k, y in ys.items()},
                          meta=meta)  # fmt: skip
            dirs.append(d)
            if night < 9:
                append_history(out, load_run(d), {})
        got = [s.group.label for s in group_steps_for(out, load_run(dirs[9]))]
        hits += be in got
        other += any(g != be for g in got)
        print(f"  seed {500 + seed}: {be} × {args.persist:g}: steps {got}", flush=True)
        shutil.rmtree(out, ignore_errors=True)
    print(f"{args.n} histories (group drift ±{args.group_drift:.0%} a night): found after two "
          f"nightlies {hits}, other groups stepped {other}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
