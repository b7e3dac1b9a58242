"""Timing at the source (issue 17): what the clocks of one timed sample count, and the order in
which a run's jobs are executed (repeats in rounds)."""

from __future__ import annotations

import threading
import time

from bench.case import CaseSpec, timed_solve
from bench.runner import _Bundles, _chunks, by_instance, in_rounds


def _busy(seconds: float) -> None:
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_process_cpu_time_counts_the_work_of_a_thread_the_solver_starts():
    """A solver that runs each solve on a thread it starts and joins (qpalm does: seen with
    strace) leaves the calling thread idle: its thread CPU time misses the work, the process
    CPU time counts it."""

    def solve():
        t = threading.Thread(target=_busy, args=(0.03,))
        t.start()
        t.join()
        return 0

    ts = timed_solve(solve, ("threaded",), batch=1)
    assert ts.proc_s >= 0.03  # the spawned thread's 30 ms of CPU
    assert ts.cpu_s < 0.01  # the calling thread only waited

    ts = timed_solve(lambda: _busy(0.02), ("on the caller",), batch=1)
    assert ts.cpu_s >= 0.02 and ts.proc_s >= ts.cpu_s


def _jobs(instances=("a", "b"), backends=("x", "y", "z"), repeats=3):
    return [
        CaseSpec("testqp", i, (), "qp", b, "default", r)
        for i in instances
        for b in backends
        for r in range(repeats)  # the order expand() gives: a case's repeats together
    ]


def test_repeats_run_in_rounds_not_back_to_back():
    """Repeat r of every case runs in round r: a case's repeats are spread over the run, so a
    slow interval of the machine reaches one of them, not all."""
    jobs = _jobs()
    bundles = in_rounds(by_instance(jobs))
    assert [b[0].repeat for b in bundles] == [0, 0, 1, 1, 2, 2]
    for b in bundles:  # one instance and one round per bundle, its cases in suite order
        assert len({(j.instance, j.repeat) for j in b}) == 1
        assert [j.backend for j in b] == ["x", "y", "z"]
    # the thread pool's draw order: every job once, round by round
    pool, mine, order = _Bundles(jobs), None, []
    while True:
        spec, mine = pool.next(mine)
        if spec is None:
            break
        order.append(spec)
    assert sorted(order, key=lambda j: (j.instance, j.backend, j.repeat)) == sorted(
        jobs, key=lambda j: (j.instance, j.backend, j.repeat)
    )
    assert [j.repeat for j in order] == sorted(j.repeat for j in order)
    # the Dask chunks keep the rounds too
    chunks = _chunks(jobs, 2)
    assert [c[0].repeat for c in chunks] == sorted(c[0].repeat for c in chunks)
    assert all(len({j.repeat for j in c}) == 1 for c in chunks)
