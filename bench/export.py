"""``trajbench export qp-testset``: the QPs our ``qp`` methods solve, as a qpbenchmark test set.

The per-step families (``redundancy``, ``ik_tracking``, ``ik_targets``) solve one small dense
QP per control step or Newton iteration. This module runs a family's ``qp`` method on chosen
instances in this process, on one backend (the one whose answers drive the trajectory, so the
QPs are those a real run meets), records every QP the method hands to the backend (copied at
the call: the methods reuse their buffers), keeps every ``every``-th one, and writes

    DIR/trajbench_qp.py               a qpbenchmark ``ParquetTestSet`` subclass (imports only
                                      qpbenchmark: qpbenchmark's own CLI runs it unchanged)
    DIR/data/trajbench_qp.parquet     the problems in qpbenchmark's ``ProblemList`` layout
    DIR/data/trajbench_qp_meta.csv    problem → family, instance, method, backend, settings,
                                      QP call index within the solve, sizes
    DIR/data/trajbench_qp.json        how the set was made (command, commit, versions)
    DIR/results/                      where qpbenchmark's --results-path can point

Call ``k`` is the k-th QP the method hands to its backend within one solve: in
``ik_tracking`` the control step ``k``; in ``redundancy`` the control step ``k`` until a
step's hard QP fails, after which its slack variant (or a cold retry) takes the next index
and the later steps are shifted by one each; in ``ik_targets`` the Newton iterations of
every target in turn (the metadata does not split them by target). ``ik_targets`` stops a
target's restarts at its time budget, so its exported set can differ from run to run; the
other two families' sets are deterministic.
"""

from __future__ import annotations

import datetime as _dt
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import backends as bk
from .backends.qp import QP
from .registry import Ctx, InputError, get_family, resolve_method

QP_FAMILIES = ("redundancy", "ik_tracking", "ik_targets")
NAME = "trajbench_qp"  # qpbenchmark loads class NAME.title() without "_" from NAME.py
KEYS = ("P", "q", "G", "h", "A", "b", "lb", "ub", "name")  # qpbenchmark.ProblemList.KEYS


@dataclass
class Recorded:
    """One QP a method passed to its backend, copied at the call."""

    call: int
    qp: QP
    found: bool = False


@dataclass
class ExportResult:
    """What :func:`export_qp_testset` wrote: the test-set file, the problem count per family."""

    path: Path
    test_set: Path
    problems: int
    per_family: dict[str, int] = field(default_factory=dict)
    recorded: dict[str, int] = field(default_factory=dict)  # every QP seen, before sampling


class _Recording:
    """Wraps a QP backend: every ``solve`` call appends a copy of its QP, then delegates."""

    def __init__(self, inner, sink: list[Recorded]):
        self._inner, self._sink = inner, sink

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def solve(self, qp: QP, initvals=None, residuals: bool = True):
        rec = Recorded(len(self._sink), _copy(qp))
        self._sink.append(rec)
        res = self._inner.solve(qp, initvals=initvals, residuals=residuals)
        rec.found = bool(res.found)
        return res


def _copy(qp: QP) -> QP:
    def c(a):
        return None if a is None else np.array(a, dtype=float, copy=True)

    return QP(c(qp.P), c(qp.q), c(qp.G), c(qp.h), c(qp.A), c(qp.b), c(qp.lb), c(qp.ub))


def default_instances(family: str) -> list[str]:
    """The instances the quick suite runs the family's ``qp`` method on."""
    fam = get_family(family)
    out: list[str] = []
    for s in fam.suites.get("quick", []):
        if any(m.split("(")[0] == "qp" for m in s["methods"]):
            out += [i for i in s["instances"] if i not in out]
    return out


def record_case(
    family: str, instance: str, method: str = "qp", backend: str = "direct:daqp",
    settings: str = "default",
) -> list[Recorded]:  # fmt: skip
    """Run ``method`` of ``family`` on one built-in instance (in this process, untimed) and
    return every QP it solved, in order."""
    fam = get_family(family)
    if instance not in fam.instances:
        from .names import unknown_message

        raise InputError(unknown_message("instance", instance, list(fam.instances),
                                         where=f"family {family}"))  # fmt: skip
    m, mparams, _ = resolve_method(fam, method)
    if not bk.accepts(m.backends, backend) or not bk.is_available(backend):
        raise InputError(f"export: method {method} of {family} cannot run on backend '{backend}' "
                         f"(available QP backends: {', '.join(bk.backend_names('qp'))})")  # fmt: skip
    params = fam.resolve_params(fam.instances[instance], f"{family}/{instance}")
    inst = fam.build(params)
    ctx = Ctx(fam, instance, inst, params, m, mparams, backend, settings, None, 0)
    sink: list[Recorded] = []
    prev, bk.QP_WRAPPER = bk.QP_WRAPPER, lambda b: _Recording(b, sink)
    try:
        solve = m.prepare(ctx)
        solve()
    finally:
        bk.QP_WRAPPER = prev
    return sink


def _flat(a):
    return None if a is None or a.size == 0 else a.ravel()


def _safe(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", s)


def export_qp_testset(
    families: list[str],
    out: str | Path,
    every: int = 10,
    instances: list[str] | None = None,
    backend: str = "direct:daqp",
    settings: str = "default",
    runtime_limit: float = 1.0,
    argv: list[str] | None = None,
) -> ExportResult:
    """Write the test set (module docstring) to ``out``; ``instances`` narrows the quick
    suite's instances (names of any family given), ``every`` keeps QP calls 0, N, 2N, ...;
    ``runtime_limit`` (s) is qpbenchmark's time limit, also what it charges a failure."""
    import pandas as pd

    if every < 1:
        raise InputError(f"--every must be a positive integer, got {every}")
    if not runtime_limit > 0:
        raise InputError(
            f"--runtime-limit must be a positive number of seconds, got {runtime_limit}"
        )
    bad = [f for f in families if f not in QP_FAMILIES]
    if bad or not families:
        raise InputError(f"export qp-testset: family '{(bad or [''])[0]}' is not one of "
                         f"{', '.join(QP_FAMILIES)} (the families whose qp method solves one QP "
                         "per step)")  # fmt: skip
    cases = []
    for f in families:
        fam = get_family(f)
        picked = [i for i in instances if i in fam.instances] if instances else default_instances(f)
        cases += [(f, i) for i in picked]
    if instances:
        known = {i for f, i in cases}
        missing = [i for i in instances if i not in known]
        if missing:
            raise InputError(f"export qp-testset: instance '{missing[0]}' is in none of the "
                             f"families {', '.join(families)}")  # fmt: skip
    outdir = Path(out)
    data = outdir / "data"
    try:
        data.mkdir(parents=True, exist_ok=True)
        (outdir / "results").mkdir(exist_ok=True)  # qpbenchmark does not create it
    except OSError as e:
        from .results import OutputError

        raise OutputError(f"cannot write to '{outdir}': {e.strerror or e}") from None
    rows = {k: [] for k in KEYS}
    meta = []
    res = ExportResult(outdir, outdir / f"{NAME}.py", 0)
    for f, inst in cases:
        recs = record_case(f, inst, "qp", backend, settings)
        res.recorded[f"{f}/{inst}"] = len(recs)
        n_base = min((r.qp.n for r in recs), default=0)
        for r in recs:
            if r.call % every:
                continue
            qp = r.qp
            name = _safe(f"{f}__{inst}__call{r.call:05d}")
            for k, v in zip(KEYS, (qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub, name)):
                rows[k].append(v if k == "name" else _flat(v))
            meta.append(
                {
                    "problem": name,
                    "family": f,
                    "instance": inst,
                    "method": "qp",
                    "backend": backend,
                    "settings": settings,
                    "call": r.call,
                    "calls_in_solve": len(recs),
                    "slack": f == "redundancy" and qp.n > n_base,
                    "n": qp.n,
                    "n_eq": 0 if qp.A is None else len(qp.b),
                    "n_ineq": 0 if qp.G is None else len(qp.h),
                    "n_box": int(np.isfinite(qp.lb).sum() + np.isfinite(qp.ub).sum())
                    if qp.lb is not None and qp.ub is not None
                    else 0,
                    "found_by_backend": r.found,
                }
            )
            res.per_family[f] = res.per_family.get(f, 0) + 1
    res.problems = len(meta)
    if not meta:
        raise InputError("export qp-testset: the selection solved no QP")
    pd.DataFrame(rows).to_parquet(data / f"{NAME}.parquet", engine="pyarrow", index=False)
    pd.DataFrame(meta).to_csv(data / f"{NAME}_meta.csv", index=False)
    from .metadata import run_metadata

    info = run_metadata("export", "", argv or [], "serial", 1)
    (data / f"{NAME}.json").write_text(
        json.dumps(
            {
                "made": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                "command": info.get("command", ""),
                "commit": info.get("commit", ""),
                "versions": info.get("versions", {}),
                "every": every,
                "backend": backend,
                "settings": settings,
                "runtime_limit_s": runtime_limit,
                "recorded": res.recorded,
                "problems": res.per_family,
            },
            indent=2,
            default=str,
        )
    )
    res.test_set.write_text(_TEST_SET.format(
        runtime=repr(float(runtime_limit)), count=res.problems,
        families=", ".join(f"{k} {v}" for k, v in res.per_family.items()), every=every,
        backend=backend, command=info.get("command", ""),
    ))  # fmt: skip
    return res


_TEST_SET = '''"""qpbenchmark test set: {count} QPs that trajbench's ``qp`` methods solve ({families}).

Written by ``{command}`` (every {every}th QP of each solve, the trajectory driven by
{backend}). data/trajbench_qp_meta.csv traces each problem to its family, instance and QP call
(the step); data/trajbench_qp.json says how the set was made. Run it with qpbenchmark's own
command line, offline:

    qpbenchmark trajbench_qp.py --results-path results/trajbench_qp.csv run --solver daqp --author NAME
    qpbenchmark trajbench_qp.py --results-path results/trajbench_qp.csv report --author NAME
"""

from pathlib import Path

import qpbenchmark

#: qpbenchmark's time limit per QP (s); a failure is charged this in its runtime shifted
#: geometric mean (shift 10 s: for microsecond QPs that mean is close to the arithmetic mean)
RUNTIME_LIMIT = {runtime}


class TrajbenchQp(qpbenchmark.ParquetTestSet):
    """Dense robotics QPs: per-step velocity IK and redundancy resolution."""

    @property
    def description(self) -> str:
        return (
            "Dense QPs of robot kinematics solved one per control step or Newton iteration: "
            "velocity IK with joint-velocity bounds (ik_tracking), Newton steps with joint "
            "limits (ik_targets), redundancy resolution with a task equality and velocity "
            "dampers (redundancy). Exported by trajbench; see data/trajbench_qp_meta.csv."
        )

    @property
    def title(self) -> str:
        return "trajbench robotics QPs"

    @property
    def sparse_only(self) -> bool:
        return False

    def define_tolerances(self, runtime: float = RUNTIME_LIMIT) -> None:
        super().define_tolerances(runtime=runtime)

    def __init__(self):
        super().__init__(Path(__file__).resolve().parent / "data" / "trajbench_qp.parquet")
'''
