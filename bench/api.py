"""The Python API: what the command line does, for notebooks and scripts (the CLI calls it).

    from bench import api
    run = api.run(family="ik_tracking", method=["dls", "qp"], backend="direct:daqp")
    df = run.frame("ik_tracking")           # one row per case × repeat, typed columns
    cmp = api.compare("results/base", run)  # run folders or Run objects
    print(cmp.verdict, len(cmp.changes))

Every filter takes a name, a comma-separated string of names or a list of names (method specs
such as ``dls(k=0.01)`` included). Every error the user can cause raises
:class:`TrajbenchError` (``InputError`` and ``OutputError`` are its kinds) carrying the one
line the CLI prints before exiting 2; nothing has run when the error is bad input.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .export import ExportResult, export_qp_testset
from .registry import COMMON_COLUMNS, InputError, TrajbenchError, method_specs, split_specs
from .results import (
    KEY_COLUMNS,
    SeriesFileError,
    case_id,
    complete_common_columns,
    family_records,
    open_run_folder,
    read_series,
    table_name,
)

__all__ = [
    "Comparison",
    "ExportResult",
    "Run",
    "TrajbenchError",
    "Tuned",
    "compare",
    "export_qp_testset",
    "generate",
    "load",
    "reload_plugins",
    "run",
    "start",
    "tune",
]

#: the common columns' types (the family's metric columns take theirs from run.json)
_STR = ("run_id", *KEY_COLUMNS, "status", "solver_status", "message")
_BOOL = ("success", "solved", "meets_task")
_FILTERS = ("family", "instance", "method", "backend", "settings")


def names(value: str | Iterable[str] | None) -> list[str] | None:
    """A filter as a list of names: ``"a,b"`` and ``["a", "b"]`` alike; a method spec with
    parentheses (``lm(k=0.1,lam=2)``) stays one name, also in a comma-separated string
    (``"qp_tube(k_w=10,tube=0.9),dls"`` is two)."""
    if value is None:
        return None
    items = [value] if isinstance(value, str) else list(value)
    out: list[str] = []
    for s in items:
        if not isinstance(s, str):
            raise InputError(f"a filter holds names (strings), got {s!r}")
        out += split_specs(s)
    return out or None


def _argv(filters: dict, opts: dict) -> list[str]:
    """The ``trajbench run`` command line with the same meaning (recorded in run.json)."""
    argv = ["run"]
    if opts["suite"] is not None:
        argv += ["--suite", str(opts["suite"])]
    for k in _FILTERS:
        v = filters[k]
        if v:
            argv += (
                [x for n in v for x in (f"--{k}", n)]
                if any("(" in n for n in v)
                else [f"--{k}", ",".join(v)]
            )
    for k, flag in (("repeat", "--repeat"), ("timeout", "--timeout")):
        if filters[k] is not None:
            argv += [flag, str(filters[k])]
    argv += ["--executor", opts["executor"]]
    for k in ("workers", "scheduler", "run_id"):
        if opts[k] is not None:
            argv += [f"--{k.replace('_', '-')}", str(opts[k])]
    argv += ["--out", str(opts["out"])]
    if opts["resume"]:
        argv.append("--resume")
    if not opts["rerun"]:
        argv.append("--no-rerun")
    return argv


def run(
    suite: str | None = None,
    *,
    family: str | Iterable[str] | None = None,
    instance: str | Iterable[str] | None = None,
    method: str | Iterable[str] | None = None,
    backend: str | Iterable[str] | None = None,
    settings: str | Iterable[str] | None = None,
    repeat: int | None = None,
    timeout: float | None = None,
    executor: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | Path = "results",
    run_id: str | None = None,
    resume: bool = False,
    rerun: bool = True,
    report: bool = False,
    argv: list[str] | None = None,
) -> Run:
    """Run a suite (``quick``, ``nightly``, ``all`` or a TOML path; None: ``all`` when a filter
    selects, else ``quick``) narrowed by the filters, exactly as ``trajbench run`` does, and
    return the finished run. ``argv``: the command line to record (default: the equivalent
    ``trajbench run``)."""
    from .run import RunOptions
    from .suites import Filters

    if executor not in ("serial", "process", "dask"):
        raise InputError(f"executor '{executor}' is not one of serial, process, dask")
    flt = {k: names(v) for k, v in zip(_FILTERS, (family, instance, method, backend, settings))}
    flt["method"] = method_specs(flt["method"]) or None if flt["method"] else None  # sweeps
    flt |= {"repeat": repeat, "timeout": timeout}
    opts = dict(
        suite=suite,
        executor=executor,
        workers=workers,
        scheduler=scheduler,
        out=str(out),
        run_id=run_id,
        resume=resume,
        rerun=rerun,
    )
    result = start(RunOptions(filters=Filters(**flt), **opts), argv or _argv(flt, opts))
    if report:
        result.report()
    return result


def generate(
    family: str | Iterable[str] | None = None,
    robot: str | dict | Iterable[str | dict] | None = None,
    *,
    count: int = 1,
    seed: int = 0,
    settings: dict | None = None,
):
    """Generated held-out instances, as ``trajbench generate`` draws them
    (bench/generate.py): ``count`` per family × robot from ``seed`` (family: names, default
    every family with a generator; robot: names or definitions, default the roster;
    settings: parameter values set on every instance of the families that have them). The
    :class:`bench.generate.GeneratedSet` it returns gives ``.toml()`` (a suite file),
    ``.suite()`` (to run), ``.instances`` and ``.skipped`` (with the reasons)."""
    from .generate import generate_set

    robots = [robot] if isinstance(robot, (str, dict)) else robot
    if robots is not None:
        robots = [x for r in robots for x in (names(r) if isinstance(r, str) else [r])]
    return generate_set(names(family), robots, count=count, seed=seed, settings=settings)


def start(opts, argv: list[str]) -> Run:
    """Run ``opts`` (a :class:`bench.run.RunOptions`) to completion, recording ``argv`` as the
    command line: the one path both :func:`run` and the CLI's ``run`` take."""
    import sys

    from .run import start_run

    try:
        run_dir = start_run(opts, argv)
    finally:
        if "bench.runner" in sys.modules:  # workers started for this run end with it
            sys.modules["bench.runner"].discard_prestarted()
    return Run(Path(run_dir))


@dataclass(frozen=True)
class Tuned:
    """A finished tune (bench/tune/): the study folder (its run.json ``study`` holds every
    trial), the tuned suite file and the evaluation run (None with ``evaluate=False``)."""

    study: Run
    suite: Path
    evaluation: Run | None

    @property
    def record(self) -> dict:
        """run.json's ``study``: the split, the budget, per study the space and every trial."""
        return self.study.meta["study"]


def tune(
    family: str,
    *,
    suite: str | None = None,
    instance: str | Iterable[str] | None = None,
    method: str | Iterable[str] | None = None,
    backend: str | Iterable[str] | None = None,
    settings: str | Iterable[str] | None = None,
    trials: int = 30,
    seed: int = 0,
    sampler: str = "auto",
    tune_on: str | None = None,
    evaluate_on: str | None = None,
    timeout: float | None = None,
    repeat: int = 1,
    evaluate: bool = True,
    executor: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    out: str | Path = "results",
    run_id: str | None = None,
    rerun: bool = True,
    argv: list[str] | None = None,
) -> Tuned:
    """Tune every selected method of ``family`` with the same budget of ``trials`` and run the
    tuned parameters beside the defaults, as ``trajbench tune`` does (bench/tune/run.py)."""
    import sys

    from .suites import Filters
    from .tune.run import TuneOptions, tune_run

    flt = Filters(
        family=[family],
        instance=names(instance),
        method=names(method),
        backend=names(backend),
        settings=names(settings),
        timeout=timeout,
    )
    opts = TuneOptions(
        family=family,
        trials=trials,
        seed=seed,
        sampler=sampler,
        suite=suite,
        filters=flt,
        tune_on=tune_on,
        evaluate_on=evaluate_on,
        executor=executor,
        workers=workers,
        scheduler=scheduler,
        out=str(out),
        run_id=run_id,
        evaluate=evaluate,
        repeat=repeat,
        rerun=rerun,
    )
    if argv is None:
        argv = ["tune", "--family", family, "--trials", str(trials), "--seed", str(seed)]
        for k, v in (("suite", suite), ("tune-on", tune_on), ("evaluate-on", evaluate_on)):
            if v is not None:
                argv += [f"--{k}", str(v)]
        for k in ("instance", "method", "backend", "settings"):
            for v in getattr(flt, k) or []:
                argv += [f"--{k}", v]
        argv += ["--executor", executor, "--out", str(out)]
    try:
        res = tune_run(opts, argv)
    finally:
        if "bench.runner" in sys.modules:
            sys.modules["bench.runner"].discard_prestarted()
    ev = Run(res.evaluation_dir) if res.evaluation_dir is not None else None
    return Tuned(Run(res.study_dir), res.suite_file, ev)


def reload_plugins() -> None:
    """Forget every plugin and the registries built from them (a plugin was installed or
    removed in this process's lifetime; the tests put one on the path)."""
    from problems.robots import catalog

    from . import backends as bk
    from . import plugins, registry
    from .backends import nlp, qp

    plugins.clear()
    plugins._BACKENDS = None
    qp._REGISTRY = None
    nlp._INFOS = None
    bk._TABLE = None
    registry._FAMILIES = None
    catalog._load.cache_clear()


def load(run_dir: str | Path) -> Run:
    """An existing run folder (TrajbenchError if it is not one)."""
    r = Run(Path(run_dir))
    r.meta  # noqa: B018 - checks the folder now, not at first use
    return r


def _typed(df: pd.DataFrame, units: dict[str, str]) -> pd.DataFrame:
    """Strings as str ("" when empty), verdicts and ``bool`` metrics as bool (pandas'
    nullable boolean when a value is missing), the common columns as float (NaN missing),
    every other column as float when all its values are numbers, else as str."""
    for c in df.columns:
        col = df[c]
        if c in _STR:
            df[c] = col.fillna("").astype(str)
        elif c in _BOOL or units.get(c) == "bool":
            b = col.map({"True": True, "False": False, "true": True, "false": False})
            df[c] = b.astype(bool) if b.notna().all() else b.astype("boolean")
        elif c == "repeat":
            df[c] = pd.to_numeric(col, errors="coerce").astype("Int64")
        elif c in COMMON_COLUMNS:
            df[c] = pd.to_numeric(col, errors="coerce").astype(float)
        else:  # a metric (text ones too, e.g. synthesis' grashof) or an undeclared column:
            # a number if every value is one, else text ("" when empty)
            num = pd.to_numeric(col, errors="coerce")
            if num.notna().sum() == col.notna().sum():
                df[c] = num.astype(float)
            else:
                df[c] = col.fillna("").astype(str)
    return df


@dataclass(frozen=True)
class Run:
    """A run folder: its metadata, its rows per family, extra tables, series and report."""

    path: Path

    def _open(self):
        return open_run_folder(self.path)

    @property
    def meta(self) -> dict:
        """run.json as a dict."""
        return self._open()[1]

    @property
    def run_id(self) -> str:
        return str(self.meta.get("run_id", self.path.name))

    @property
    def families(self) -> list[str]:
        """The families with rows in this run (their CSVs), in run.json's order."""
        _, meta, csvs, _ = self._open()
        order = list(meta.get("families") or {})
        have = [table_name(p) for p in csvs]
        return [f for f in order if f in have] + [f for f in have if f not in order]

    @property
    def tables(self) -> list[str]:
        """The extra tables of the run (e.g. ``ik_targets_detail``)."""
        return [table_name(p) for p in self._open()[3]]

    def frame(self, family: str) -> pd.DataFrame:
        """That family's rows, one per case × repeat, with typed columns (see :func:`_typed`)."""
        _, meta, csvs, _ = self._open()
        path = next((p for p in csvs if table_name(p) == family), None)
        if path is None:
            raise InputError(
                f"run '{self.path}' has no rows of family '{family}'; it has "
                f"{', '.join(self.families) or 'none'}"
            )
        rec = family_records(meta).get(family)
        units = {m.name: m.unit for m in rec.metrics} if rec else {}
        df = pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[""])
        return _typed(complete_common_columns(df), units)  # an older folder: missing ones empty

    def detail(self, table: str) -> pd.DataFrame:
        """An extra table (``ik_targets_detail``, ...), typed like :meth:`frame`."""
        path = next((p for p in self._open()[3] if table_name(p) == table), None)
        if path is None:
            raise InputError(
                f"run '{self.path}' has no table '{table}'; it has {', '.join(self.tables) or 'none'}"
            )
        return _typed(pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[""]), {})

    def series(self, case) -> dict[str, np.ndarray]:
        """The time series of a case (repeat 0): ``case`` a row of :meth:`frame`, a dict with
        the key columns, or the tuple (family, instance, method, backend, settings)."""
        if isinstance(case, (pd.Series, dict)):
            key = tuple(str(case[c]) for c in KEY_COLUMNS)
        else:
            key = tuple(str(x) for x in case)
        if len(key) != len(KEY_COLUMNS):
            raise InputError(f"a case is ({', '.join(KEY_COLUMNS)}), got {case!r}")
        p = self.path / "series" / key[0] / f"{case_id(key)}.npz"
        if not p.is_file():
            raise InputError(f"run '{self.path}' holds no series of case {'/'.join(key)}")
        try:
            return read_series(p)[1]
        except SeriesFileError as e:
            raise InputError(str(e)) from None

    def report(self, baseline: str | Path | Run | None = None) -> Path:
        """Build ``report/`` (Markdown, HTML, figures, CSV tables, summary.json); returns
        the index.md path."""
        from report.build import build_report

        base = baseline.path if isinstance(baseline, Run) else baseline
        return build_report(self.path, str(base) if base is not None else None)

    def summary(self) -> dict:
        """The report's summary.json (built by :meth:`report`), as a dict."""
        p = self.path / "report" / "summary.json"
        if not p.is_file():
            raise InputError(f"run '{self.path}' has no report yet: call report() first")
        return json.loads(p.read_text())


def _path(r: str | Path | Run) -> Path:
    return r.path if isinstance(r, Run) else Path(r)


@dataclass
class Comparison:
    """Two runs compared (bench/gate/compare.py): the changes, one row each, and the verdict."""

    base: Run
    new: Run
    raw: object  # bench.gate.compare.Comparison

    @property
    def regression(self) -> bool:
        return bool(self.raw.regression)

    @property
    def verdict(self) -> str:
        """``"regression"`` when any change is one (the CLI exits 1), else ``"no regression"``."""
        return "regression" if self.regression else "no regression"

    @property
    def changes(self) -> pd.DataFrame:
        """One row per change: kind, severity, the case key columns, what, base, new, detail."""
        rows = []
        for c in self.raw.to_dict()["changes"]:
            key = c.pop("key", {}) or {}
            rows.append({"kind": c.pop("kind", ""), "severity": c.pop("severity", ""), **key, **c})
        cols = ["kind", "severity", *KEY_COLUMNS, "what", "base", "new", "detail"]
        df = pd.DataFrame(rows)
        return df.reindex(columns=cols + [c for c in df.columns if c not in cols])

    def to_dict(self) -> dict:
        return self.raw.to_dict()

    def markdown(self) -> str:
        """What ``trajbench compare`` prints."""
        return self.raw.to_markdown()


def compare(
    base: str | Path | Run, new: str | Path | Run, history: str | None = None
) -> Comparison:
    """Compare two runs (folders or :class:`Run`), as ``trajbench compare`` does; ``history``:
    the ``--out`` folder of earlier nightlies, to take each case's noise from them."""
    from .gate import compare as cmp

    b, n = _path(base), _path(new)
    if history:
        from .gate.history import noise_for

        raw = cmp.compare_runs(b, n, noise_for(history, cmp.load_run(b), cmp.load_run(n)))
    else:
        raw = cmp.compare_runs(b, n)
    return Comparison(Run(b), Run(n), raw)
