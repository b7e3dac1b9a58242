"""Registry of problem families: their instances, methods, metric columns and extra tables.

A family is a package ``problems/<family>/`` whose ``family.py`` defines one module-level
``FAMILY = Family(...)``, declared by keyword (docs/architecture.md). The harness loads every
entry of ``problems.FAMILIES`` (``"module:attribute"``) and never needs to know more; what a
family declares here is also written to ``run.json`` (:func:`bench.results.describe_family`),
so the report and ``compare`` read a run folder without importing the family.

Life of one case × repeat inside a worker process (bench/case.py, docs/architecture.md):

1. ``instance = family.build(params)``                 built once per worker and cached (not timed)
2. ``solve = method.prepare(ctx)``                      timed as ``setup_time_s``
3. ``output = solve()``                                 timed as ``solve_time_s`` (perf_counter_ns)
4. ``outcome = family.evaluate(ctx, output)``           the suite's own checks; never timed
5. the runner writes the CSV row and, for repeat 0, logs ``outcome.series`` to rerun.

``ctx`` is a :class:`Ctx`. ``prepare`` must do all problem building; ``solve`` must neither log,
print nor write files. ``solve`` may be called several times after one ``prepare`` (a short
solve is timed as a batch of k back-to-back calls, the last output evaluated): every call must
do the same work from the same state — reset any warm start, kept solver model, cache or RNG
at its start — or the method says why not in ``Method.single_shot``. An exception anywhere becomes status ``error``; a dead worker ``crash``.

Series (``Outcome.series``) is a flat ``dict[str, np.ndarray]`` whose key prefixes say how it is
drawn (bench/rerun_log.py and report/ read the same keys):

- ``"t"``: the time axis (1-D, seconds or step index), shared by every ``ts/`` entry;
- ``"ts/<name>"``: a time series, shape (T,) or (T, k) (k columns become ``<name>/<j>``);
- ``"path3d/<name>"``: a static 3-D polyline, shape (K, 3) (desired / actual end-effector path);
- ``"skeleton3d"``: the arm's link skeleton over time, shape (T, L, 3) (subsample to ≤ 200 frames);
- ``"curve2d/<name>"``: a static 2-D curve, shape (K, 2) (phase plane, error against ψ);
- ``"dist/<name>"``: a 1-D sample (per-target times, iterations) for distributions.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .names import did_you_mean, unknown_message

STATUSES = ("ok", "failed", "infeasible", "timeout", "crash", "error", "skipped")
#: The words a family's ``evaluate`` puts in the message of an ``infeasible`` case whose
#: instance the suite itself proves infeasible (min_time: end points that cannot be held at
#: rest): there "infeasible" is the correct answer, and the run's summary says so
#: (bench/progress.py).
PROVEN_INFEASIBLE = "instance infeasible: "
COMMON_COLUMNS = (
    "run_id",
    "family",
    "instance",
    "method",
    "backend",
    "settings",
    "repeat",
    "status",
    "success",
    "solved",
    "meets_task",
    "solver_status",
    "wall_time_s",
    "setup_time_s",
    "solve_time_s",
    "iterations",
    "objective",
    "message",
    # timing at the source and memory (bench/case.py): the calls per timed sample, the thread
    # CPU time per call beside solve_time_s (wall, per call), the peak RSS growth, the process
    # CPU time per call (last: folders written before it still open, bench/results.py)
    "batch",
    "solve_cpu_s",
    "peak_rss_mb",
    "solve_proc_cpu_s",
    # the worker process that ran the row (its pid; bench/runner.py spreads a case's repeats
    # over two, last: folders written before it still open)
    "worker",
)
PARAM_TYPES = (
    "int",
    "float",
    "str",
    "bool",
    "list[float]",
    "float|list[float]",
    "list[list[float]]",
    "list[str]",
    "robot",  # a robot name (catalog, example-robot-data) or a definition table (README)
)


class TrajbenchError(Exception):
    """Every error trajbench reports to its user (bad input, an unwritable folder): the message
    is the one line the CLI prints before exiting 2; the Python API (bench/api.py) raises it."""


class InputError(TrajbenchError, ValueError):
    """Bad user input: the CLI prints the message as one line and exits 2."""


# ---------------------------------------------------------------- search spaces (issue 27)


class Space:
    """Where ``trajbench tune`` may move a method's parameter (bench/tune/): a real range
    (:class:`Range` linear, :class:`LogRange` logarithmic), an integer range
    (:class:`IntRange`) or a list of values (:class:`Choice`). A space is validated against
    its :class:`Param` when the Param is declared (type, ``choices``, ``min``, ``max``), so a
    tuned value is always one the Param accepts."""

    types: tuple[str, ...] = ()

    def validate(self, p: Param) -> None:
        """Raise ValueError when this space does not fit parameter ``p``."""
        if p.type not in self.types:
            raise ValueError(
                f"parameter {p.name}: a {type(self).__name__} needs a parameter of type "
                f"{' or '.join(self.types)}, not {p.type}"
            )

    def describe(self) -> str:
        raise NotImplementedError


def _bounds_fit(space, p: Param) -> None:
    lo, hi = space.low, space.high
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"parameter {p.name}: space bounds {lo!r} .. {hi!r} are not low < high")
    if (p.min is not None and lo < p.min) or (p.max is not None and hi > p.max):
        raise ValueError(
            f"parameter {p.name}: space {space.describe()} leaves the parameter's range "
            f"[{p.min}, {p.max}]"
        )


@dataclass(frozen=True)
class Range(Space):
    """Real values, sampled uniformly in [low, high]."""

    low: float
    high: float
    types = ("float",)

    def validate(self, p: Param) -> None:
        super().validate(p)
        _bounds_fit(self, p)

    def describe(self) -> str:
        return f"{self.low:g}..{self.high:g}"


@dataclass(frozen=True)
class LogRange(Range):
    """Positive real values, sampled uniformly in log(value) (gains, weights, tolerances)."""

    def validate(self, p: Param) -> None:
        super().validate(p)
        if self.low <= 0:
            raise ValueError(f"parameter {p.name}: a LogRange needs low > 0, got {self.low!r}")

    def describe(self) -> str:
        return f"log {self.low:g}..{self.high:g}"


@dataclass(frozen=True)
class IntRange(Space):
    """Integers in [low, high] (``log``: sampled uniformly in log(value), low ≥ 1)."""

    low: int
    high: int
    log: bool = False
    types = ("int",)

    def validate(self, p: Param) -> None:
        super().validate(p)
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in (self.low, self.high)):
            raise ValueError(f"parameter {p.name}: IntRange bounds must be integers")
        _bounds_fit(self, p)
        if self.log and self.low < 1:
            raise ValueError(f"parameter {p.name}: a log IntRange needs low >= 1")

    def describe(self) -> str:
        return f"{'log ' if self.log else ''}int {self.low}..{self.high}"


class Choice(Space):
    """One of the listed values (each one the Param accepts)."""

    types = ("int", "float", "str", "bool")

    def __init__(self, *values: Any):
        self.values = tuple(values)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Choice) and other.values == self.values

    def __hash__(self) -> int:
        return hash(self.values)

    def __repr__(self) -> str:
        return f"Choice{self.values!r}"

    def validate(self, p: Param) -> None:
        super().validate(p)
        if len(self.values) < 2 or len(set(self.values)) != len(self.values):
            raise ValueError(f"parameter {p.name}: a Choice needs two or more distinct values")
        for v in self.values:
            try:
                p.check(v, "space")
            except InputError as e:
                raise ValueError(f"parameter {p.name}: Choice value {v!r}: {e}") from None

    def describe(self) -> str:
        return "one of " + ", ".join(map(_fmt, self.values))


@dataclass(frozen=True)
class Param:
    """A typed, documented parameter of an instance or a method. ``space``: a method
    parameter's search space for ``trajbench tune`` (None: not tuned), checked here against
    the parameter's own type and bounds."""

    name: str
    type: str  # one of PARAM_TYPES
    default: Any
    doc: str
    choices: tuple | None = None
    min: float | None = None  # inclusive lower bound for numbers (and every list element)
    max: float | None = None
    space: Space | None = None

    def __post_init__(self) -> None:
        if self.space is not None:
            if not isinstance(self.space, Space):
                raise ValueError(f"parameter {self.name}: space {self.space!r} is not a Space")
            self.space.validate(self)

    def check(self, value: Any, where: str) -> Any:
        """Return ``value`` converted to the parameter's type, or raise InputError."""
        if self.type == "robot":
            return _robot_value(value, f"{where}: parameter '{self.name}'")
        bad = f"{where}: parameter '{self.name}' must be {self._describe()}, got {value!r}"
        try:
            out = _convert(self.type, value)
        except (TypeError, ValueError):
            raise InputError(bad) from None
        for x in _numbers(out):
            if (
                not math.isfinite(x)
                or (self.min is not None and x < self.min)
                or (self.max is not None and x > self.max)
            ):
                raise InputError(bad)
        if self.choices is not None and out not in self.choices:
            hint = did_you_mean(str(out), map(str, self.choices))
            raise InputError(bad + (hint if hint != ";" else ""))
        return out

    def _describe(self) -> str:
        s = {
            "list[float]": "a list of numbers",
            "float|list[float]": "a number or a list of numbers",
            "list[list[float]]": "a list of lists of numbers",
            "list[str]": "a list of strings",
            "bool": "true or false",
            "robot": "a robot name or a robot definition",
        }.get(self.type, f"a{'n' if self.type[0] in 'i' else ''} {self.type}")
        if self.type in ("int", "float", "list[float]", "float|list[float]", "list[list[float]]"):
            s += " (finite"
            if self.min is not None:
                s += f", >= {self.min}"
            if self.max is not None:
                s += f", <= {self.max}"
            s += ")"
        if self.choices is not None:
            s += " (one of " + ", ".join(map(str, self.choices)) + ")"
        return s


def _convert(kind: str, v: Any) -> Any:
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v:
            raise TypeError
        return int(v)
    if kind == "float":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TypeError
        return float(v)
    if kind == "str":
        if not isinstance(v, str):
            raise TypeError
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise TypeError
        return v
    if kind == "list[str]":
        if not isinstance(v, (list, tuple)) or not all(isinstance(x, str) for x in v):
            raise TypeError
        return list(v)
    if kind == "list[float]":
        if not isinstance(v, (list, tuple)) or not v:
            raise TypeError
        return [_convert("float", x) for x in v]
    if kind == "float|list[float]":
        return _convert("list[float]", v) if isinstance(v, (list, tuple)) else _convert("float", v)
    if kind == "list[list[float]]":
        if not isinstance(v, (list, tuple)) or not v:
            raise TypeError
        rows = [_convert("list[float]", r) for r in v]
        if len({len(r) for r in rows}) != 1:
            raise ValueError
        return rows
    raise ValueError(f"unknown parameter type {kind}")


def _robot_value(value: Any, where: str) -> str | dict:
    """A robot parameter: a catalog name (kept as the name), an example-robot-data name (its
    canonical definition: the name, the file, the package version, the SHA-256), or a
    definition table, made canonical (problems/robots/definitions.py; relative URDF paths are
    taken from the working folder here; a suite resolves them from its own folder first)."""
    from problems.robots import known_robot_names, robot_definition
    from problems.robots.definitions import erd_definition

    if isinstance(value, dict):
        try:
            return robot_definition(value)
        except ValueError as e:
            raise InputError(f"{where}: {e}") from None
    catalog, erd = known_robot_names()
    if isinstance(value, str) and value in catalog:
        return value
    if isinstance(value, str) and value in erd:  # recorded with its file, version and hash
        try:
            return erd_definition(value)
        except ValueError as e:
            raise InputError(f"{where}: {e}") from None
    if not isinstance(value, str):
        raise InputError(f"{where} must be a robot name or a robot definition, got {value!r}")
    path = value.removeprefix("urdf:")
    if path.endswith(".urdf") or path != value:
        raise InputError(
            f"{where}: '{value}' is a URDF file, not a robot name: define it in a [[robot]] "
            f'table (name = "my_arm", urdf = "{path}", optional base and tool links) and write '
            'robot = "my_arm"'
        )
    raise InputError(
        f"{where}: unknown robot '{value}'{did_you_mean(value, catalog + erd)} accepted: a "
        f"built-in robot ({', '.join(catalog)}), a URDF example-robot-data ships (trajbench "
        "list robots --available) or the name of a [[robot]] table of the suite"
    )


def _numbers(v: Any):
    if isinstance(v, bool) or isinstance(v, str):
        return
    if isinstance(v, (int, float)):
        yield float(v)
    elif isinstance(v, list):
        for x in v:
            yield from _numbers(x)


@dataclass
class Outcome:
    """What ``Family.evaluate`` returns: the suite's verdict and the family's metric columns."""

    status: str = "ok"  # ok | failed | infeasible (the runner sets timeout/crash/error/skipped)
    success: bool = False
    solver_status: str = ""
    iterations: float | None = None
    objective: float | None = None
    message: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)
    series: dict[str, np.ndarray] = field(default_factory=dict)
    # extra tidy tables: {"ik_targets_detail": [row dict, ...]} -> <name>.csv (case key prepended)
    tables: dict[str, list[dict]] = field(default_factory=dict)
    # The suite's two verdicts, both re-measured independently of the solver's own flag:
    # ``solved``: the method solved the problem it poses (residuals, agreement with a reference
    # solution of the same problem, feasibility); ``meets_task``: the answer meets the
    # instance's engineering tolerance. ``success`` (kept for compatibility) is their
    # conjunction; a family that sets neither verdict yet has both taken from ``success``.
    solved: bool | None = None
    meets_task: bool | None = None


DIRECTIONS = ("lower", "higher", "")


@dataclass(frozen=True)
class Metric:
    """One metric column of a family's CSV.

    ``unit``: ``""`` (a plain number or count), a physical unit (``"m"``, ``"rad"``, ``"deg"``,
    ``"rad/s"``, ``"s"``, ...), ``"%"`` (a signed percentage), ``"fraction"`` (0..1, shown as a
    percentage) or ``"bool"``. ``direction``: ``"lower"`` or ``"higher"`` when the column is a
    deterministic measure of the answer's quality, which ``compare`` gates against its
    tolerance; ``""`` for counts, inputs, diagnostics and timings taken inside the solve (time
    is judged by the timing gate on ``solve_time_s``). ``caption``: the short column heading
    the report prints. ``tolerance``: ``(rel, abs)``, how far the median of a directed metric
    may move before ``compare`` flags it (``|new − base| > abs + rel·|base|``); None: the
    one in bench/gate/compare.py ``TOLERANCES`` (recorded in run.json either way). ``trials``: for
    a directed metric that counts (unit ``""``) or shares (unit ``"fraction"``) the outcomes of
    ``n`` independent trials that depend on the wall clock (a time budget per IK target), the
    metric column of the same row that holds ``n``: ``compare`` then judges its change as a
    change of a binomial proportion (Fisher's exact test, false-discovery rate controlled over
    all such tests) instead of against a fixed tolerance."""

    name: str
    unit: str = ""
    direction: str = ""
    caption: str = ""
    tolerance: tuple[float, float] | None = None
    trials: str = ""

    def __post_init__(self) -> None:
        if self.tolerance is not None:
            object.__setattr__(self, "tolerance", tuple(float(x) for x in self.tolerance))
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", self.name):
            raise ValueError(f"metric name {self.name!r} is not an identifier")
        if self.direction not in DIRECTIONS:
            raise ValueError(
                f"metric {self.name}: direction {self.direction!r} not one of lower, higher, ''"
            )
        if self.trials and not (self.direction and self.unit in ("", "fraction")):
            raise ValueError(
                f"metric {self.name}: trials are for a directed count or fraction metric"
            )


#: The QP-time columns of a family whose methods call a QP backend inside the solve: the
#: solver's own time and the whole backend call, summed over the solve (bench/backends/qp.py).
QP_TIMES = (
    Metric("qp_solver_time_s", "s", "", "QP solver time"),
    Metric("qp_call_time_s", "s", "", "QP call time"),
)


@dataclass(frozen=True)
class ExtraTable:
    """A tidy table a family writes beside its CSV, one row per item of a case (e.g. per IK
    target), the case key prepended. When ``problem`` and ``time`` name two of its columns,
    the report's performance profile takes one problem per (instance, ``problem`` value) with
    the time in column ``time`` (seconds), instead of one problem per instance."""

    name: str
    columns: tuple[str, ...]
    caption: str = ""
    problem: str = ""
    time: str = ""


@dataclass(frozen=True)
class ExtraBackend:
    """A backend a family brings (a peer library, a compiled path, toppra's wrappers):
    ``probe() -> (available, version, reason)``, called once when the table is built."""

    name: str
    kind: str
    probe: Callable[[], tuple[bool, str, str]]


#: backend tokens that stand for every backend of a kind
BACKEND_KINDS = ("qp", "nlp")


@dataclass(kw_only=True)
class Method:
    """An algorithm of a family and the backends it accepts (declared by keyword).

    ``backends`` are backend names or kinds (``"qp"``: every QP backend, ``"nlp"``); the
    default, ``("numpy",)``, is a closed form that needs no solver. ``default_backend`` may be
    left out when ``backends`` names exactly one backend (not a kind): it is that one."""

    name: str
    prepare: Callable[[Ctx], Callable[[], Any]]
    backends: tuple[str, ...] = ("numpy",)
    default_backend: str = ""
    doc: str = ""
    params: tuple[Param, ...] = ()
    peer: bool = False  # a peer library's method (a reference row)
    requires: tuple[str, ...] = ()  # importable modules it needs; missing -> status "skipped"
    # why ``solve()`` cannot be called several times back to back from the same state (a
    # solver keeps state between calls that cannot be reset): the harness then times single
    # calls (bench/case.py); "" = re-entrant, the contract every method should meet
    single_shot: str = ""

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z_]\w*", self.name):
            raise ValueError(f"method name {self.name!r} is not an identifier")
        if not self.default_backend:
            if len(self.backends) != 1 or self.backends[0] in BACKEND_KINDS:
                raise ValueError(f"method {self.name}: give default_backend for {self.backends}")
            self.default_backend = self.backends[0]


@dataclass(kw_only=True)
class Family:
    """A problem family, declared by keyword in its ``family.py``.

    ``methods`` and ``tables`` are given as sequences and kept as dicts by name; ``report`` is
    the dotted path of the module whose ``section(ctx)`` draws the family's report section
    (resolved by the report only, lazily; it must import no solver)."""

    name: str
    doc: str
    params: tuple[Param, ...]  # instance parameters (types, defaults, docs)
    build: Callable[[dict], Any]  # resolved params -> instance object
    methods: dict[str, Method]
    evaluate: Callable[[Ctx, Any], Outcome]
    metrics: tuple[Metric, ...]  # metric columns, in order, after COMMON_COLUMNS
    instances: dict[str, dict]  # built-in instance name -> parameter overrides
    suites: dict[str, list[dict]] = field(default_factory=dict)  # "quick"/"nightly" -> selections
    validate: Callable[[dict], None] | None = None  # raise ValueError for impossible parameters
    tables: dict[str, ExtraTable] = field(default_factory=dict)
    report: str = ""  # "problems.<family>.report": the family's report section
    # The family's question, answered first by the report's headline: its primary quality
    # metric (a declared metric with a direction) ...
    primary: str = ""
    # ... and what its two verdicts mean here (documented in evaluate, recorded in run.json)
    solved_doc: str = ""
    meets_task_doc: str = ""
    extra_backends: tuple[ExtraBackend, ...] = ()
    # one line of what a resolved instance applies beyond its parameters (min_time: the
    # limits in force), printed by ``trajbench list instances``
    describe: Callable[[dict], str] | None = None
    # the family's generator of held-out instances: ``generate(rng, robot) -> params``, one
    # instance's parameters (every family parameter explicit, TOML-serialisable) drawn from
    # the numpy Generator ``rng`` for ``robot`` (a robot name or definition); it raises
    # ValueError with the reason when the robot cannot run the family
    generate: Callable[[np.random.Generator, Any], dict] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.methods, dict):
            self.methods = {m.name: m for m in self.methods}
        if not isinstance(self.tables, dict):
            self.tables = {t.name: t for t in self.tables}
        names = [m.name for m in self.metrics]
        if self.primary and self.primary not in names:
            raise ValueError(f"family {self.name}: primary metric {self.primary!r} is not declared")
        dup = {n for n in names if names.count(n) > 1} | (set(names) & set(COMMON_COLUMNS))
        if dup:
            raise ValueError(
                f"family {self.name}: metric columns {sorted(dup)} repeat or shadow the common "
                "columns"
            )

    @property
    def metric_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.metrics)

    def resolve_params(self, overrides: dict, where: str) -> dict:
        """Defaults overlaid with ``overrides``, every value type-checked (InputError if bad)."""
        known = {p.name: p for p in self.params}
        for k in overrides:
            if k not in known:
                raise InputError(
                    f"{where}: "
                    + unknown_message("parameter", k, list(known), where=f"family {self.name}")
                )
        out = {}
        for name, p in known.items():
            v = overrides.get(name, p.default)
            out[name] = None if v is None else p.check(v, where)
        if self.validate is not None:
            try:
                self.validate(out)
            except InputError:
                raise
            except ValueError as e:
                raise InputError(f"{where}: {e}") from None
        return out


@dataclass
class Ctx:
    """Everything a method or an evaluation sees of its case."""

    family: Family
    instance_name: str
    instance: Any
    params: dict  # resolved instance parameters
    method: Method
    method_params: dict  # resolved method parameters
    backend: str
    settings: str
    time_limit: float | None = None
    repeat: int = 0


# ---------------------------------------------------------------- method specs "dls(k=0.05)"

_SPEC = re.compile(r"^\s*([A-Za-z_][\w]*)\s*(?:\((.*)\))?\s*$")
#: the sweep shorthand: alternatives of one parameter's value, ``qp_tube(k_w=10|100|1000)``
SWEEP = "|"


def split_specs(text: str) -> list[str]:
    """``"qp_tube(k_w=10,tube=0.9),dls"`` -> ``["qp_tube(k_w=10,tube=0.9)", "dls"]``: split at
    the commas outside parentheses and brackets (a list of specs as the CLI, the API and a
    suite file take it); blanks dropped."""
    out, depth, cur = [], 0, []
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth = max(0, depth - 1)
        if ch == "," and depth == 0:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur))
    return [t.strip() for t in out if t.strip()]


def expand_sweep(spec: str) -> list[str]:
    """A spec whose values list alternatives, ``qp_tube(k_w=10|100,tube=0.5|0.9)``, as the
    specs of every combination in order (the last parameter varying fastest):
    ``qp_tube(k_w=10,tube=0.5)``, ``qp_tube(k_w=10,tube=0.9)``, ...; any other spec as itself.
    Malformed text is left to :func:`parse_method_spec` to refuse."""
    m = _SPEC.match(spec)
    if not m or not m.group(2) or SWEEP not in m.group(2):
        return [spec.strip()]
    name, parts = m.group(1), split_specs(m.group(2))
    combos: list[list[str]] = [[]]
    for part in parts:
        k, eq, v = part.partition("=")
        alts = [a.strip() for a in v.split(SWEEP)] if eq else [part]
        if eq and not all(alts):
            raise InputError(
                f"malformed sweep '{spec}': '{part}' has an empty alternative "
                f"(write {k.strip()}=A{SWEEP}B{SWEEP}C)"
            )
        combos = [c + [f"{k.strip()}={a}" if eq else a] for c in combos for a in alts]
    return [f"{name}({','.join(c)})" for c in combos]


def method_specs(values: str | list[str] | tuple[str, ...]) -> list[str]:
    """Method specs as the user gives them — one string or several, comma-separated, sweeps
    included — as the list of single specs they stand for, duplicates dropped."""
    items = [values] if isinstance(values, str) else list(values)
    out: list[str] = []
    for text in items:
        for spec in split_specs(text):
            out += expand_sweep(spec)
    return list(dict.fromkeys(out))


def parse_method_spec(spec: str) -> tuple[str, dict[str, str]]:
    """``"lm(schedule=chan,lam=0.1)"`` -> ``("lm", {"schedule": "chan", "lam": "0.1"})``."""
    m = _SPEC.match(spec)
    if not m:
        raise InputError(f"malformed method '{spec}': expected NAME or NAME(key=value,...)")
    name, body = m.group(1), m.group(2)
    kw: dict[str, str] = {}
    if body and body.strip():
        for part in split_specs(body):
            if "=" not in part:
                raise InputError(f"malformed method '{spec}': '{part.strip()}' is not key=value")
            k, v = part.split("=", 1)
            if SWEEP in v:
                raise InputError(
                    f"method '{spec}': '{part.strip()}' is a sweep; give it where a list of "
                    "methods is taken (--method, methods = [...]), which runs each value"
                )
            kw[k.strip()] = v.strip()
    return name, kw


def _coerce_text(p: Param, text: str) -> Any:
    if p.type == "int":
        return int(text)
    if p.type == "float":
        return float(text)
    if p.type == "bool":
        if text.lower() in ("true", "1", "yes"):
            return True
        if text.lower() in ("false", "0", "no"):
            return False
        raise ValueError
    return text


def param_summary(method: Method) -> str:
    """``"k (float, default 0.05)"``: the parameters a method accepts, for error messages."""
    if not method.params:
        return "none"
    return ", ".join(f"{p.name} ({p.type}, default {_fmt(p.default)})" for p in method.params)


def resolve_method(family: Family, spec: str) -> tuple[Method, dict, str]:
    """Method object, resolved parameters and the label of the ``method`` column.

    The spec is resolved in ``family``: two families may hold methods of one name with other
    parameters (ik_tracking's ``dls`` takes ``k``, ik_targets' takes ``lam``), and every error
    names the family and the parameters its method accepts. The label states every parameter
    the spec gives, at its default value too, keys sorted (``qp_tube(k_w=1000)``; a plain name
    stays plain): a sweep's rows say what they ran. Run folders made before labels stated
    default values wrote the method without them; :func:`match_label` reads both alike."""
    name, kw = parse_method_spec(spec)
    if name not in family.methods:
        raise InputError(
            unknown_message("method", name, list(family.methods), where=f"family {family.name}")
        )
    method = family.methods[name]
    where = f"family {family.name}: method {name}"
    known = {p.name: p for p in method.params}
    params = {p.name: p.default for p in method.params}
    given = {}
    for k, text in kw.items():
        if k not in known:
            if not known:
                raise InputError(f"{where}: unknown parameter '{k}'; it takes none")
            hint = did_you_mean(k, known)
            raise InputError(
                f"{where}: unknown parameter '{k}'"
                + (hint if hint != ";" else ";")
                + f" accepted: {param_summary(method)}"
            )
        try:
            v = _coerce_text(known[k], text)
        except ValueError:
            raise InputError(
                f"{where}: parameter '{k}' must be {known[k]._describe()}, got {text!r}"
            ) from None
        params[k] = known[k].check(v, where)
        given[k] = params[k]
    label = name
    if given:
        label += "(" + ",".join(f"{k}={_fmt(given[k])}" for k in sorted(given)) + ")"
    return method, params, label


def method_defaults(family: Family) -> dict[str, dict[str, str]]:
    """Every method's parameter defaults as a label writes them (run.json records them, so
    that :func:`match_label` can read a run's labels without the family's code)."""
    return {
        m.name: {p.name: _fmt(p.default) for p in m.params}
        for m in family.methods.values()
        if m.params
    }


def match_label(label: str, defaults: dict[str, dict[str, str]] | None = None) -> str:
    """The form in which labels of different runs are matched (``compare``, the history):
    the label with the parameters stated at their default value left out
    (``qp_tube(k_w=1000)`` -> ``qp_tube`` when 1000 is k_w's default), the rest sorted. Labels
    of runs made before labels stated default values are already in this form. ``defaults``:
    :func:`method_defaults` of the family (None or a method it lacks: the label as given)."""
    try:
        name, kw = parse_method_spec(label)
    except InputError:
        return label
    dflt = (defaults or {}).get(name, {})
    kept = {k: v for k, v in kw.items() if dflt.get(k) != v}
    if not kept:
        return name
    return f"{name}(" + ",".join(f"{k}={kept[k]}" for k in sorted(kept)) + ")"


def align_labels(base: dict[tuple, Any], new: dict[tuple, Any], defaults: dict) -> dict:
    """``base`` (case key (family, instance, method, backend, settings) -> anything) with the
    method of each key that ``new`` lacks renamed to the label of ``new``'s one case that
    :func:`match_label` reads alike (``qp_tube`` of a run made before labels stated default
    values -> ``qp_tube(k_w=1000)``), so that two runs match case by case. ``defaults``:
    family -> :func:`method_defaults` (run.json's ``method_params`` of the newer run)."""

    def canon(k: tuple) -> tuple:
        return (k[0], k[1], match_label(k[2], defaults.get(k[0])), *k[3:])

    spare: dict[tuple, list[tuple]] = {}
    for k in new:
        if k not in base:
            spare.setdefault(canon(k), []).append(k)
    out = {}
    for k, v in base.items():
        if k not in new and len(spare.get(canon(k), [])) == 1:
            k = spare.pop(canon(k))[0]
        out[k] = v
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


# ---------------------------------------------------------------- loading the families

TEST_FAMILY = Path(__file__).resolve().parents[1] / "tests" / "testqp_family.py"
_FAMILIES: dict[str, Family] | None = None


def test_fixtures_enabled() -> bool:
    """``TRAJBENCH_TEST_BACKENDS=1``: the fault-injecting ``test:*`` QP backends and the
    harness's own test family (tests/testqp_family.py) join the registry."""
    return os.environ.get("TRAJBENCH_TEST_BACKENDS", "") not in ("", "0")


def _load_entry(entry: str) -> Family:
    """``"module:attribute"`` -> the Family object it names (the form of an entry point)."""
    mod, _, attr = entry.partition(":")
    return getattr(importlib.import_module(mod), attr or "FAMILY")


def _load_test_family() -> Family:
    if not TEST_FAMILY.is_file():
        raise InputError(
            f"TRAJBENCH_TEST_BACKENDS=1 needs the test family {TEST_FAMILY} (a source checkout)"
        )
    name = "trajbench_testqp_family"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, TEST_FAMILY)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name].FAMILY


def families() -> dict[str, Family]:
    """Every registered family, by name (loads problems.FAMILIES once)."""
    global _FAMILIES
    if _FAMILIES is None:
        import problems

        found: dict[str, Family] = {}
        for entry in problems.FAMILIES:
            fam = _load_entry(entry)
            found[fam.name] = fam
        for p in plugin_families():  # installed plugins (entry points), after ours
            if p.available and p.obj.name not in found:
                found[p.obj.name] = p.obj
        _FAMILIES = found
    if test_fixtures_enabled():
        if "testqp" not in _FAMILIES:
            fam = _load_test_family()
            _FAMILIES = {**_FAMILIES, fam.name: fam}
    elif "testqp" in _FAMILIES:  # the variable was unset after the test family joined
        _FAMILIES = {k: v for k, v in _FAMILIES.items() if k != "testqp"}
    return _FAMILIES


def report_entry(family: str) -> str | None:
    """The report entry (``"module[:function]"``, "" for none) of the family this installation
    registers under the name ``family``, or None when it registers no such family.

    A built-in family's entry comes from ``problems.REPORTS`` (no family module is imported);
    an installed plugin family's from its registration, the ``trajbench.families`` entry
    point of that name (that one entry point is loaded, no other, and its Family must carry
    the name); the harness's test family from its file when the test fixtures are on. Never
    from a run folder: a run.json record names a family, and the installation says what draws
    it."""
    from importlib.metadata import entry_points

    import problems

    if family in problems.REPORTS:
        return problems.REPORTS[family]
    if family == "testqp":
        return _load_test_family().report if test_fixtures_enabled() else None
    for ep in entry_points(group="trajbench.families"):
        if ep.name != family:
            continue
        try:
            obj = ep.load()
        except Exception:  # noqa: BLE001 - a broken plugin draws no section
            return None
        return obj.report if isinstance(obj, Family) and obj.name == family else None
    return None


def plugin_families() -> list:
    """The ``trajbench.families`` entry points (problems/robots/plugins.py ``Plugin``s); one
    whose object is not a :class:`Family` is unavailable, with the reason."""
    from problems.robots.plugins import Plugin, plugins

    out = []
    for p in plugins("trajbench.families"):
        if p.available and not isinstance(p.obj, Family):
            why = f"{p.value} is a {type(p.obj).__name__}, not a trajbench Family"
            p = Plugin(p.group, p.name, p.value, p.package, p.version, None, why)
        out.append(p)
    return out


def get_family(name: str) -> Family:
    fams = families()
    if name not in fams:
        raise InputError(unknown_message("family", name, list(fams)))
    return fams[name]
