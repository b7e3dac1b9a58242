"""The size of a run as the README's "How long and how big" states it (issue 28 §5, §7).

    .venv/bin/python scripts/bench_quick_size.py [--out DIR] [-- RUN ARGS...]

runs ``trajbench run --executor serial`` (the quick suite unless RUN ARGS say otherwise) in a
fresh folder and prints its runs, the CPU time of the whole command (user + sys of the child
processes: what the runs cost, close to the wall time on a quiet machine), its wall time, the
sum of the runs' ``wall_time_s`` ("seconds of jobs") and the folder's size on disk. A smoke
nightly: ``-- nightly --family ik_tracking --repeat 1 --no-rerun`` (the first word after
``--`` replaces ``run``)."""

from __future__ import annotations

import argparse
import csv
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", help="parent folder of the run (default: a temporary one)")
    ap.add_argument("rest", nargs="*", help="after --: the trajbench command and its options")
    a = ap.parse_args()
    out = Path(a.out or tempfile.mkdtemp(prefix="trajbench-size-"))
    cmd = a.rest or ["run"]
    argv = [sys.executable, "-m", "bench", *cmd, "--executor", "serial", "--out", str(out)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(argv, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if p.returncode not in (0, 1):
        print(p.stderr[-2000:], file=sys.stderr)
        return p.returncode
    runs, jobs = 0, 0.0
    for f in out.rglob("*.csv"):
        if f.parent.name == "report" or f.name.endswith("_detail.csv"):
            continue
        with f.open(newline="") as fh:
            for r in csv.DictReader(fh):
                if "wall_time_s" in r:
                    runs += 1
                    try:
                        jobs += float(r["wall_time_s"])
                    except ValueError:
                        pass
    disk = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    load = os.getloadavg()[0]
    print(
        f"{' '.join(cmd)}: {runs} runs; CPU {cpu:.1f} s, wall {wall:.1f} s (load average "
        f"{load:.1f}), {jobs:.1f} s of jobs (sum of wall_time_s); {disk / 2**20:.2f} MiB in {out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
