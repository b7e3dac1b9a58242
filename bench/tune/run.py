"""``trajbench tune``: every method the same budget of trials, then its tuned parameters run.

1. **Plan** (bench/tune/plan.py): the studies — one per method (× instance when tuning per
   instance), each with the method's declared search space — and the training and test
   instances. Every name is checked before anything runs.
2. **Studies** (bench/tune/study.py): in rounds; in each round every unfinished study asks
   as many trials as the executor has workers, each trial a normal case per training instance
   (``run_job``, the workers of bench/tune/pool.py), and is told its result. Every study gets
   the same budget ``--trials N`` (trial 0 the defaults); a study whose grid is smaller stops
   sooner and says so. The trials' rows go to the study folder's CSV as they end (their
   method label states the trial's parameters; no series, no extra tables).
3. **Objective.** Per trial: the median over the training instances of the family's primary
   metric (``Family.primary``, with its direction); admissible iff the case meets its task
   (``meets_task``, status ok, the metric finite) on every training instance. The winner is
   the best admissible value, then the shortest median solve time; with no admissible trial
   the defaults are kept and the study says "none".
4. **Output.** The study folder ``<out>/<run_id>/``: run.json (``kind = "tune"``; ``study``:
   the split, the budget, the sampler and seed, per study the space and every trial: its
   parameters, value, admissibility, median solve time and wall time), the trials' CSV, and
   ``tuned.toml`` (bench/tune/suite_file.py). Then, unless ``--no-evaluate``, the evaluation:
   ``trajbench run --suite tuned.toml`` into ``<out>/<run_id>-eval/`` (default and tuned rows
   of every method on the test instances).
"""

from __future__ import annotations

import datetime as _dt
import math
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..case import CaseResult, CaseSpec, params_key
from ..registry import InputError, resolve_method
from ..results import RunWriter, write_json
from ..suites import Filters
from .plan import Plan, Target, make_plan
from .study import SAMPLERS, Study, TrialRecord, TrialResult, optuna_version, study_seed

TUNED_SUITE = "tuned.toml"


@dataclass
class TuneOptions:
    family: str
    trials: int = 30
    seed: int = 0
    sampler: str = "auto"
    suite: str | None = None
    filters: Filters = field(default_factory=Filters)
    tune_on: str | None = None
    evaluate_on: str | None = None
    executor: str = "process"
    workers: int | None = None
    scheduler: str | None = None
    out: str = "results"
    run_id: str | None = None
    evaluate: bool = True
    repeat: int = 1  # repeats of every evaluation case
    rerun: bool = True  # the evaluation run's .rrd recordings


@dataclass
class TuneOutcome:
    study_dir: Path
    suite_file: Path
    evaluation_dir: Path | None
    record: dict


def _check(opts: TuneOptions) -> None:
    if isinstance(opts.trials, bool) or not isinstance(opts.trials, int) or opts.trials < 1:
        raise InputError(f"--trials must be a positive integer, got {opts.trials!r}")
    if isinstance(opts.seed, bool) or not isinstance(opts.seed, int) or opts.seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {opts.seed!r}")
    if opts.sampler not in SAMPLERS:
        raise InputError(f"--sampler '{opts.sampler}' is not one of {', '.join(SAMPLERS)}")
    if opts.executor not in ("serial", "process", "dask"):
        raise InputError(f"--executor '{opts.executor}' is not one of serial, process, dask")
    if opts.workers is not None and opts.workers < 1:
        raise InputError(f"--workers must be a positive integer, got {opts.workers}")
    if opts.repeat < 1:
        raise InputError(f"--repeat must be a positive integer, got {opts.repeat}")
    if opts.scheduler and opts.executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    if opts.scheduler:
        from ..runner import scheduler_address

        scheduler_address(opts.scheduler)


def _num(v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def _median(xs: list[float]) -> float:
    xs = [x for x in xs if math.isfinite(x)]
    return statistics.median(xs) if xs else math.nan


def aggregate(rows: list[dict], primary: str) -> TrialResult:
    """A trial's result from its rows, one per training instance (module docstring, 3)."""
    per: dict[str, dict] = {}
    fails = 0
    for r in rows:
        v = _num(r.get(primary))
        ok = r.get("status") == "ok" and r.get("meets_task") is True and math.isfinite(v)
        fails += not ok
        per[r["instance"]] = {
            "status": r.get("status"),
            "meets_task": bool(r.get("meets_task")),
            "value": v if math.isfinite(v) else None,
            "solve_time_s": _num(r.get("solve_time_s")),
        }
    return TrialResult(
        value=_median([_num(r.get(primary)) for r in rows]),
        violation=fails / max(1, len(rows)),
        time_s=_median([_num(r.get("solve_time_s")) for r in rows]),
        wall_time_s=sum(x for r in rows if math.isfinite(x := _num(r.get("wall_time_s")))),
        instances=per,
    )


def _text(v) -> str:
    """A parameter value as a method spec writes it."""
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def trial_spec(t: Target, rec: TrialRecord) -> str:
    """The method spec a trial runs: the base spec for trial 0, else the base spec's fixed
    parameters with the trial's values."""
    if rec.origin == "default":
        return t.base
    kw = dict(t.fixed) | {k: _text(v) for k, v in rec.params.items()}
    return f"{t.method}(" + ",".join(f"{k}={kw[k]}" for k in sorted(kw)) + ")"


class _Progress:
    """One line on stderr at most every few seconds while the studies run."""

    def __init__(self, total: int):
        self.total, self.t0, self.last = total, time.monotonic(), 0.0

    def update(self, done: int, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self.last >= 5.0:
            self.last = now
            el = int(now - self.t0)
            print(
                f"tune: {done}/{self.total} trials, elapsed {el // 60}:{el % 60:02d}",
                file=sys.stderr,
            )


def _study_summary(plan: Plan, t: Target, st: Study | None, seed: int, trials: int) -> dict:
    """What run.json and tuned.toml say of one study (without its trials)."""
    fam = plan.family
    default_label = resolve_method(fam, t.base)[2]
    out: dict = {
        "method": t.method,
        "backend": t.backend,
        "settings": t.settings,
        "default": default_label,
        "instances": list(t.train),
        "evaluated_on": list(t.test),
        "budget": trials,
    }
    if st is None:
        out.update(tuned=default_label, won="nothing to tune", trials=0, admissible=0,
                   case_wall_time_s=0.0, cases=0)  # fmt: skip
        return out
    w = st.winner()
    d = st.records[0].result if st.records else None
    ran = [r for r in st.records if st.repeat_of(r) is None and r.result is not None]
    out.update(
        space={k: s.describe() for k, s in st.spaces.items()},
        sampler=st.kind,
        seed=seed,
        trials=st.asked,
        admissible=sum(1 for r in st.records if r.result is not None and r.result.admissible),
        case_wall_time_s=round(sum(r.result.wall_time_s for r in ran), 3),
        cases=len(ran) * len(t.train),
        default_value=_finite(d.value) if d else None,
        default_admissible=bool(d and d.admissible),
    )
    if st.asked < trials:
        out["note"] = f"the grid has {st.asked - 1} points: {st.asked} trials of {trials}"
    if w is None:
        out.update(tuned=default_label, won="none", params={})
    elif w.origin == "default":
        out.update(tuned=default_label, won="default", params=dict(w.params), trial=0,
                   value=_finite(w.result.value))  # fmt: skip
    else:
        spec = trial_spec(t, w)
        out.update(
            tuned=resolve_method(fam, spec)[2],
            tuned_spec=spec,
            won="tuned",
            params=dict(w.params),
            trial=w.number,
            value=_finite(w.result.value),
        )
    return out


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def tune_run(opts: TuneOptions, argv: list[str]) -> TuneOutcome:
    """Run the tune ``opts`` describes (module docstring); InputError on bad input before
    anything runs, OutputError when a folder cannot be written."""
    from ..metadata import run_metadata
    from ..run import family_records, timing_record
    from .pool import TrialPool
    from .suite_file import write_tuned_suite

    _check(opts)
    plan = make_plan(opts.family, opts.suite, opts.filters, opts.tune_on, opts.evaluate_on)
    fam = plan.family
    metric = next(m for m in fam.metrics if m.name == fam.primary)
    run_id = opts.run_id or _dt.datetime.now().strftime("%Y%m%d-%H%M%S") + "-tune"
    if not all(ch.isalnum() or ch in "-_." for ch in run_id):
        raise InputError(f"--run-id '{run_id}' may only hold letters, digits, '-', '_' and '.'")
    run_dir = Path(opts.out) / run_id
    eval_dir = Path(opts.out) / f"{run_id}-eval"
    for d in (run_dir, eval_dir):
        if d.exists() and any(d.iterdir()):
            raise InputError(f"run folder '{d}' already exists; choose another --run-id")
    timeout = opts.filters.timeout or 600.0
    keys = {n: params_key(p) for n, p in plan.train.items()}

    def spec_of(t: Target, rec: TrialRecord, inst: str) -> CaseSpec:
        return CaseSpec(fam.name, inst, keys[inst], trial_spec(t, rec), t.backend, t.settings,
                        0, timeout, series=False)  # fmt: skip

    studies: list[tuple[Target, Study | None, int]] = []
    for t in plan.targets:
        seed = study_seed(opts.seed, fam.name, t.method, *t.train)
        st = None
        if t.spaces:
            try:
                st = Study(t.spaces, t.defaults, metric.direction, opts.trials, seed, opts.sampler)
            except ValueError as e:
                raise InputError(f"{t.name}: {e}") from None
        studies.append((t, st, seed))
    writer = RunWriter(run_dir, False)
    pool = TrialPool(opts.executor, opts.workers, opts.scheduler, run_id)
    meta = run_metadata(run_id, plan.suite, argv, opts.executor, pool.slots, pool.info.scheduler)
    head = {
        "family": fam.name,
        "primary": fam.primary,
        "direction": metric.direction,
        "objective": "the median over the training instances of the primary metric; "
        "admissible iff meets_task on every training instance (an optuna constraint: the "
        "share of instances failing); ties: the shorter median solve_time_s",
        "trials": opts.trials,
        "seed": opts.seed,
        "sampler": opts.sampler,
        "batch": pool.slots,
        "split": plan.split,
        "label": plan.label,
        "train": list(plan.train),
        "test": list(plan.test),
        "optuna": optuna_version(),
    }
    meta.update(kind="tune", status="running", timing=timing_record())
    meta["families"] = family_records(
        [
            spec_of(t, TrialRecord(0, {}, "default"), i)
            for t, _, _ in studies[:1]
            for i in plan.train
        ]
    )

    def study_records() -> list[dict]:
        return [
            _study_summary(plan, t, st, seed, opts.trials) | (st.record() if st else {})
            for t, st, seed in studies
        ]

    def save(status: str) -> None:
        meta["status"] = status
        meta["study"] = head | {"studies": study_records()}
        write_json(run_dir / "run.json", meta)

    save("running")
    total = sum(opts.trials for _, st, _ in studies if st)
    print(
        f"tune {run_id}: {fam.name}, {sum(1 for _, st, _ in studies if st)} studies × "
        f"{opts.trials} trials ({plan.label}) on {opts.executor} with {pool.slots} worker"
        f"{'s' * (pool.slots != 1)}, output {run_dir}",
        file=sys.stderr,
    )
    progress = _Progress(total)
    t0 = time.perf_counter()
    try:
        while True:
            asked: list[tuple[Target, Study, TrialRecord]] = []
            for t, st, _ in studies:
                if st is not None and not st.exhausted():
                    asked += [(t, st, r) for r in st.ask(pool.slots)]
            if not asked:
                break
            jobs = [
                (t, st, r, spec_of(t, r, i))
                for t, st, r in asked
                if st.repeat_of(r) is None
                for i in t.train
            ]
            results = pool.run([j[3] for j in jobs])
            rows: dict[int, list[dict]] = {}
            for (t, st, r, _), res in zip(jobs, results):
                writer.write(CaseResult(res.row))
                rows.setdefault(id(r), []).append(res.row)
            for t, st, r in asked:
                prev = st.repeat_of(r)
                if prev is not None:
                    st.tell(r, TrialResult(prev.result.value, prev.result.violation,
                                           prev.result.time_s, 0.0, prev.result.instances))  # fmt: skip
                else:
                    st.tell(r, aggregate(rows[id(r)], fam.primary))
            save("running")
            progress.update(sum(st.asked for _, st, _ in studies if st))
    except KeyboardInterrupt:
        head["wall_time_s"] = round(time.perf_counter() - t0, 3)
        save("interrupted")
        raise
    finally:
        writer.close()
        pool.close()
    progress.update(sum(st.asked for _, st, _ in studies if st), force=True)
    head["wall_time_s"] = round(time.perf_counter() - t0, 3)
    meta.update(finished=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))
    meta["workers"], meta["scheduler"] = pool.slots, pool.info.scheduler
    save("complete")
    summaries = [_study_summary(plan, t, st, seed, opts.trials) for t, st, seed in studies]
    cases = []
    for s in summaries:
        methods = [next(t.base for t, _, _ in studies if t.method == s["method"])]
        if s.get("tuned_spec"):
            methods.append(s["tuned_spec"])
        cases.append(
            {
                "instances": s["evaluated_on"],
                "methods": methods,
                "backends": [s["backend"]],
                "settings": [s["settings"]],
            }
        )
    tuning = head | {"study": str(run_dir)}
    suite_file = write_tuned_suite(
        run_dir / TUNED_SUITE,
        f"tuned-{run_id}",
        fam.name,
        plan.test,
        cases,
        tuning,
        summaries,
        repeat=opts.repeat,
        timeout=opts.filters.timeout,
    )
    for line in summary_lines(head, summaries, fam.primary):
        print(line, file=sys.stderr)
    print(f"tuned suite: {suite_file}", file=sys.stderr)
    evaluation = None
    if opts.evaluate:
        evaluation = _evaluate(opts, suite_file, eval_dir.name)
    return TuneOutcome(run_dir, suite_file, evaluation, meta)


def _evaluate(opts: TuneOptions, suite_file: Path, run_id: str) -> Path:
    """``trajbench run --suite tuned.toml`` (the path every run takes)."""
    from ..run import RunOptions, start_run

    argv = ["run", "--suite", str(suite_file), "--executor", opts.executor]
    if opts.workers is not None:
        argv += ["--workers", str(opts.workers)]
    if opts.scheduler:
        argv += ["--scheduler", opts.scheduler]
    argv += ["--out", str(opts.out), "--run-id", run_id]
    if not opts.rerun:
        argv.append("--no-rerun")
    ro = RunOptions(
        suite=str(suite_file),
        executor=opts.executor,
        workers=opts.workers,
        scheduler=opts.scheduler,
        out=str(opts.out),
        run_id=run_id,
        rerun=opts.rerun,
    )
    try:
        return start_run(ro, argv)
    finally:
        if "bench.runner" in sys.modules:
            sys.modules["bench.runner"].discard_prestarted()


def summary_lines(head: dict, summaries: list[dict], primary: str) -> list[str]:
    """One line per study: budget, admissible trials, default and tuned value, the values."""
    out = [f"{head['label']}; {head['trials']} trials per study, seed {head['seed']}"]
    for s in summaries:
        where = s["instances"][0] if len(s["instances"]) == 1 else f"{len(s['instances'])} inst."
        if s["won"] == "nothing to tune":
            out.append(f"  {s['method']:22s} {where}: nothing to tune")
            continue
        vals = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                         for k, v in (s.get("params") or {}).items())  # fmt: skip
        out.append(
            f"  {s['method']:22s} {where}: {s['trials']} trials, {s['admissible']} admissible, "
            f"{primary} default {_fmt(s.get('default_value'))} → {s['won']} "
            f"{_fmt(s.get('value'))} ({vals or 'defaults'}), {s['case_wall_time_s']:.1f} s of cases"
        )
    return out


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.4g}"
