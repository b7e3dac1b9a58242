"""The Dask executor: a local cluster and an external scheduler give serial's deterministic columns;
fault backends still become statuses; run.json records the scheduler and the worker count."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import DET, FAULT_STATUS, KEYR, bench_popen, fault_selection
from tests.helpers import ENV as ENV_TEST

pytest.importorskip("distributed")

ENV = {**ENV_TEST, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
SEL = [*fault_selection("box,equality"), "--no-rerun"]
EXPECTED = FAULT_STATUS


def bench(*args):
    return bench_popen(*args, env=ENV)


def read(d: Path) -> pd.DataFrame:
    df = pd.read_csv(d / "testqp.csv", dtype=str, keep_default_na=False)
    return df[DET].sort_values(KEYR).reset_index(drop=True)


def _start_cluster(tmp: Path):
    """A scheduler on loopback and two single-threaded workers: (address, [procs]). Only a
    missing ``dask`` command line skips (an installation without the extra); a scheduler or
    workers that do not start fail the test, with their log (a start-up regression is a
    failure, never a skip)."""
    exe = Path(sys.executable).with_name("dask")
    if not exe.exists():
        pytest.skip("the 'dask' command line is not installed")
    log = (tmp / "scheduler.log").open("w+")
    sched = subprocess.Popen(
        [str(exe), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=ENV,
        cwd=tmp,
    )
    addr = None
    t0 = time.monotonic()
    while time.monotonic() - t0 < 30 and sched.poll() is None:
        m = re.search(r"tcp://127\.0\.0\.1:\d+", (tmp / "scheduler.log").read_text())
        if m:
            addr = m.group(0)
            break
        time.sleep(0.2)
    if addr is None:
        sched.kill()
        pytest.fail(
            "could not start a Dask scheduler on loopback: "
            + (tmp / "scheduler.log").read_text()[-600:]
        )
    wlog = (tmp / "worker.log").open("w")
    worker = subprocess.Popen(
        [str(exe), "worker", addr, "--nthreads", "1", "--nworkers", "2", "--no-dashboard"],
        stdout=wlog,
        stderr=subprocess.STDOUT,
        env=ENV,
        cwd=tmp,
    )
    # both workers registered before the run starts (run.json counts the workers it found)
    from distributed import Client

    try:
        with Client(addr, timeout="20s") as c:
            c.wait_for_workers(2, timeout=60)
    except (OSError, TimeoutError) as e:
        worker.kill()
        sched.kill()
        pytest.fail(
            f"the Dask workers did not register on loopback: {e}; "
            + (tmp / "worker.log").read_text()[-600:]
        )
    return addr, [worker, sched]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("dask")
    addr, procs = _start_cluster(out)
    try:
        p = {
            "serial": bench(
                "run", *SEL, "--executor", "serial", "--out", str(out), "--run-id", "serial"
            ),
            "local": bench(
                "run",
                *SEL,
                "--executor",
                "dask",
                "--workers",
                "2",
                "--out",
                str(out),
                "--run-id",
                "local",
            ),
            "remote": bench(
                "run",
                *SEL,
                "--executor",
                "dask",
                "--scheduler",
                addr,
                "--out",
                str(out),
                "--run-id",
                "remote",
            ),
        }
        res = {k: (v.communicate(timeout=120), v.returncode) for k, v in p.items()}
    finally:
        for pr in procs:
            pr.terminate()
        for pr in procs:
            try:
                pr.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pr.kill()
    return out, res, addr


@pytest.mark.parametrize("which", ["local", "remote"])
def test_dask_equals_serial(runs, which):
    out, res, addr = runs
    for k in ("serial", which):
        (_, e), code = res[k]
        assert code == 0, e[-2000:]
    a, b = read(out / "serial"), read(out / which)
    assert len(a) == 12 and not b.duplicated(KEYR).any()
    pd.testing.assert_frame_equal(a, b)
    assert dict(zip(b["backend"], b["status"])) == EXPECTED
    meta = json.loads((out / which / "run.json").read_text())
    assert meta["executor"] == "dask" and meta["workers"] == 2 and meta["status"] == "complete"
    if which == "remote":
        assert meta["scheduler"] == addr
    else:
        assert meta["scheduler"].startswith("local cluster tcp://127.0.0.1:")
