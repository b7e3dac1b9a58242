"""The executors of a tune, kept alive from one batch of trials to the next.

A tune runs many small batches (one per round of its studies), so starting workers per batch
would cost more than the cases. :class:`TrialPool` holds the same isolated workers as
``trajbench run`` (bench/runner.py: one subprocess per slot, a crash or a hang a row, a case
past its limit killed and its worker replaced) for the whole tune: ``serial`` one worker,
``process`` N, ``dask`` a local cluster or the one ``--scheduler`` names, each Dask worker
thread with its own isolated subprocess. Every case runs through :func:`bench.runner.run_job`
as in a run.
"""

from __future__ import annotations

import os
import queue
import time
from concurrent.futures import ThreadPoolExecutor

from ..case import CaseResult, CaseSpec
from ..runner import ExecutorInfo, failure_result, run_job
from ..worker import WorkerProc


class TrialPool:
    """``run(specs)`` -> their results, in order, on ``executor`` (serial, process, dask)."""

    def __init__(
        self, executor: str, workers: int | None, scheduler: str | None, run_id: str
    ) -> None:
        self.run_id = run_id
        self.executor = executor
        self._client = self._cluster = self._threads = None
        if executor == "dask":
            from ..runner import _dask_client

            self._client, self._cluster, n = _dask_client(workers or os.cpu_count() or 1, scheduler)
            where = scheduler or f"local cluster {self._client.scheduler.address}"
            self.info = ExecutorInfo("dask", n, where)
        else:
            n = 1 if executor == "serial" else (workers or os.cpu_count() or 1)
            self.info = ExecutorInfo(executor, n, "")
            self._holders: queue.Queue = queue.Queue()
            for _ in range(n):  # started now: their imports overlap the first batch's asking
                self._holders.put([WorkerProc()])
            self._threads = ThreadPoolExecutor(n, thread_name_prefix="trajbench-tune")

    @property
    def slots(self) -> int:
        return self.info.workers

    def _one(self, spec: CaseSpec) -> CaseResult:
        holder = self._holders.get()
        try:
            return run_job(holder, spec, self.run_id)
        finally:
            self._holders.put(holder)

    def run(self, specs: list[CaseSpec]) -> list[CaseResult]:
        if self._client is None:
            return list(self._threads.map(self._one, specs))
        from ..runner import _dask_task

        stamp = time.monotonic_ns()
        futs = [
            self._client.submit(
                _dask_task, [s], self.run_id, pure=False, key=f"trajbench-tune-{stamp}-{i}"
            )
            for i, s in enumerate(specs)
        ]
        out = []
        for spec, fut in zip(specs, futs):
            try:
                out.append(fut.result()[0])
            except Exception as e:  # the Dask worker itself died: the case is a crash row
                msg = f"dask task lost: {type(e).__name__}: {e}"
                out.append(failure_result(spec, self.run_id, "crash", msg))
            fut.release()
        return out

    def close(self) -> None:
        if self._threads is not None:
            self._threads.shutdown(wait=True)
            while not self._holders.empty():
                wp = self._holders.get()[0]
                if wp is not None:
                    wp.close()
        if self._client is not None:
            self._client.close()
            if self._cluster is not None:
                self._cluster.close()

    def __enter__(self) -> TrialPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
