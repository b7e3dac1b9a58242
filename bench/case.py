"""One case × repeat, executed in the current process (the runner calls this inside a worker).

:func:`execute` follows the life cycle in bench/registry.py (and docs/architecture.md, "The
life of one case"): setup and solve timed apart with ``perf_counter_ns``, nothing written or
logged inside the timed region.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any

from .registry import Ctx, Family, Outcome, get_family, resolve_method

_INSTANCE_CACHE: dict[tuple, Any] = {}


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
    if key not in _INSTANCE_CACHE:
        if len(_INSTANCE_CACHE) > 64:
            _INSTANCE_CACHE.clear()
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
    }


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
        t0 = time.perf_counter_ns()
        solve = method.prepare(ctx)
        t1 = time.perf_counter_ns()
        output = solve()
        t2 = time.perf_counter_ns()
        row["setup_time_s"] = (t1 - t0) * 1e-9
        row["solve_time_s"] = (t2 - t1) * 1e-9
        out: Outcome = family.evaluate(ctx, output)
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
