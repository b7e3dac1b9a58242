"""Synthetic run folders for the regression gate's tests: run.json and family CSVs whose
timings the test writes (planted effects of known size on simulated noise), so no test of the
gate depends on how busy the machine is.

:func:`simulate` draws a run pair's log times: per case a time scale, a run drift, effects of
every group the case is in (backend, method, family, backend × family, instance) and case
noise, the sizes measured between two runs of unchanged code on a shared machine (issue 26:
σ 0.18 per case, drift × 1.35, group drifts within ±10 %). :func:`write_run` writes one run
folder from {case key: [solve times of its repeats]}.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from bench.registry import COMMON_COLUMNS

SIGMA = 0.18  # σ of a case's log ratio between two runs of unchanged code (measured)
DRIFT = math.log(1.35)  # the run drift measured between two such runs
GROUP_DRIFT = 0.10  # group drifts within ±10 % (uniform in log over ±log 1.1)
FACTORS = ("family", "backend", "method", "backend × family", "instance")


def synthesis_like_keys(
    families: int = 1, instances: int = 21, backends: int = 27, numpy_methods: int = 4
) -> list[tuple]:
    """Case keys shaped like the nightly's synthesis sweep: per family ``instances``
    instances; ``qp_ls`` on every one of ``backends`` QP backends and ``numpy_methods``
    closed forms on ``numpy``."""
    keys = []
    for f in range(families):
        fam = "synthesis" if f == 0 else f"family{f}"
        for i in range(instances):
            for b in range(backends):
                keys.append((fam, f"inst{i}", "qp_ls", f"qp:b{b:02d}", "default"))
            for m in range(numpy_methods):
                keys.append((fam, f"inst{i}", f"closed{m}", "numpy", "default"))
    return keys


def group_levels(k: tuple) -> list[tuple]:
    fam, inst, meth, be, _ = k
    return [
        ("family", fam),
        ("backend", be),
        ("method", fam, meth.split("(")[0]),
        ("backend × family", be, fam),
        ("instance", fam, inst),
    ]


def simulate(
    keys: list[tuple],
    rng: np.random.Generator,
    sigma: float = SIGMA,
    drift: float = DRIFT,
    group_drift: float = GROUP_DRIFT,
    plant: dict | None = None,
    df: float = math.inf,
    drift_factors: tuple = ("backend", "instance"),
) -> tuple[dict, dict]:
    """(log times of the base run, of the new run) {key: y}: the base at a random time scale
    (1 µs to 1 s), the new = base + drift + a drift per group of ``drift_factors`` uniform in
    ±log(1 + group_drift) + case noise N(0, σ²) (Student-t with ``df`` scaled to σ when
    finite) + log of ``plant`` {key: factor}. The drifting factors cross (a backend's cases
    span every instance), so every group the gate fits moves by ±10 % at most as a whole, as
    measured; a case, in a backend and an instance, by up to ±20 %."""
    plant = plant or {}
    lvl: dict = {}
    g = math.log(1.0 + group_drift)
    base, new = {}, {}
    for k in keys:
        y0 = math.log(10 ** rng.uniform(-6, 0))
        e = rng.standard_t(df) * math.sqrt((df - 2) / df) if math.isfinite(df) else rng.normal()
        u = 0.0
        for lev in group_levels(k):
            if lev[0] not in drift_factors:
                continue
            if lev not in lvl:
                lvl[lev] = rng.uniform(-g, g)
            u += lvl[lev]
        base[k] = y0
        new[k] = y0 + drift + u + sigma * e + math.log(plant.get(k, 1.0))
    return base, new


def write_run(
    folder: Path,
    times: dict,
    run_id: str | None = None,
    status: dict | None = None,
    meta: dict | None = None,
    metrics: dict | None = None,
    values: dict | None = None,
    columns: dict | None = None,
) -> Path:
    """A run folder: run.json and one CSV per family, ``times`` {key: [solve_time_s of each
    repeat]} (wall = thread = process CPU time, the figure a busy single-threaded solve
    gives), ``status`` {key: status of every repeat}, ``metrics`` {family: [run.json metric
    records]} (their columns after the common ones), ``values`` {key: {column: value}} (every
    repeat; common columns too, e.g. ``solved``), ``columns`` {key: {column: [value per
    repeat]}}."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    run_id = run_id or folder.name
    fams = sorted({k[0] for k in times})
    m = {
        "run_id": run_id,
        "date": "2026-01-01T00:00:00",
        "commit": "0" * 40,
        "status": "complete",
        "suite": "synthetic",
        "families": {
            f: {"doc": "", "metrics": list((metrics or {}).get(f, [])), "methods": [],
                "peers": [], "tables": {}, "report": "", "instances": {}}
            for f in fams
        },
    }  # fmt: skip
    m.update(meta or {})
    (folder / "run.json").write_text(json.dumps(m))
    for f in fams:
        with (folder / f"{f}.csv").open("w", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            mcols = [d["name"] for d in (metrics or {}).get(f, [])]
            w.writerow([*COMMON_COLUMNS, *mcols])
            for k, ts in sorted(times.items()):
                if k[0] != f:
                    continue
                st = (status or {}).get(k, "ok")
                for rep, t in enumerate(ts):
                    ok = st == "ok"
                    row = {
                        "run_id": run_id, "family": k[0], "instance": k[1], "method": k[2],
                        "backend": k[3], "settings": k[4], "repeat": rep, "status": st,
                        "success": ok, "solved": ok, "meets_task": ok, "solver_status": "",
                        "wall_time_s": t * 2 + 1e-3, "setup_time_s": 1e-4,
                        "solve_time_s": t if ok else "", "iterations": 3, "objective": 0.0,
                        "message": "" if ok else "planted", "batch": 1,
                        "solve_cpu_s": t if ok else "", "peak_rss_mb": 1.0,
                        "solve_proc_cpu_s": t if ok else "", "worker": 1000 + rep,
                    }  # fmt: skip
                    row.update({c: "" for c in mcols})
                    row.update((values or {}).get(k, {}))
                    row.update({c: v[rep] for c, v in (columns or {}).get(k, {}).items()})
                    w.writerow([row[c] for c in (*COMMON_COLUMNS, *mcols)])
    return folder


def repeats(y: float, rng: np.random.Generator, n: int = 5, spread: float = 0.03) -> list:
    """``n`` repeat times whose median is exp(y) exactly (the middle one) and whose log
    scatter is ``spread``."""
    e = rng.normal(0.0, spread, n)
    return [float(t) for t in np.exp(y + e - np.median(e))]


def run_pair(tmp: Path, base: dict, new: dict, rng: np.random.Generator, n: int = 5):
    """Two run folders ``tmp/base`` and ``tmp/new`` from log times {key: y}."""
    b = write_run(tmp / "base", {k: repeats(y, rng, n) for k, y in base.items()})
    w = write_run(tmp / "new", {k: repeats(y, rng, n) for k, y in new.items()})
    return b, w
