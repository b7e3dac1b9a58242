"""What ``run.json`` records: commit, machine, versions, threads, executor, suite, command line.

The machine's *fingerprint* (:func:`fingerprint`) is what makes two runs' timings comparable:
CPU model and count, memory, kernel, Python and the BLAS numpy uses, beside the host name
(generic on VMs and containers). The nightly chooses its baseline by it (bench/gate/history.py).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata as im
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

from .worker import THREAD_VARS

VERSIONED = (
    "numpy",
    "scipy",
    "pandas",
    "matplotlib",
    "casadi",
    "toppra",
    "rerun-sdk",
    "qpsolvers",
    "pin",
    "example-robot-data",
    "osqp",
    "proxsuite",
    "daqp",
    "quadprog",
    "piqp",
    "clarabel",
    "highspy",
    "scs",
    "ecos",
    "cvxopt",
    "qpalm",
    "pin-pink",
    "roboticstoolbox-python",
    "dask",
    "distributed",
    "trajbench",
)
ROOT = Path(__file__).resolve().parent.parent


def _git(*args: str) -> str:
    try:
        out = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else ""
    except (OSError, subprocess.TimeoutExpired):
        return ""


def versions() -> dict[str, str]:
    out = {}
    for name in VERSIONED:
        try:
            out[name] = im.version(name)
        except im.PackageNotFoundError:
            out[name] = ""
    return out


def machine() -> dict:
    cpu = platform.processor()
    ids: dict[str, str] = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            k, _, v = line.partition(":")
            k = k.strip()
            if k == "model name":
                cpu = v.strip()
            elif k in ("cpu family", "model", "stepping", "cache size") and k not in ids:
                ids[k] = v.strip()
            elif not k and ids:  # the first processor's block is enough
                break
    except OSError:
        pass
    ram = 0
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                ram = int(line.split()[1]) * 1024
    except OSError:
        pass
    m = {
        "cpu": cpu,
        # generic model names on VMs ("Intel Xeon Processor"): family/model/stepping/cache too
        "cpu_id": ", ".join(f"{k} {v}" for k, v in ids.items()),
        "cores": os.cpu_count(),
        "ram_bytes": ram,
        "os": platform.platform(),
        "kernel": platform.release(),
        "hostname": platform.node(),
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
        "blas": blas(),
    }
    m["fingerprint"] = fingerprint(m)
    return m


#: the machine fields that decide whether two runs' timings are comparable
FINGERPRINT_FIELDS = (
    "hostname",
    "cpu",
    "cpu_id",
    "cores",
    "ram_bytes",
    "kernel",
    "python",
    "blas",
)


def fingerprint(m: dict) -> str:
    """A short hash of the :data:`FINGERPRINT_FIELDS` of a run.json ``machine`` record
    ("" for a record made before they were all recorded)."""
    if not m or any(f not in m for f in FINGERPRINT_FIELDS):
        return ""
    text = json.dumps([m.get(f) for f in FINGERPRINT_FIELDS], default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def blas() -> str:
    """The BLAS numpy is built with, e.g. ``scipy-openblas 0.3.31 (Haswell)`` ("" if unknown)."""
    try:
        import numpy as np

        info = (np.show_config(mode="dicts") or {}).get("Build Dependencies", {}).get("blas", {})
    except Exception:  # noqa: BLE001 - an old numpy without mode="dicts"
        return ""
    name, ver = str(info.get("name", "")), str(info.get("version", ""))
    conf = str(info.get("openblas configuration", "")).split()
    arch = next((w for w in conf if w.istitle() and w.isalpha() and w not in ("OpenBLAS",)), "")
    return f"{name} {ver}".strip() + (f" ({arch})" if arch else "")


def same_machine(a: dict, b: dict) -> bool:
    """Same fingerprint; when either record was made before fingerprints, the same host and CPU
    model."""
    if not a or not b:
        return False
    fa, fb = a.get("fingerprint"), b.get("fingerprint")
    if fa and fb:
        return fa == fb
    return a.get("hostname") == b.get("hostname") and a.get("cpu") == b.get("cpu")


def describe_machine(m: dict) -> str:
    """One line for reports: CPU × cores, memory, kernel, Python, BLAS, host."""
    gib = (m.get("ram_bytes") or 0) / 2**30
    return (
        f"{m.get('cpu', '?')} ({m.get('cpu_id') or '?'}) × {m.get('cores', '?')}, "
        f"{gib:.0f} GiB, kernel "
        f"{m.get('kernel', '?')}, Python {m.get('python', '?')}, BLAS {m.get('blas') or '?'}, "
        f"host {m.get('hostname', '?')} (fingerprint {m.get('fingerprint') or 'none'})"
    )


def run_metadata(
    run_id: str, suite: str, argv: list[str], executor: str, workers: int, scheduler: str = ""
) -> dict:
    commit = _git("rev-parse", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    return {
        "run_id": run_id,
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "commit": commit,
        "dirty": dirty,
        "machine": machine(),
        "versions": versions(),
        "threads": {v: "1" for v in THREAD_VARS} | {"note": "set in every worker process"},
        "executor": executor,
        "workers": workers,
        "scheduler": scheduler,
        "seed": "per instance (instance parameter 'seed' where the family has one)",
        "suite": suite,
        "command": " ".join(["trajbench", *argv]),
    }
