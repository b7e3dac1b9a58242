"""A run folder that stays true (issue 19 §4): a resume keeps the original run.json and
appends itself to ``resumes``; a signal leaves ``"status": "interrupted"``; a resume with
another suite or with filters is refused; the job list is JSON, checked, and nothing in a
folder runs code when it is read or resumed; a changed instance definition is reported as
such; ``--scheduler tls://`` uses Dask's security configuration."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import ENV, bench_popen, bench_run

# testqp on a real backend and on one that hangs until the 2 s limit: slow enough to interrupt
SLOW = [
    "--family",
    "testqp",
    "--instance",
    "box,equality",
    "--backend",
    "direct:daqp,test:hang",
    "--repeat",
    "2",
    "--timeout",
    "2",
    "--executor",
    "serial",
    "--no-rerun",
]


def one_error_line(p, *words) -> str:
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in p.stderr, p.stderr
    assert lines[-1].startswith("trajbench: error:"), p.stderr
    assert sum(ln.startswith("trajbench: error:") for ln in lines) == 1, p.stderr
    for w in words:
        assert w in lines[-1], (w, lines[-1])
    return lines[-1]


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A run stopped by SIGTERM after its first rows landed (a pristine copy is kept)."""
    out = tmp_path_factory.mktemp("folder")
    p = bench_popen("run", *SLOW, "--out", str(out), "--run-id", "cut")
    csv = out / "cut" / "testqp.csv"
    t0 = time.monotonic()
    while time.monotonic() - t0 < 90 and p.poll() is None:
        if csv.exists() and len(csv.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    shutil.copytree(out / "cut", out / "pristine")
    return {"out": out, "code": p.returncode, "err": err}


def test_signal_records_interrupted(interrupted):
    assert interrupted["code"] == 130, interrupted["err"]
    assert "interrupted; complete the run with --resume" in interrupted["err"]
    meta = json.loads((interrupted["out"] / "cut" / "run.json").read_text())
    assert meta["status"] == "interrupted"
    assert meta["interrupted"]["signal"] == "SIGTERM" and meta["interrupted"]["jobs_done"] >= 1
    assert not (interrupted["out"] / "cut" / "jobs.pkl").exists()
    jobs = json.loads((interrupted["out"] / "cut" / "jobs.json").read_text())
    assert jobs["format"] == "trajbench-jobs" and len(jobs["cases"]) == 4


def test_resume_keeps_the_metadata_and_lists_the_resume(interrupted):
    out = interrupted["out"]
    before = json.loads((out / "cut" / "run.json").read_text())
    p = bench_run(
        "run",
        "--resume",
        "--out",
        str(out),
        "--run-id",
        "cut",
        "--executor",
        "process",
        "--workers",
        "1",
        "--no-rerun",
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    meta = json.loads((out / "cut" / "run.json").read_text())
    assert meta["status"] == "complete" and "interrupted" not in meta
    for k in ("date", "command", "executor", "workers", "suite", "commit", "families"):
        assert meta[k] == before[k], k  # the original run's, not the resume's
    assert meta["executor"] == "serial" and meta["command"].startswith("trajbench run --family")
    (res,) = meta["resumes"]
    assert res["command"].startswith("trajbench run --resume") and res["executor"] == "process"
    assert res["jobs_done_before"] == before["interrupted"]["jobs_done"]
    df = pd.read_csv(out / "cut" / "testqp.csv")
    assert len(df) == 8 and not df.duplicated(["instance", "backend", "repeat"]).any()
    # a complete run has nothing to resume
    again = bench_run("run", "--resume", "--out", str(out), "--run-id", "cut")
    one_error_line(again, "is complete")


def _copy(interrupted, name: str) -> Path:
    d = interrupted["out"] / name
    shutil.copytree(interrupted["out"] / "pristine", d)
    return d


def _resume(d: Path, *extra):
    return bench_run("run", "--resume", "--out", str(d.parent), "--run-id", d.name, *extra)


def test_resume_with_another_suite_or_a_filter_is_refused(interrupted):
    d = _copy(interrupted, "suite")
    one_error_line(_resume(d, "--suite", "nightly"), "suite 'all'", "not 'nightly'")
    one_error_line(_resume(d, "--family", "testqp"), "--family is not accepted")
    assert json.loads((d / "run.json").read_text())["status"] == "interrupted"  # untouched


@pytest.mark.parametrize(
    "tamper, words",
    [
        (lambda j: j["cases"][0].update(backend="direct:nope"), ["unknown backend"]),
        (lambda j: j["instances"]["testqp"]["box"].update(problem="cube"), ["parameter"]),
        (lambda j: j["cases"][1].update(repeats=[0, 0]), ["listed twice"]),
        (lambda j: j["cases"][0].update(extra="x"), ["exactly the keys"]),
        (lambda j: j.update(version=99), ["version 99"]),
    ],
)
def test_a_tampered_job_list_gives_one_clear_error(interrupted, tmp_path, tamper, words):
    d = _copy(interrupted, f"tampered-{tmp_path.name}")
    jobs = json.loads((d / "jobs.json").read_text())
    tamper(jobs)
    (d / "jobs.json").write_text(json.dumps(jobs))
    one_error_line(_resume(d), "is not a valid trajbench job list", *words)


def test_nothing_in_a_folder_runs_code_when_resumed(interrupted, tmp_path):
    """A folder from an older trajbench (jobs.pkl) whose pickle would run code: refused, and
    the code never runs; garbage in jobs.json: refused."""
    d = _copy(interrupted, "pickled")
    sentinel = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {sentinel}",))

    (d / "jobs.json").unlink()
    (d / "jobs.pkl").write_bytes(pickle.dumps(Evil()))
    one_error_line(_resume(d), "older trajbench", "never loaded")
    assert not sentinel.exists()
    (d / "jobs.json").write_bytes(pickle.dumps(Evil()))
    one_error_line(_resume(d), "not readable JSON")
    assert not sentinel.exists()
    for name in ("testqp.csv", "run.json"):  # the report reader neither
        assert b"posix" not in (d / name).read_bytes()


def test_compare_reports_a_changed_instance_definition(interrupted, tmp_path):
    """An instance whose recorded parameters differ: its changes are listed as changes of the
    definition, never as regressions, and the comparison exits 0."""
    base = interrupted["out"] / "cut"
    new = tmp_path / "new"
    shutil.copytree(base, new)
    meta = json.loads((new / "run.json").read_text())
    meta["families"]["testqp"]["instances"]["box"]["problem"] = "inequality"
    (new / "run.json").write_text(json.dumps(meta))
    df = pd.read_csv(new / "testqp.csv", dtype=str, keep_default_na=False)
    df.loc[df["instance"] == "box", "x_error"] = "0.5"  # far worse than its tolerance
    df.to_csv(new / "testqp.csv", index=False)
    p = bench_run("compare", str(base), str(new), "--json")
    assert p.returncode == 0, p.stdout + p.stderr
    js = json.loads(p.stdout)
    kinds = {(c["kind"], c["severity"], c["key"]["instance"]) for c in js["changes"]}
    assert ("definition", "change", "box") in kinds
    assert ("quality", "change", "box") in kinds
    (d,) = [c for c in js["changes"] if c["kind"] == "definition"]
    assert 'problem "box" → "inequality"' in d["detail"]
    assert js["counts"]["regression"] == 0


def test_a_urdf_robot_read_from_another_checkout_is_the_same_definition():
    """A URDF robot is recorded with its absolute path and its sha256: the same file under
    another path (a folder from a colleague or CI) is the same definition; other content not."""
    from bench.gate.compare import _same_files

    robot = {"name": "arm", "urdf": "/home/a/arm.urdf", "sha256": "ab12", "tool": "tool0"}
    here = {"robot": robot, "n": 3}
    there = {"robot": {**robot, "urdf": "/ci/build/arm.urdf"}, "n": 3}
    edited = {"robot": {**robot, "sha256": "cd34"}, "n": 3}
    assert _same_files(here) == _same_files(there)
    assert _same_files(here) != _same_files(edited)
    assert _same_files(here) != _same_files({**there, "n": 4})


def test_scheduler_schemes():
    one_error_line(
        bench_run("run", "--family", "testqp", "--executor", "dask", "--scheduler", "ws://h:1"),
        "accepted are tcp://HOST:PORT and tls://HOST:PORT",
    )
    pytest.importorskip("distributed")
    env = {k: v for k, v in ENV.items() if not k.startswith("DASK_DISTRIBUTED__COMM__TLS")}
    p = bench_run(
        "run",
        "--family",
        "testqp",
        "--executor",
        "dask",
        "--scheduler",
        "tls://127.0.0.1:1",
        env=env,
    )
    one_error_line(p, "needs Dask's TLS configuration", "distributed.comm.tls.ca-file")


def test_tls_scheduler_runs_with_dasks_security_configuration(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    if not shutil.which("openssl"):
        pytest.skip("openssl is needed to make a test certificate")
    cert, key = tmp_path / "cert.pem", tmp_path / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key),
         "-out", str(cert), "-days", "1", "-subj", "/CN=localhost",
         "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1"],
        check=True, capture_output=True,
    )  # fmt: skip
    from distributed import LocalCluster
    from distributed.security import Security

    monkeypatch.setenv("TRAJBENCH_TEST_BACKENDS", "1")  # the in-process Dask worker's jobs
    sec = Security(
        tls_ca_file=str(cert),
        tls_scheduler_cert=str(cert),
        tls_scheduler_key=str(key),
        tls_worker_cert=str(cert),
        tls_worker_key=str(key),
        tls_client_cert=str(cert),
        tls_client_key=str(key),
        require_encryption=True,
    )
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        security=sec,
        protocol="tls://",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        env = {
            **ENV,
            "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(cert),
            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(cert),
            "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(key),
        }
        p = bench_run(
            "run", "--family", "testqp", "--backend", "direct:daqp", "--executor", "dask",
            "--scheduler", cluster.scheduler_address, "--out", str(tmp_path), "--run-id", "tls",
            "--no-rerun", env=env, timeout=180,
        )  # fmt: skip
    assert p.returncode == 0, p.stderr
    meta = json.loads((tmp_path / "tls" / "run.json").read_text())
    assert meta["scheduler"].startswith("tls://")
    df = pd.read_csv(tmp_path / "tls" / "testqp.csv")
    assert (df["status"] == "ok").all() and len(df) == 3


def test_no_pickle_in_the_run_folder_code():
    """The run folder's writer, reader and resume load no pickle (the worker's pipe is
    private to the process pair and carries the only pickles)."""
    mods = ("run.py", "results.py", *(f"gate/{m}.py" for m in ("compare", "history", "nightly",
                                                                 "confirm", "groups")))  # fmt: skip
    for mod in mods:
        src = (Path(__file__).resolve().parents[1] / "bench" / mod).read_text()
        assert "import pickle" not in src and "pickle.load" not in src, mod


def test_keep_gzips_an_older_folders_large_tables_and_every_reader_still_opens_them(
    tmp_path, monkeypatch
):
    """``--keep`` packs an older nightly's extra tables (ik_targets_detail.csv, the bulk of a
    pruned folder) into .csv.gz: every row is still there for the API, the report's loader
    and compare, and pruned.json says what was packed."""
    import shutil

    import pandas as pd

    from bench.gate import history
    from bench import api
    from report.aggregate import load_run as report_load

    out = tmp_path / "out"
    sel = ["--family", "ik_targets", "--instance", "panda_20", "--method", "lm"]
    p = bench_run("run", *sel, "--out", str(out), "--run-id", "old", "--executor", "serial")
    assert p.returncode == 0, p.stderr
    shutil.copytree(out / "old", out / "new")
    meta = json.loads((out / "new" / "run.json").read_text())
    meta.update(run_id="new", date="9999-01-01T00:00:00+00:00")
    (out / "new" / "run.json").write_text(json.dumps(meta))
    before = api.load(out / "old").detail("ik_targets_detail")
    monkeypatch.setattr(history, "PACK_BYTES", 0)  # the test's table is small
    assert history.prune(out, meta["suite"], keep=1, current=out / "new") == [out / "old"]
    assert not (out / "old" / "ik_targets_detail.csv").exists()
    assert (out / "old" / "ik_targets_detail.csv.gz").is_file()
    packed = json.loads((out / "old" / "pruned.json").read_text())["compressed"]
    assert [c["table"] for c in packed] == ["ik_targets_detail.csv.gz"]
    after = api.load(out / "old").detail("ik_targets_detail")
    pd.testing.assert_frame_equal(before, after)
    assert "ik_targets_detail" in api.load(out / "old").tables
    assert len(report_load(out / "old").extra["ik_targets_detail"]) == len(before)
    c = bench_run("compare", str(out / "old"), str(out / "new"), "--json")
    assert c.returncode == 0, c.stdout + c.stderr
