"""Check the solve()-called-several-times contract (docs/architecture.md, "The life of one
case"): every case of a suite is executed twice in this process, once as a single call and
once as a batch of k back-to-back calls on one prepare (the last output evaluated), and the
deterministic columns of the two rows must be equal. Prints each case that differs.

    .venv/bin/python scripts/check_reentrant.py --suite quick [--family F] [--k 3]

Exit 1 when a case differs (a method or backend keeps state between calls), 0 otherwise.
A method marked ``Method.single_shot``, or a case on a backend whose state cannot be reset,
is timed as single calls by the harness and reported here as "single".
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.case import execute
from bench.registry import get_family
from bench.suites import Filters, expand, load_suite

#: columns that are measurements of time or memory, not of the answer
TIMING = {"run_id", "wall_time_s", "setup_time_s", "solve_time_s", "solve_cpu_s", "batch"}


def deterministic(row: dict) -> dict:
    return {
        k: v
        for k, v in row.items()
        if k not in TIMING
        and k != "peak_rss_mb"
        and k != "traceback"
        and "time" not in k
        and not k.endswith(("_us", "_ms"))
    }


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (
            (math.isnan(a) and math.isnan(b)) or a == b or abs(a - b) <= 1e-9 * max(abs(a), abs(b))
        )
    return a == b


def _flat(values: list[str] | None) -> list[str] | None:
    return [v.strip() for s in values for v in s.split(",") if v.strip()] if values else None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--suite", default="quick")
    p.add_argument("--family", action="append")
    p.add_argument("--method", action="append")
    p.add_argument("--backend", action="append")
    p.add_argument("--k", type=int, default=3, help="calls in the batch (default 3)")
    a = p.parse_args(argv)
    jobs = expand(
        load_suite(a.suite),
        Filters(family=_flat(a.family), method=_flat(a.method), backend=_flat(a.backend), repeat=1),
    )
    bad = 0
    for spec in jobs:
        one = execute(replace(spec, batch=1, series=False)).row
        many = execute(replace(spec, batch=a.k, series=False)).row
        label = " ".join(str(x) for x in spec.key)
        if many.get("batch") == 1 and one.get("status") != "skipped":
            print(f"single   {label}")
        for r in (one, many):
            if r.get("status") in ("error", "crash"):
                print(f"ERROR    {label}: {r.get('message')}")
        d1, dk = deterministic(one), deterministic(many)
        diff = [c for c in d1 if not same(d1[c], dk.get(c))]
        if diff:
            bad += 1
            shown = ", ".join(f"{c}: {d1[c]!r} vs {dk.get(c)!r}" for c in diff[:4])
            print(f"DIFFERS  {label}: {shown}")
    fams = sorted({j.family for j in jobs})
    print(
        f"{len(jobs)} cases of {', '.join(fams)}: {bad} differ between 1 call and "
        f"{a.k} calls on one prepare"
    )
    for f in fams:
        get_family(f)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
