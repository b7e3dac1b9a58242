"""The runner end to end (issue 3): fault statuses, SIGKILL + --resume, CSV/run.json/.rrd, output errors.

Everything runs ``python -m bench`` in subprocesses with TRAJBENCH_TEST_BACKENDS=1 (the testqp
family and the fault backends). The slow runs start together in one module fixture. The time
limit is :data:`tests.helpers.HANG_S` (5 s): only ``test:hang`` reaches it, never a real
backend's case on a loaded machine (a limit of 0.6 s did not hold that promise).
"""

from __future__ import annotations

import json
import random
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import DET, ENV, FAULT_STATUS, HANG_S, KEYR, bench_popen, fault_selection

# the reference run and the run killed and resumed: 2 instances × 3 backends × 2 repeats
REF = [
    "--family",
    "testqp",
    "--instance",
    "box,equality",
    "--backend",
    "direct:daqp,qpsolvers:quadprog,test:hang",
    "--repeat",
    "2",
    "--timeout",
    HANG_S,
    "--executor",
    "serial",
]
FAULT = [*fault_selection("box"), "--no-rerun"]
EXPECTED = FAULT_STATUS


def bench(*args, **kw) -> subprocess.Popen:
    return bench_popen(*args, **kw)


def finish(p: subprocess.Popen, timeout=120):
    out, err = p.communicate(timeout=timeout)
    return p.returncode, out, err


def read(run_dir: Path) -> pd.DataFrame:
    return pd.read_csv(run_dir / "testqp.csv", dtype=str, keep_default_na=False)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    procs = {
        "ref": bench("run", *REF, "--out", str(out), "--run-id", "ref"),
        "killed": bench("run", *REF, "--out", str(out), "--run-id", "killed", "--no-rerun"),
        "serial": bench(
            "run", *FAULT, "--executor", "serial", "--out", str(out), "--run-id", "serial"
        ),
        "process": bench(
            "run",
            *FAULT,
            "--executor",
            "process",
            "--workers",
            "2",
            "--out",
            str(out),
            "--run-id",
            "process",
        ),
    }
    # SIGKILL the 'killed' run at a random moment after its first row landed
    csv = out / "killed" / "testqp.csv"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60 and procs["killed"].poll() is None:
        if csv.exists() and len(csv.read_text().splitlines()) >= 2:
            break
        time.sleep(0.02)
    delay = random.uniform(0.0, 3.0)
    time.sleep(delay)
    procs["killed"].send_signal(signal.SIGKILL)
    procs["killed"].communicate()
    # the kill cut the run short unless the run had already recorded itself complete (a
    # process still alive at the kill may have finished its work and be exiting)
    status = json.loads((out / "killed" / "run.json").read_text()).get("status")
    killed_early = status != "complete"
    rows_at_kill = len(csv.read_text().splitlines()) - 1 if csv.exists() else 0
    res = {k: finish(p) for k, p in procs.items() if k != "killed"}
    resumed = finish(
        bench(
            "run",
            "--resume",
            "--out",
            str(out),
            "--run-id",
            "killed",
            "--no-rerun",
            "--executor",
            "serial",
        )
    )
    return {
        "out": out,
        "res": res,
        "resumed": resumed,
        "killed_early": killed_early,
        "rows_at_kill": rows_at_kill,
        "delay": delay,
    }


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_fault_backends(runs, executor):
    code, _, err = runs["res"][executor]
    assert code == 0, err
    df = read(runs["out"] / executor)
    assert len(df) == len(EXPECTED)
    assert dict(zip(df["backend"], df["status"])) == EXPECTED
    assert df.set_index("backend").loc["test:raise", "message"].startswith("RuntimeError")
    assert "SIGABRT" in df.set_index("backend").loc["test:abort", "message"]
    assert f"no result after {HANG_S} s" in df.set_index("backend").loc["test:hang", "message"]
    # the clean rows equal the uninterrupted reference run's, column by column
    ref = read(runs["out"] / "ref")
    ref = ref[
        (ref["instance"] == "box")
        & (ref["repeat"] == "0")
        & ref["backend"].isin(["direct:daqp", "qpsolvers:quadprog"])
    ]
    ok = df[df["backend"].isin(["direct:daqp", "qpsolvers:quadprog"])]
    pd.testing.assert_frame_equal(
        ok[DET].sort_values("backend").reset_index(drop=True),
        ref[DET].sort_values("backend").reset_index(drop=True),
    )
    assert (ok["success"] == "True").all()


def test_killed_then_resumed(runs):
    code, _, err = runs["resumed"]
    if runs["killed_early"]:
        assert code == 0, err
    else:  # the run ended before the kill landed: a resume has nothing to do and says so
        assert code == 2 and "is complete; nothing to resume" in err, err
    ref = read(runs["out"] / "ref")
    got = read(runs["out"] / "killed")
    assert len(ref) == 12
    assert not got.duplicated(KEYR).any(), "a case × repeat appears twice"
    assert len(got) == len(ref), (
        f"killed after {runs['delay']:.2f} s with {runs['rows_at_kill']} rows"
    )
    a = ref[DET].sort_values(KEYR).reset_index(drop=True)
    b = got[DET].sort_values(KEYR).reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)
    for line in (runs["out"] / "killed" / "testqp.csv").read_text().splitlines():
        assert len(line.split(",")) >= len(ref.columns) - 1  # no torn row
    print(
        f"killed after {runs['delay']:.2f} s (rows then: {runs['rows_at_kill']}, "
        f"still running: {runs['killed_early']})"
    )


def test_csv_columns_runjson_and_rrd(runs):
    from bench.registry import COMMON_COLUMNS

    d = runs["out"] / "ref"
    header = (d / "testqp.csv").read_text().splitlines()[0].split(",")
    assert header == list(COMMON_COLUMNS) + [
        "x_error",
        "primal_residual",
        "dual_residual",
        "solver_time_s",
        "call_time_s",
    ]
    meta = json.loads((d / "run.json").read_text())
    for k in (
        "run_id",
        "date",
        "commit",
        "dirty",
        "machine",
        "versions",
        "threads",
        "executor",
        "workers",
        "scheduler",
        "seed",
        "suite",
        "command",
        "status",
        "cases",
        "jobs",
    ):
        assert k in meta, k
    assert meta["status"] == "complete" and meta["executor"] == "serial" and meta["workers"] == 1
    assert meta["jobs"] == 12 and meta["cases"] == 6
    for k in ("cpu", "cores", "ram_bytes", "os", "hostname", "python"):
        assert k in meta["machine"]
    assert meta["versions"]["numpy"] and meta["threads"]["OMP_NUM_THREADS"] == "1"
    assert meta["command"].startswith("trajbench run --family testqp")
    assert meta["recordings"] == ["testqp.rrd"]
    from bench.rerun_log import entity_root, recording_entities

    ents = recording_entities(d / "testqp.rrd")
    # two backends solving the same QP return the same x: the second is logged as a line
    # naming the first, not a second copy (run.json says so)
    assert meta["recordings_cut"]["testqp.rrd"]["same_as_another"] == 2
    for inst, n in (("box", 4), ("equality", 5)):
        for i, be in enumerate(("direct:daqp", "qpsolvers:quadprog")):
            root = entity_root(
                {
                    "family": "testqp",
                    "instance": inst,
                    "method": "qp",
                    "backend": be,
                    "settings": "default",
                }
            )
            assert root.startswith(f"/{inst}/qp/")
            # ts/x of length n over t of length n: one scalar series (the first backend's)
            assert (f"{root}/x" if i == 0 else f"{root}/same_as") in ents, (root, sorted(ents))
            assert (f"{root}/x" in ents) == (i == 0)
    hang = entity_root(
        {
            "family": "testqp",
            "instance": "box",
            "method": "qp",
            "backend": "test:hang",
            "settings": "default",
        }
    )
    assert not any(e.startswith(hang) for e in ents)  # a timed-out case logs nothing


def _assert_one_error_line(err: str, *words):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err, err
    errs = [ln for ln in lines if ln.startswith("trajbench: error:")]
    assert len(errs) == 1 and errs[0] == lines[-1], err
    for w in words:
        assert w in errs[0], (w, errs[0])


def _complete_rows(csv: Path):
    text = csv.read_text()
    assert text.endswith("\n")
    rows = pd.read_csv(csv, dtype=str, keep_default_na=False)
    assert rows.notna().all().all()
    assert all(
        r.count(",") == text.splitlines()[0].count(",") for r in text.splitlines() if '"' not in r
    )
    return rows


@pytest.mark.parametrize("where", ["file", "proc"])
def test_unwritable_output(tmp_path, where):
    if where == "file":
        f = tmp_path / "a-file"
        f.write_text("not a folder")
        out = f / "sub"
    else:
        out = Path("/proc/trajbench-out")
    code, _, err = finish(
        bench(
            "run",
            "--family",
            "testqp",
            "--backend",
            "direct:daqp",
            "--out",
            str(out),
            "--run-id",
            "x",
            "--executor",
            "serial",
        )
    )
    assert code == 2
    _assert_one_error_line(err, "cannot write", str(out))


def test_full_output_folder(tmp_path):
    def small_files():  # every file the run writes may hold at most 6000 bytes: "disk full"
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (6000, 6000))

    p = bench(
        "run",
        "--family",
        "testqp",
        "--backend",
        "direct:daqp",
        "--repeat",
        "20",
        "--executor",
        "serial",
        "--out",
        str(tmp_path),
        "--run-id",
        "full",
        "--no-rerun",
        preexec_fn=small_files,
    )
    code, _, err = finish(p)
    assert code == 2
    _assert_one_error_line(err, "cannot write", "File too large")
    csv = tmp_path / "full" / "testqp.csv"
    rows = _complete_rows(csv)
    assert 5 < len(rows) < 60 and csv.stat().st_size <= 6000


def test_workers_import_the_parents_code_not_a_bench_folder_in_the_current_directory(tmp_path):
    """A ``bench/`` folder where trajbench is run from (an old checkout, say) must not be what
    the worker processes import: they start with ``-P`` and the parent's package first."""
    fake = tmp_path / "bench"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('the wrong bench package')\n")
    (fake / "worker.py").write_text("raise SystemExit(3)\n")
    p = subprocess.run(
        [sys.executable, "-P", "-m", "bench", "run", "--family", "testqp", "--instance", "box",
         "--backend", "direct:daqp", "--executor", "process", "--workers", "1", "--no-rerun",
         "--out", str(tmp_path / "out"), "--run-id", "r"],
        cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    rows = pd.read_csv(tmp_path / "out" / "r" / "testqp.csv", dtype=str)
    assert set(rows["status"]) == {"ok"}, rows[["status", "message"]]


def test_a_cases_repeats_run_in_two_worker_processes(tmp_path):
    """Noise at the source: the rounds before the middle run in one worker process, the rest
    in a fresh one, and each row names its process (a serial run of two cases × 4 repeats
    with no fault that would replace a worker)."""
    code, _, err = finish(
        bench(
            "run", "--family", "testqp", "--instance", "box", "--backend",
            "direct:daqp,qpsolvers:quadprog", "--repeat", "4", "--executor", "serial",
            "--no-rerun", "--out", str(tmp_path), "--run-id", "g",
        )
    )  # fmt: skip
    assert code == 0, err
    df = read(tmp_path / "g")
    assert len(df) == 8 and (df["status"] == "ok").all() and (df["worker"].str.len() > 0).all()
    for _, g in df.groupby("backend"):
        by = dict(zip(g["repeat"].astype(int), g["worker"]))
        assert by[0] == by[1] != by[2] == by[3], by  # two processes, half the rounds each
    meta = json.loads((tmp_path / "g" / "run.json").read_text())
    assert meta["worker_processes"]["generations"] == 2


def test_workers_are_pinned_to_cores_of_their_own_on_three_cores_or_more():
    """With three usable cores or more the parent keeps the first and the workers share the
    others round-robin; with two, nothing is pinned; a worker started for a core runs on it."""
    import os

    from bench.runner import placement
    from bench.worker import WorkerProc

    assert placement(2, {0, 1}) == (None, [None, None])
    assert placement(3, {0, 1, 2, 3}) == (0, [1, 2, 3])
    assert placement(4, {2, 5, 7}) == (2, [5, 7, 5, 7])
    core = sorted(os.sched_getaffinity(0))[-1]
    wp = WorkerProc(core=core)
    try:
        assert os.sched_getaffinity(wp.proc.pid) == {core} and wp.core == core
    finally:
        wp.kill()
