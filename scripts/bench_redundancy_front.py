"""Quality–cost fronts of the redundancy family, measured in one process (one run).

For every instance: ``pinv`` (the baseline) and ``nlp_path`` (the whole-path yardstick) once,
then a sweep of every method that trades manipulability against tracking —
``gradient_projection`` and ``qp`` over their ``gain``, ``qp_tube`` over ``gain`` ×
``tube`` × ``horizon``, ``pink`` (warm-started, qpsolvers:daqp) over its ManipulabilityTask ``cost`` ×
``rate`` (its ``gain`` enters pink's QP only as gain·rate, so ``rate`` covers it), once as
pink is called by default and once at its strongest (high_accuracy preset, free_rotation).  Every
run is judged by the suite's own ``evaluate`` (re-measured from q): *admissible* = the suite's
success (solved: every step's subproblem within the preset's residual tolerance; meets the
task: tracking error within the instance's tolerance on the control grid, no limit exceeded
beyond the preset's tolerance, w no worse than pinv's).  Printed per instance and method: the best admissible
mean-w gain over pinv, the median step time of that run (median over ``--repeat`` re-runs),
its share of the pinv → nlp_path gap, and for ``qp_tube`` the step split and the same run on
qpsolvers:daqp (the like-for-like row with pink).

Usage: .venv/bin/python scripts/bench_redundancy_front.py [--instances a,b] [--repeat 3]
       [--csv FILE] [--small]   (``--small``: a coarse grid, for a quick look)
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import logging

import numpy as np

from bench.case import run_inline
from problems.redundancy.instance import INSTANCES

FAM = "redundancy"
# the scale-free parameters of every method (their Param texts): gains as shares of the joint
# speed limits, the horizon as a share of the path's duration, pink's cost per unit of w(q0)
# and its rate per step as a share of w(q0)
KW = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
TUBE_KW = (10.0, 30.0, 100.0)
TUBES = (0.5, 0.9, 0.95)
HORIZONS = (0.0, 0.04)
PINK_COST = (1e-5, 1e-4, 1e-3, 1e-2, 1e-1)
PINK_RATE = (0.1, 1.0, 10.0)
SMALL = {
    "kw": (0.5, 1.0, 2.0),
    "tube_kw": (30.0,),
    "tubes": (0.5, 0.9),
    "horizons": (0.0, 0.04),
    "pink_cost": (1e-4, 1e-3, 1e-2),
    "pink_rate": (0.1, 1.0),
}
COLS = (
    "instance", "method", "backend", "point", "success", "w_gain_vs_pinv_pct", "track_err_max",
    "pos_limit_violation", "vel_limit_violation", "step_time_median_s", "step_kin_median_s",
    "step_build_median_s", "step_qp_median_s", "message",
)  # fmt: skip


def _fmt_num(x: float) -> str:
    return f"{x:g}"


def sweep_points(small: bool) -> dict[str, list[tuple[str, str, dict]]]:
    """method label -> [(method spec, backend, instance overrides (+ "settings" preset))]."""
    kw = SMALL["kw"] if small else KW
    tkw = SMALL["tube_kw"] if small else TUBE_KW
    tubes = SMALL["tubes"] if small else TUBES
    hs = SMALL["horizons"] if small else HORIZONS
    pc = SMALL["pink_cost"] if small else PINK_COST
    pr = SMALL["pink_rate"] if small else PINK_RATE
    return {
        "gradient_projection": [
            (f"gradient_projection(gain={_fmt_num(k)})", "numpy", {}) for k in kw
        ],
        "qp": [(f"qp(gain={_fmt_num(k)})", "direct:daqp", {}) for k in kw],
        "qp_tube": [
            (
                f"qp_tube(gain={_fmt_num(k)},tube={_fmt_num(t)},horizon={_fmt_num(h)})",
                "direct:daqp",
                {},
            )
            for k in tkw
            for t in tubes
            for h in hs
        ],
        "pink": [
            (f"pink(cost={_fmt_num(c)},rate={_fmt_num(r)})", "qpsolvers:daqp", {})
            for c in pc
            for r in pr
        ],
        # daqp's default primal tolerance (1e-6) applies to pink's variable Δq = q̇ Δt: at
        # Δt = 1 ms that is 1e-3 rad/s of speed-limit overshoot; the 1e-9 preset removes it.
        # free_rotation: on position tasks the FrameTask target takes the tool's rotation
        # (pink's SE(3)-log error is then the plain position error); no effect on pose tasks
        "pink·strongest": [
            (
                f"pink(cost={_fmt_num(c)},rate={_fmt_num(r)},free_rotation=true)",
                "qpsolvers:daqp",
                {"settings": "high_accuracy"},
            )
            for c in pc
            for r in pr
        ],
    }


def _run(inst: str, spec: str, backend: str, over: dict, repeat: int = 0) -> dict:
    """One run: ``over`` holds instance overrides and, under ``"settings"``, the preset."""
    over = dict(over)
    settings = over.pop("settings", "default")
    return run_inline(
        FAM, inst, spec, backend=backend, settings=settings, overrides=over, repeat=repeat
    ).row


def _label(spec: str, over: dict) -> str:
    if over.get("settings"):
        spec += f" [{over['settings']}]"
    over = {k: v for k, v in over.items() if k != "settings"}
    if over:
        return spec + "(" + ",".join(f"{k}={_fmt_num(v)}" for k, v in over.items()) + ")"
    return spec


def _median_step(inst, spec, backend, over, repeat) -> tuple[float, dict]:
    rows = [_run(inst, spec, backend, over, k) for k in range(max(repeat, 1))]
    med = {
        c: float(np.median([r[c] for r in rows]))
        for c in ("step_time_median_s", "step_kin_median_s", "step_build_median_s",
                  "step_qp_median_s")
    }  # fmt: skip
    return med["step_time_median_s"], med


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", default=",".join(INSTANCES))
    ap.add_argument("--repeat", type=int, default=3, help="re-runs of each best point (timing)")
    ap.add_argument("--csv", default="", help="write every sweep point to this CSV file")
    ap.add_argument("--small", action="store_true", help="coarse grid (quick look)")
    a = ap.parse_args()
    logging.getLogger().setLevel(logging.ERROR)  # pink warns on every step it starts past a limit
    names = [s for s in a.instances.split(",") if s]
    bad = [s for s in names if s not in INSTANCES]
    if bad:
        print(f"unknown instance(s) {', '.join(bad)}; accepted: {', '.join(INSTANCES)}")
        sys.exit(2)
    points = sweep_points(a.small)
    out_rows: list[dict] = []
    summary: list[str] = []
    t_start = time.time()
    for inst in names:
        base = _run(inst, "pinv", "numpy", {})
        nlp = _run(inst, "nlp_path", "casadi:ipopt", {})
        nlp_gain = nlp["w_gain_vs_pinv_pct"] if nlp["success"] else float("nan")
        print(
            f"\n## {inst}  (pinv w_mean {base['w_mean']:.5f}; nlp_path "
            f"{'admissible' if nlp['success'] else 'NOT admissible: ' + nlp['message'][:80]}"
            f" {nlp['w_gain_vs_pinv_pct']:+.2f} %, solve {nlp['solve_time_s']:.2f} s, "
            f"setup {nlp['setup_time_s']:.2f} s)"
        )
        for r in (base, nlp):
            out_rows.append({**r, "point": r["method"]})
        best: dict[str, tuple] = {}
        n_ok: dict[str, int] = {}
        for label, pts in points.items():
            n_ok[label] = 0
            for spec, backend, over in pts:
                r = _run(inst, spec, backend, over)
                out_rows.append({**r, "point": _label(spec, over)})
                n_ok[label] += bool(r["success"])
                if r["success"] and (
                    label not in best
                    or r["w_gain_vs_pinv_pct"] > best[label][0]["w_gain_vs_pinv_pct"]
                ):
                    best[label] = (r, spec, backend, over)
        print(
            "| method | best admissible point | backend | w gain % | gap share % | step µs "
            "(median of re-runs) | track err max | pos viol | vel viol | admissible / runs |"
        )
        print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
        pink_step = None
        for label, pts in points.items():
            if label not in best:
                print(f"| {label} | none admissible | | | | | | | | 0 / {len(pts)} |")
                continue
            r, spec, backend, over = best[label]
            step, split = _median_step(inst, spec, backend, over, a.repeat)
            if label.startswith("pink") and (pink_step is None or step < pink_step):
                pink_step = step
            share = (
                100.0 * r["w_gain_vs_pinv_pct"] / nlp_gain if not math.isnan(nlp_gain) else math.nan
            )
            print(
                f"| {label} | {_label(spec, over)} | {backend} | {r['w_gain_vs_pinv_pct']:+.2f} | "
                f"{share:.1f} | {step * 1e6:.1f} | {r['track_err_max']:.2e} | "
                f"{r['pos_limit_violation']:.1e} | {r['vel_limit_violation']:.1e} | "
                f"{n_ok[label]} / {len(pts)} |"
            )
            best[label] = (r, spec, backend, over, step, split)
        print(
            f"| nlp_path | knots/checks/tube defaults | casadi:ipopt | {nlp['w_gain_vs_pinv_pct']:+.2f} | "
            f"100 | (whole path: {nlp['solve_time_s']:.2f} s) | {nlp['track_err_max']:.2e} | "
            f"{nlp['pos_limit_violation']:.1e} | {nlp['vel_limit_violation']:.1e} | "
            f"{int(bool(nlp['success']))} / 1 |"
        )
        if "qp_tube" in best:
            r, spec, backend, over, step, split = best["qp_tube"]
            same, _ = _median_step(inst, spec, "qpsolvers:daqp", over, a.repeat)
            print(
                f"\nqp_tube best: step {step * 1e6:.2f} µs = kinematics "
                f"{split['step_kin_median_s'] * 1e6:.2f} + QP build "
                f"{split['step_build_median_s'] * 1e6:.2f} + QP solve "
                f"{split['step_qp_median_s'] * 1e6:.2f} µs (+ loop, integration); the same "
                f"point on qpsolvers:daqp {same * 1e6:.1f} µs"
            )
            if pink_step:
                print(
                    f"qp_tube / pink step time: {step / pink_step:.3f} (direct:daqp), "
                    f"{same / pink_step:.3f} (qpsolvers:daqp, like for like)"
                )
        cells = []
        for label in ("gradient_projection", "qp", "qp_tube", "pink", "pink·strongest"):
            if label in best and len(best[label]) == 6:
                r, *_, step, _ = best[label]
                cells.append(f"{r['w_gain_vs_pinv_pct']:+.2f} @ {step * 1e6:.1f} µs")
            else:
                cells.append("none admissible")
        summary.append(
            f"| {inst} | "
            + " | ".join(cells)
            + f" | {nlp['w_gain_vs_pinv_pct']:+.2f}{'' if nlp['success'] else ' (not admissible)'} |"
        )
    print("\n## Summary: best admissible w gain over pinv % @ median step time")
    print(
        "| instance | gradient_projection | qp · direct:daqp | qp_tube · direct:daqp | "
        "pink · qpsolvers:daqp (warm) | pink, high_accuracy + free_rotation | nlp_path |"
    )
    print("|---|---|---|---|---|---|---|")
    print("\n".join(summary))
    print(f"\n({len(out_rows)} runs in {time.time() - t_start:.0f} s)")
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=COLS, extrasaction="ignore")
            wr.writeheader()
            wr.writerows(out_rows)


if __name__ == "__main__":
    main()
