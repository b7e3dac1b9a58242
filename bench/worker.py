"""An isolated worker process: runs case × repeat jobs one at a time (docs/architecture.md).

The worker is a plain subprocess (``python -P -m bench.worker``, the parent's package first on
its path), so it works the same under the
serial and process executors and inside a Dask worker (whose own processes may be daemonic).
Jobs and results travel as length-prefixed pickles over a private pipe; the worker's fd 1 is sent
to /dev/null first, so a solver that prints from C cannot corrupt the protocol. A worker that dies
is a ``crash``; one that passes its deadline is killed and the job is a ``timeout``.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import time

THREAD_VARS = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "BLIS_NUM_THREADS",
)
_HDR = struct.Struct("<Q")


#: the folder holding this process's ``bench`` package: a worker imports the same code
_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def worker_env() -> dict:
    """The worker's environment: single-threaded BLAS/OpenMP, unbuffered, and this process's
    package folder first on PYTHONPATH (the worker starts with ``-P``, so a ``bench`` folder in
    the current directory, an old checkout for instance, is never imported instead)."""
    env = dict(os.environ)
    for v in THREAD_VARS:
        env[v] = "1"
    env["PYTHONUNBUFFERED"] = "1"
    rest = env.get("PYTHONPATH", "")
    env["PYTHONPATH"] = _ROOT + (os.pathsep + rest if rest else "")
    return env


class WorkerDied(Exception):
    pass


class WorkerTimeout(Exception):
    pass


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        wait = None if deadline is None else max(0.0, deadline - time.monotonic())
        ready, _, _ = select.select([fd], [], [], wait)
        if not ready:
            raise WorkerTimeout()
        chunk = os.read(fd, min(1 << 20, n - len(buf)))
        if not chunk:
            raise WorkerDied()
        buf += chunk
    return bytes(buf)


class WorkerProc:
    """Parent-side handle of one worker subprocess."""

    def __init__(self, core: int | None = None):
        r_job, w_job = os.pipe()
        r_res, w_res = os.pipe()
        self.proc = subprocess.Popen(
            [sys.executable, "-P", "-m", "bench.worker", str(r_job), str(w_res)],
            pass_fds=(r_job, w_res),
            env=worker_env(),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        os.close(r_job)
        os.close(w_res)
        self.core = None
        if core is not None:  # pinned to its core (bench/runner.py placement)
            try:
                os.sched_setaffinity(self.proc.pid, {core})
                self.core = core
            except OSError:
                pass
        self._w, self._r = w_job, r_res
        self._ready = False  # the worker sends one byte once its imports are done

    STARTUP_TIMEOUT = 300.0  # imports and backend probing, never charged to a case's --timeout

    def _wait_ready(self) -> None:
        if self._ready:
            return
        try:
            if _read_exact(self._r, 1, time.monotonic() + self.STARTUP_TIMEOUT) != b"R":
                raise WorkerDied()
        except WorkerTimeout:
            self.kill()
            raise WorkerDied() from None
        self._ready = True

    def alive(self) -> bool:
        return self.proc.poll() is None

    def run(self, job, timeout: float | None):
        """Send one job, wait for its result; raises WorkerDied / WorkerTimeout."""
        data = pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)
        self._wait_ready()
        try:
            _write_all(self._w, _HDR.pack(len(data)) + data)
        except (BrokenPipeError, OSError):
            raise WorkerDied() from None
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            (n,) = _HDR.unpack(_read_exact(self._r, _HDR.size, deadline))
            return pickle.loads(_read_exact(self._r, n, deadline))
        except WorkerTimeout:
            self.kill()
            raise

    def exit_description(self) -> str:
        try:
            code = self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.kill()
            return "worker stopped answering"
        if code < 0:
            try:
                return f"worker killed by signal {signal.Signals(-code).name}"
            except ValueError:
                return f"worker killed by signal {-code}"
        return f"worker exited with code {code}"

    def kill(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass

    def close(self) -> None:
        for fd in (self._w, self._r):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.alive():
            try:
                self.proc.wait(timeout=2)
            except subprocess.TimeoutExpired:
                self.kill()


def _serve(r_job: int, w_res: int) -> None:
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # C-level solver output must not reach the protocol pipe
    os.dup2(devnull, 2)
    os.environ["TRAJBENCH_QUIET"] = "1"  # backends need not redirect output per call
    from . import backends
    from .case import execute
    from .registry import families

    families()  # warm up (imports, backend probes) before the first deadline starts
    backends.backend_table()
    _write_all(w_res, b"R")
    parent = os.getppid()

    def watchdog():  # a worker outlives no parent, even mid-hang
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    import threading

    threading.Thread(target=watchdog, daemon=True).start()
    while True:
        try:
            (n,) = _HDR.unpack(_read_exact(r_job, _HDR.size, None))
        except WorkerDied:
            return
        spec, run_id = pickle.loads(_read_exact(r_job, n, None))
        res = execute(spec, run_id)
        data = pickle.dumps(res, protocol=pickle.HIGHEST_PROTOCOL)
        _write_all(w_res, _HDR.pack(len(data)) + data)


if __name__ == "__main__":
    _serve(int(sys.argv[1]), int(sys.argv[2]))
