"""The run folder: family CSVs appended and flushed per case, series files, run.json.

A row is written with one ``write`` of a complete line and flushed, so a killed run loses at most
the cases in flight; on ``--resume`` a torn last line is cut off and completed rows are skipped.

``run.json`` describes the run's families (:func:`describe_family` writes, :func:`family_records`
reads): per family its metric columns (unit, direction, caption), methods and peers, extra
tables, report entry and every instance's resolved parameters — so that the report and
``compare`` never need the family's code (docs/architecture.md, "The run folder").
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .registry import (
    COMMON_COLUMNS,
    ExtraTable,
    Family,
    Metric,
    TrajbenchError,
    families,
    method_defaults,
)

KEY_COLUMNS = ("family", "instance", "method", "backend", "settings")
TABLE_KEY = ("run_id", "family", "instance", "method", "backend", "settings", "repeat")


class OutputError(TrajbenchError):
    """The output folder cannot be written (the CLI exits 2 with the message)."""


# ---------------------------------------------------------------- run.json: the families


def describe_family(fam: Family, instances: dict[str, dict]) -> dict[str, Any]:
    """The family's record in run.json: metric columns (unit, direction, caption), its methods
    and which are peers, extra tables, report entry, and the resolved parameters of the
    instances of this run (name -> parameters)."""
    return {
        "doc": " ".join(fam.doc.split()),
        "metrics": [
            {"name": m.name, "unit": m.unit, "direction": m.direction, "caption": m.caption}
            | ({"tolerance": list(m.tolerance)} if m.tolerance else {})
            | ({"trials": m.trials} if m.trials else {})
            for m in fam.metrics
        ],
        "methods": list(fam.methods),
        # each method's parameter defaults as labels write them (bench.registry.match_label)
        "method_params": method_defaults(fam),
        "peers": [m.name for m in fam.methods.values() if m.peer],
        "tables": {
            t.name: {
                "columns": list(t.columns),
                "caption": t.caption,
                "problem": t.problem,
                "time": t.time,
            }
            for t in fam.tables.values()
        },
        "report": fam.report,
        "primary": fam.primary,
        "verdicts": {"solved": fam.solved_doc, "meets_task": fam.meets_task_doc},
        "instances": instances,
    }


@dataclass(frozen=True)
class FamilyRecord:
    """A family as its run.json record describes it (what :func:`describe_family` wrote)."""

    name: str
    doc: str
    metrics: tuple[Metric, ...]
    methods: tuple[str, ...]
    peers: frozenset[str]
    tables: dict[str, ExtraTable]
    report: str
    instances: dict[str, dict]
    primary: str = ""
    verdicts: dict[str, str] = field(default_factory=dict)  # "solved"/"meets_task" -> meaning
    # method -> {parameter: default as a label writes it} ({} in runs made before issue 28)
    method_params: dict[str, dict[str, str]] = field(default_factory=dict)

    def metric(self, name: str) -> Metric | None:
        return next((m for m in self.metrics if m.name == name), None)

    def is_peer(self, method: str) -> bool:
        """Is the method (a label such as ``pink(secondary=posture)``) a peer's?"""
        return method.split("(", 1)[0] in self.peers


def family_records(meta: dict) -> dict[str, FamilyRecord]:
    """The families a run.json describes, in its order ({} for a run folder made before
    run.json recorded them, or a malformed record, which is left out)."""
    out: dict[str, FamilyRecord] = {}
    fams = meta.get("families")
    if not isinstance(fams, dict):
        return out
    for name, d in fams.items():
        try:
            out[name] = FamilyRecord(
                name=str(name),
                doc=str(d.get("doc", "")),
                metrics=tuple(Metric(**m) for m in d.get("metrics", [])),
                methods=tuple(d.get("methods", [])),
                peers=frozenset(d.get("peers", [])),
                tables={
                    t: ExtraTable(
                        t,
                        tuple(r.get("columns", [])),
                        r.get("caption", ""),
                        r.get("problem", ""),
                        r.get("time", ""),
                    )
                    for t, r in (d.get("tables") or {}).items()
                },
                report=str(d.get("report") or ""),
                instances=dict(d.get("instances") or {}),
                primary=str(d.get("primary") or ""),
                verdicts={str(k): str(v) for k, v in (d.get("verdicts") or {}).items()},
                method_params={
                    str(m): {str(k): str(v) for k, v in ps.items()}
                    for m, ps in (d.get("method_params") or {}).items()
                },
            )
        except (AttributeError, TypeError, ValueError):
            continue
    return out


# ---------------------------------------------------------------- CSVs


def family_columns(family: str) -> list[str]:
    return list(COMMON_COLUMNS) + list(families()[family].metric_names)


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return "" if math.isnan(v) else repr(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def _line(values: list) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_fmt(v) for v in values])
    return buf.getvalue()


def _cut_torn_tail(path: Path) -> None:
    """Drop a last line without its newline (a write interrupted by a kill)."""
    if not path.exists() or path.stat().st_size == 0:
        return
    data = path.read_bytes()
    if not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


def case_id(key: tuple, repeat: int | None = None) -> str:
    s = "__".join(key[1:]) + ("" if repeat is None else f"__r{repeat}")
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", s)[:180]


class RunWriter:
    def __init__(self, out_dir: Path, resume: bool):
        self.dir = Path(out_dir)
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            probe = self.dir / ".write-probe"
            probe.write_text("ok")
            probe.unlink()
        except OSError as e:
            raise OutputError(
                f"cannot write to output folder '{self.dir}': {e.strerror or e}"
            ) from None
        self._files: dict[str, io.TextIOBase] = {}
        self._cols: dict[str, list[str]] = {}
        self.done: set[tuple] = set()
        self.timed_out: dict[tuple, int] = {}  # case key -> first repeat that timed out
        if resume:
            for f in self.dir.glob("*.csv"):
                _cut_torn_tail(f)
            self.done = self._completed()
            self._drop_orphan_table_rows()

    # ---------------------------------------------------------------- resume
    def _completed(self) -> set[tuple]:
        done = set()
        for fam in families():
            p = self.dir / f"{fam}.csv"
            if not p.exists():
                continue
            with p.open(newline="") as fh:
                for row in csv.DictReader(fh):
                    key = tuple(row[c] for c in KEY_COLUMNS)
                    done.add((key, int(row["repeat"])))
                    if row["status"] == "timeout":
                        self.timed_out.setdefault(key, int(row["repeat"]))
        return done

    def _drop_orphan_table_rows(self) -> None:
        """Extra-table rows of a case whose main row never landed would duplicate on resume."""
        for fam in families().values():
            for t in fam.tables:
                p = self.dir / f"{t}.csv"
                if not p.exists():
                    continue
                with p.open(newline="") as fh:
                    rows = list(csv.reader(fh))
                if not rows:
                    continue
                hdr, body = rows[0], rows[1:]
                idx = [hdr.index(c) for c in KEY_COLUMNS]
                rep = hdr.index("repeat")
                keep = [r for r in body if (tuple(r[i] for i in idx), int(r[rep])) in self.done]
                with p.open("w", newline="") as fh:
                    csv.writer(fh, lineterminator="\n").writerows([hdr] + keep)

    # ---------------------------------------------------------------- writing
    def _open(self, name: str, cols: list[str]):
        if name not in self._files:
            p = self.dir / f"{name}.csv"
            new = not p.exists() or p.stat().st_size == 0
            try:
                fh = p.open("a", newline="")
                if new:
                    try:
                        fh.write(_line(cols))
                        fh.flush()
                    except OSError:
                        os.ftruncate(fh.fileno(), 0)  # no torn header either
                        raise
                else:
                    with p.open(newline="") as r:
                        cols = next(csv.reader(r))
            except OSError as e:
                raise OutputError(f"cannot write '{p}': {e.strerror or e}") from None
            self._files[name] = fh
            self._cols[name] = cols
        return self._files[name], self._cols[name]

    def write(self, result) -> None:
        """Append one case × repeat: extra-table rows, series file, then the main row."""
        row = result.row
        fam = row["family"]
        key = tuple(str(row[c]) for c in KEY_COLUMNS)
        for tname, rows in (result.tables or {}).items():
            if not rows:
                continue
            decl = families()[fam].tables.get(tname)
            tcols = list(TABLE_KEY) + list(decl.columns if decl else rows[0].keys())
            fh, cols = self._open(tname, tcols)
            base = {c: row[c] for c in TABLE_KEY}
            self._emit(fh, "".join(_line([{**base, **r}.get(c) for c in cols]) for r in rows))
        if result.series:
            self.save_series(key, result.series)
        fh, cols = self._open(fam, family_columns(fam))
        self._emit(fh, _line([row.get(c) for c in cols]))
        self.done.add((key, int(row["repeat"])))

    def _emit(self, fh, text: str) -> None:
        """Append complete lines with unbuffered writes; on failure (disk full, EFBIG) cut the
        file back to where it was, so no partial row is ever left behind."""
        fd = fh.fileno()
        view = memoryview(text.encode(fh.encoding or "utf-8"))
        before = os.lseek(fd, 0, os.SEEK_END)
        try:
            while view:
                view = view[os.write(fd, view) :]
        except OSError as e:
            try:
                os.ftruncate(fd, before)
            except OSError:
                pass
            raise OutputError(f"cannot write to '{self.dir}': {e.strerror or e}") from None

    def save_series(self, key: tuple, series: dict) -> None:
        d = self.dir / "series" / key[0]
        d.mkdir(parents=True, exist_ok=True)
        arrays = {k.replace("/", "__"): np.asarray(v) for k, v in series.items()}
        meta = dict(zip(KEY_COLUMNS, key))
        tmp = d / (case_id(key) + ".tmp.npz")
        np.savez_compressed(tmp, _meta=np.array(json.dumps(meta)), **arrays)
        os.replace(tmp, d / (case_id(key) + ".npz"))

    def close(self) -> None:
        for fh in self._files.values():
            try:
                fh.close()
            except OSError:  # a header whose write already failed (reported as OutputError)
                pass
        self._files.clear()


def load_series(run_dir: Path, family: str) -> list[tuple[dict, dict]]:
    """Every saved series of a family: [(key dict, {series key: array})]."""
    out = []
    for p in sorted((Path(run_dir) / "series" / family).glob("*.npz")):
        if p.name.endswith(".tmp.npz"):
            continue
        with np.load(p, allow_pickle=False) as z:
            meta = json.loads(str(z["_meta"]))
            data = {k.replace("__", "/"): z[k] for k in z.files if k != "_meta"}
        out.append((meta, data))
    return out


def write_json(path: Path, data: dict) -> None:
    tmp = Path(str(path) + ".tmp")
    try:
        tmp.write_text(json.dumps(data, indent=2, default=str))
        os.replace(tmp, path)
    except OSError as e:
        raise OutputError(f"cannot write '{path}': {e.strerror or e}") from None


#: the common columns of run folders written before the verdict, batch, CPU-time and memory
#: columns existed: such a folder still opens (compare, report, the API), its missing columns
#: read as empty, so no earlier run — a nightly's history included — is lost to an upgrade
OLDER_COMMON_COLUMNS = tuple(
    c
    for c in COMMON_COLUMNS
    if c
    not in (
        "solved",
        "meets_task",
        "batch",
        "solve_cpu_s",
        "peak_rss_mb",
        "solve_proc_cpu_s",
        "worker",
    )
)


#: the common columns of run folders written before ``worker`` existed
BEFORE_WORKER_COLUMNS = tuple(c for c in COMMON_COLUMNS if c != "worker")
#: the common columns of run folders written before ``solve_proc_cpu_s`` existed
PREVIOUS_COMMON_COLUMNS = tuple(c for c in BEFORE_WORKER_COLUMNS if c != "solve_proc_cpu_s")


def _older_common(header: list[str]) -> bool:
    return any(
        tuple(header[: len(cols)]) == cols
        for cols in (BEFORE_WORKER_COLUMNS, PREVIOUS_COMMON_COLUMNS, OLDER_COMMON_COLUMNS)
    )


def complete_common_columns(df):
    """``df`` (a family CSV read with pandas) with every common column: those an older run
    folder lacks are added, empty (text "" for the verdicts, NaN for numbers), after the
    others, so no reader has to know which version wrote the folder."""
    import numpy as np

    for c in COMMON_COLUMNS:
        if c not in df.columns:
            df[c] = "" if c in ("solved", "meets_task") else np.nan
    return df


def table_name(p: Path) -> str:
    """The table a CSV holds: ``ik_targets_detail`` for ``ik_targets_detail.csv`` and for the
    ``.csv.gz`` that ``--keep`` leaves of it in an older nightly's folder."""
    name = Path(p).name
    for ext in (".csv.gz", ".csv"):
        if name.endswith(ext):
            return name[: -len(ext)]
    return Path(p).stem


def open_run_folder(
    run_dir, require_meta: bool = True
) -> tuple[Path, dict, list[Path], list[Path]]:
    """Check a run folder (InputError with one sentence if it is not one).

    Returns (folder, run.json as a dict ({} when absent and not required), the family CSVs (those
    with the common columns), the extra tables (those with the case key columns)).
    """
    from .registry import InputError

    d = Path(run_dir)
    if not d.exists():
        raise InputError(f"run folder '{d}' does not exist")
    if not d.is_dir():
        raise InputError(
            f"'{d}' is not a folder; give a run folder (it holds run.json and <family>.csv)"
        )
    mp = d / "run.json"
    meta: dict = {}
    if mp.is_file():
        try:
            meta = json.loads(mp.read_text())
            if not isinstance(meta, dict):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as e:
            raise InputError(f"'{mp}' is not readable JSON ({' '.join(str(e).split())})") from None
    elif require_meta:
        raise InputError(f"'{d}' is not a run folder: it has no run.json")
    main, extra = [], []
    for p in sorted([*d.glob("*.csv"), *d.glob("*.csv.gz")]):
        try:
            with gzip.open(p, "rt") if p.suffix == ".gz" else p.open() as fh:
                header = fh.readline().strip().split(",")
        except (OSError, EOFError):
            continue
        if tuple(header[: len(COMMON_COLUMNS)]) == tuple(COMMON_COLUMNS) or _older_common(header):
            main.append(p)
        elif all(c in header for c in KEY_COLUMNS):
            extra.append(p)
    if not main and (require_meta or not meta):
        raise InputError(f"'{d}' is not a run folder: no <family>.csv with the trajbench columns")
    return d, meta, main, extra


# ---------------------------------------------------------------- the job list (jobs.json)

JOBS_FORMAT = "trajbench-jobs"
JOBS_VERSION = 1
#: one entry per case: its key, time limit, the repeats to run and those that save series
_CASE_FIELDS = {
    "family": str,
    "instance": str,
    "method": str,
    "backend": str,
    "settings": str,
    "time_limit": (int, float, type(None)),
    "repeats": list,
    "series": list,
}


def write_jobs(path: Path, jobs: list) -> None:
    """The run's case × repeat list as JSON, one entry per case and the instances' resolved
    parameters once (``--resume`` reads it back with :func:`read_jobs`; plain data: nothing
    in a run folder runs code when it is read)."""
    from .case import thaw

    instances: dict[str, dict[str, dict]] = {}
    cases: dict[tuple, dict] = {}
    for j in jobs:
        instances.setdefault(j.family, {})[j.instance] = {k: thaw(v) for k, v in j.params}
        c = cases.setdefault(
            (j.key, j.time_limit),
            {
                "family": j.family,
                "instance": j.instance,
                "method": j.method,
                "backend": j.backend,
                "settings": j.settings,
                "time_limit": j.time_limit,
                "repeats": [],
                "series": [],
            },
        )
        c["repeats"].append(j.repeat)
        if j.series:
            c["series"].append(j.repeat)
    data = {
        "format": JOBS_FORMAT,
        "version": JOBS_VERSION,
        "instances": instances,
        "cases": list(cases.values()),
    }
    tmp = Path(str(path) + ".tmp")
    try:
        tmp.write_text(json.dumps(data, separators=(",", ":")))
        os.replace(tmp, path)
    except OSError as e:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise OutputError(f"cannot write '{path}': {e.strerror or e}") from None


def read_jobs(path: Path, meta: dict) -> list:
    """The job list of a run folder, every entry checked against the registry and against
    run.json's instance records; InputError with one sentence for anything else (a folder
    copied from elsewhere may have been edited: it is data, checked, never executed)."""
    from . import backends as bk
    from .case import CaseSpec, params_key
    from .registry import InputError, get_family, resolve_method
    from .settings import PRESETS

    def bad(why: str) -> InputError:
        return InputError(f"--resume: '{path}' is not a valid trajbench job list: {why}")

    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise bad(f"not readable JSON ({' '.join(str(e).split())[:120]})") from None
    if (
        not isinstance(data, dict)
        or data.get("format") != JOBS_FORMAT
        or not isinstance(data.get("cases"), list)
        or not isinstance(data.get("instances"), dict)
    ):
        raise bad(f'expected an object with "format": "{JOBS_FORMAT}", "instances" and "cases"')
    if data.get("version") != JOBS_VERSION:
        raise bad(f"version {data.get('version')!r}, this trajbench reads {JOBS_VERSION}")
    recorded = {f: r.instances for f, r in family_records(meta).items()}
    known_backends = {b.name for b in bk.backend_table()}
    resolved: dict[tuple[str, str], tuple] = {}
    jobs, seen = [], set()
    for i, c in enumerate(data["cases"]):
        where = f"case {i + 1}"
        if not isinstance(c, dict) or set(c) != set(_CASE_FIELDS):
            raise bad(f"{where} must have exactly the keys {', '.join(_CASE_FIELDS)}")
        for k, kind in _CASE_FIELDS.items():
            if not isinstance(c[k], kind) or isinstance(c[k], bool):
                raise bad(f"{where}: '{k}' has the wrong type ({type(c[k]).__name__})")
        reps, series = c["repeats"], c["series"]
        if not reps or not all(type(r) is int and r >= 0 for r in reps + series):
            raise bad(f"{where}: 'repeats' must list repeat numbers (integers >= 0)")
        if not set(series) <= set(reps):
            raise bad(f"{where}: 'series' names a repeat that is not run")
        tl = c["time_limit"]
        if tl is not None and not (math.isfinite(tl) and tl > 0):
            raise bad(f"{where}: 'time_limit' must be a positive number of seconds")
        fam_name, inst = c["family"], c["instance"]
        try:
            fam = get_family(fam_name)
            resolve_method(fam, c["method"])
            if (fam_name, inst) not in resolved:
                given = data["instances"].get(fam_name, {}).get(inst)
                if not isinstance(given, dict):
                    raise bad(f"{where}: instance '{inst}' has no parameters in \"instances\"")
                params = fam.resolve_params(given, f"instance '{inst}'")
                if params != given:
                    raise bad(f"{where}: the parameters of instance '{inst}' are not resolved")
                rec = recorded.get(fam_name, {}).get(inst)
                if rec != given:
                    raise bad(f"instance '{inst}' differs from its record in run.json")
                resolved[(fam_name, inst)] = params_key(params)
        except InputError as e:
            if str(e).startswith("--resume"):
                raise
            raise bad(str(e)) from None
        if c["backend"] not in known_backends:
            raise bad(f"{where}: unknown backend '{c['backend']}'")
        if c["settings"] not in PRESETS:
            raise bad(f"{where}: unknown settings '{c['settings']}'")
        for r in reps:
            spec = CaseSpec(
                fam_name,
                inst,
                resolved[(fam_name, inst)],
                c["method"],
                c["backend"],
                c["settings"],
                r,
                None if tl is None else float(tl),
                r in series,
            )
            k = (spec.key, r)
            if k in seen:
                raise bad(f"{where}: repeat {r} of this case is listed twice")
            seen.add(k)
            jobs.append(spec)
    if not jobs:
        raise bad("it lists no job")
    return jobs
