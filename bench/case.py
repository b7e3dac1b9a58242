"""One case × repeat, executed in the current process (the runner calls this inside a worker).

:func:`execute` follows the life cycle in bench/registry.py (and docs/architecture.md, "The
life of one case"): setup and solve timed apart with ``perf_counter_ns``, nothing written or
logged inside the timed region.

Timing at the source (:func:`timed_solve`), the way timeit, pyperf and asv do it: the first
call of ``solve()`` is timed alone; if it took less than :data:`TARGET_SAMPLE_S` (10 ms), the
sample is a batch of k back-to-back calls (k from :data:`BATCH_STEPS`, the smallest with
k × first ≥ 10 ms, chosen once per case in a worker and recorded in the ``batch`` column),
timed :data:`BATCHES` times, and ``solve_time_s`` is the fastest batch / k; longer solves are
single calls (the first one). Beside the wall
time, ``solve_cpu_s`` is the thread CPU time (``thread_time_ns``) per call, far less sensitive
to a neighbour's load for a single-threaded solve, and ``solve_proc_cpu_s`` the worker process's
CPU time (``process_time_ns``: every thread, those the solver starts included; qpalm, for one,
runs each solve on a thread it starts and joins) per call. The last output is evaluated. Every call
starts from the same state (methods reset their own, QP backends drop theirs at each new call:
bench/backends/base.py ``new_call``); a method that says ``Method.single_shot``, or a case whose
backend reports state it cannot reset (``mark_stateful``), is timed as single calls
(``batch`` = 1).
"""

from __future__ import annotations

import math
import os
import time
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any

from .registry import Ctx, Family, Outcome, get_family, resolve_method

_INSTANCE_CACHE: dict[tuple, Any] = {}  # insertion order = least recently used first
INSTANCE_CACHE_SIZE = 96  # the nightly has 82 instances; a worker sees each once per round
#: a timed sample lasts at least this long (seconds) when its solve is shorter
TARGET_SAMPLE_S = 0.010
#: the calls per sample k may take (a coarse ladder: k changes seldom between runs)
BATCH_STEPS = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000)
_BATCH: dict[tuple, int] = {}  # case key -> k chosen in this worker process
#: batches of k calls per sample when k > 1: the fastest counts (a burst of a neighbour's load
#: during one batch only slows that batch: timeit's "best of")
BATCHES = 2


@dataclass(frozen=True)
class CaseSpec:
    """instance × method × backend × settings, one repeat; everything a worker needs."""

    family: str
    instance: str
    params: tuple  # resolved instance parameters as sorted (key, value) pairs (hashable)
    method: str  # method spec, e.g. "dls(k=0.05)"
    backend: str
    settings: str
    repeat: int = 0
    time_limit: float | None = None
    series: bool = True  # return the time series (repeat 0 only, by the runner's choice)
    batch: int | None = None  # calls per timed sample (None: chosen here; 1: single calls)

    @property
    def key(self) -> tuple[str, str, str, str, str]:
        return (self.family, self.instance, self.method_label, self.backend, self.settings)

    @property
    def method_label(self) -> str:
        return resolve_method(get_family(self.family), self.method)[2]

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class CaseResult:
    row: dict
    series: dict = field(default_factory=dict)
    tables: dict = field(default_factory=dict)


class FrozenDict(tuple):
    """A dict parameter value (a robot definition) frozen: its sorted (key, value) pairs,
    told apart from a frozen list so that :func:`thaw` gives the dict back."""

    __slots__ = ()


def _freeze(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    if isinstance(v, dict):
        return FrozenDict(sorted((k, _freeze(x)) for k, x in v.items()))
    return v


def params_key(params: dict) -> tuple:
    return tuple(sorted((k, _freeze(v)) for k, v in params.items()))


def thaw(v: Any) -> Any:
    """A frozen parameter value back to its JSON form (tuples become lists, frozen dicts
    dicts)."""
    if isinstance(v, FrozenDict):
        return {k: thaw(x) for k, x in v}
    if isinstance(v, tuple):
        return [thaw(x) for x in v]
    return v


def get_instance(family: Family, name: str, params: dict) -> Any:
    """Build (or reuse, per process) the instance object; building is never timed."""
    key = (family.name, name, params_key(params))
    if key in _INSTANCE_CACHE:
        _INSTANCE_CACHE[key] = _INSTANCE_CACHE.pop(key)  # most recently used last
    else:
        while len(_INSTANCE_CACHE) >= INSTANCE_CACHE_SIZE:
            del _INSTANCE_CACHE[next(iter(_INSTANCE_CACHE))]  # the least recently used
        _INSTANCE_CACHE[key] = family.build(dict(params))
    return _INSTANCE_CACHE[key]


def base_row(spec: CaseSpec, run_id: str, label: str | None = None) -> dict:
    return {
        "run_id": run_id,
        "family": spec.family,
        "instance": spec.instance,
        "method": label or spec.method,
        "backend": spec.backend,
        "settings": spec.settings,
        "repeat": spec.repeat,
        "status": "",
        "success": False,
        "solved": False,
        "meets_task": False,
        "solver_status": "",
        "wall_time_s": math.nan,
        "setup_time_s": math.nan,
        "solve_time_s": math.nan,
        "iterations": math.nan,
        "objective": math.nan,
        "message": "",
        "batch": math.nan,
        "solve_cpu_s": math.nan,
        "peak_rss_mb": math.nan,
        "solve_proc_cpu_s": math.nan,
        "worker": os.getpid(),
    }


@dataclass(frozen=True)
class TimedSolve:
    """One timed sample: the calls in it, wall, thread CPU and process CPU time per call, the
    last output."""

    batch: int
    wall_s: float
    cpu_s: float
    output: Any
    proc_s: float = math.nan


def choose_batch(first_call_s: float) -> int:
    """Calls per sample so that a sample lasts ≥ TARGET_SAMPLE_S (1 for a longer solve)."""
    if first_call_s >= TARGET_SAMPLE_S:
        return 1
    need = TARGET_SAMPLE_S / max(first_call_s, 1e-9)
    return next((k for k in BATCH_STEPS if k >= need), BATCH_STEPS[-1])


def timed_solve(
    solve, key: tuple, batch: int | None = None, single_shot: bool = False
) -> TimedSolve:
    """Time ``solve`` as described in the module docstring; ``batch`` forces k (1: single).
    A backend that reports state it cannot reset during the first call (``mark_stateful``)
    makes it single calls too."""
    from .backends.base import new_call, stateful_reasons

    wall, cpu, proc = time.perf_counter_ns, time.thread_time_ns, time.process_time_ns
    stateful_reasons(clear=True)
    new_call()
    p0, c0, t0 = proc(), cpu(), wall()
    output = solve()
    t1, c1, p1 = wall(), cpu(), proc()
    if single_shot or stateful_reasons():
        k = 1
    else:
        k = batch or _BATCH.get(key) or choose_batch((t1 - t0) * 1e-9)
    if k <= 1:
        return TimedSolve(1, (t1 - t0) * 1e-9, (c1 - c0) * 1e-9, output, (p1 - p0) * 1e-9)
    if batch is None:
        _BATCH.setdefault(key, k)
    best_w = best_c = best_p = math.inf
    for _ in range(BATCHES):
        p2, c2, t2 = proc(), cpu(), wall()
        for _ in range(k):
            new_call()
            output = solve()
        t3, c3, p3 = wall(), cpu(), proc()
        best_w, best_c, best_p = min(best_w, t3 - t2), min(best_c, c3 - c2), min(best_p, p3 - p2)
    return TimedSolve(k, best_w * 1e-9 / k, best_c * 1e-9 / k, output, best_p * 1e-9 / k)


def execute(spec: CaseSpec, run_id: str = "") -> CaseResult:
    """Run one case × repeat here and now; exceptions become status ``error`` rows."""
    t_wall = time.perf_counter_ns()
    family = get_family(spec.family)
    method, mparams, label = resolve_method(family, spec.method)
    row = base_row(spec, run_id, label)
    missing = [m for m in method.requires if not _importable(m)]
    if missing:
        row.update(
            status="skipped",
            message=f"needs {', '.join(missing)} (install the "
            "'peers' extra: pip install -e '.[peers]')",
        )
        row["wall_time_s"] = (time.perf_counter_ns() - t_wall) * 1e-9
        return CaseResult(row)
    from . import backends as bk
    from . import memory
    from .backends.base import after_case
    from .backends.faults import slowdown_factors, slowed

    if not bk.is_available(spec.backend):
        info = next((b for b in bk.backend_table() if b.name == spec.backend), None)
        row.update(
            status="skipped",
            message=f"backend {spec.backend} is not available here"
            + (f": {info.reason}" if info and info.reason else ""),
        )
        row["wall_time_s"] = (time.perf_counter_ns() - t_wall) * 1e-9
        return CaseResult(row)
    try:
        params = {k: thaw(v) for k, v in spec.params}
        inst = get_instance(family, spec.instance, params)
        ctx = Ctx(
            family,
            spec.instance,
            inst,
            params,
            method,
            mparams,
            spec.backend,
            spec.settings,
            spec.time_limit,
            spec.repeat,
        )
        single = bool(method.single_shot)
        factor = slowdown_factors().get(spec.backend, 1.0)
        rss0 = memory.start()
        t0 = time.perf_counter_ns()
        solve = method.prepare(ctx)
        t1 = time.perf_counter_ns()
        ts = timed_solve(slowed(solve, factor), spec.key, spec.batch, single)
        row["peak_rss_mb"] = memory.peak_growth_mb(rss0)
        after_case()
        row["setup_time_s"] = (t1 - t0) * 1e-9
        row["solve_time_s"] = ts.wall_s
        row["solve_cpu_s"] = ts.cpu_s
        row["solve_proc_cpu_s"] = ts.proc_s
        row["batch"] = ts.batch
        out: Outcome = family.evaluate(ctx, ts.output)
    except Exception as e:  # recorded, never raised: the run goes on
        row.update(status="error", message=_one_line(f"{type(e).__name__}: {e}"), solver_status="")
        row["traceback"] = traceback.format_exc(limit=6)
        row["wall_time_s"] = (time.perf_counter_ns() - t_wall) * 1e-9
        return CaseResult(row)
    ok = out.status == "ok"
    solved = bool(out.success if out.solved is None else out.solved) and ok
    meets = bool(out.success if out.meets_task is None else out.meets_task) and ok
    row.update(
        status=out.status,
        success=solved and meets,
        solved=solved,
        meets_task=meets,
        solver_status=_one_line(str(out.solver_status)),
        message=_one_line(out.message),
    )
    if out.iterations is not None:
        row["iterations"] = out.iterations
    if out.objective is not None:
        row["objective"] = out.objective
    for col in family.metric_names:
        row[col] = out.metrics.get(col, math.nan)
    row["wall_time_s"] = (time.perf_counter_ns() - t_wall) * 1e-9
    return CaseResult(row, out.series if spec.series else {}, out.tables)


def _importable(mod: str) -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec(mod) is not None
    except (ImportError, ValueError):
        return False


def _one_line(s: str, limit: int = 300) -> str:
    s = " ".join(str(s).split())
    return s if len(s) <= limit else s[: limit - 1] + "…"


def run_inline(
    family: str,
    instance: str,
    method: str,
    backend: str | None = None,
    settings: str = "default",
    overrides: dict | None = None,
    repeat: int = 0,
) -> CaseResult:
    """Convenience for tests and development: resolve a built-in instance and execute here."""
    fam = get_family(family)
    if instance in fam.instances:
        base = dict(fam.instances[instance])
    else:
        base = {}
    base.update(overrides or {})
    params = fam.resolve_params(base, f"instance {instance}")
    m, _, _ = resolve_method(fam, method)
    spec = CaseSpec(
        family, instance, params_key(params), method, backend or m.default_backend, settings, repeat
    )
    return execute(spec)
