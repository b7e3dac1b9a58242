"""The nightly's confirmation pass: what the first pass flagged is measured again before it
fails a night (docs/gate.md, "Confirmation").

- **Timing** (cases and groups the first pass found slower): each flagged case, and for each
  flagged group up to :data:`GROUP_CASES` of its steadiest cases, is re-run
  ``--confirm-repeats`` times (same calls per sample) interleaved with a few unflagged
  *control* cases of the same time scale that measure the drift of the moment, spread over
  :data:`PROCESSES` fresh worker processes (a process's own luck — its memory layout, its
  core — reaches one third of the repeats, not all of them), within ``--confirm-budget``
  seconds. A case stands when its re-run is significantly more than × 1.10 slower than its
  base after the controls' drift (minimum-effect test against the larger of its σ and the
  controls' scatter); a group when the mean of its re-run cases is (against their scatter).
  Benjamini–Hochberg over everything re-run, at :data:`CONFIRM_ALPHA`. The re-run alone
  decides: the first pass flagged it for being high, the re-run is unbiased.
- **Clock-dependent counts** (``Metric.trials``: IK targets reached within a wall-clock
  budget) found worse are re-counted on re-runs of their case: the same Fisher exact test
  against the base, Benjamini–Hochberg at :data:`CONFIRM_ALPHA`.

What does not stand is listed as "not confirmed". All of it is in run.json.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..registry import InputError
from . import noise, robust

CONFIRM_BUDGET_S = 180.0
CONFIRM_REPEATS = 9
CONFIRM_ALPHA = 0.05
MAX_CONTROLS = 12
PROCESSES = 3  # fresh worker processes the re-runs are spread over
GROUP_CASES = 6  # cases of a flagged group that are re-run


@dataclass
class Confirmation:
    """The confirmation pass: what was re-run, in what time, and what it found."""

    budget_s: float
    repeats: int
    elapsed_s: float = 0.0
    flagged: list = field(default_factory=list)  # keys the main pass flagged slower
    controls: list = field(default_factory=list)
    confirmed: dict = field(default_factory=dict)  # key -> ratio after the confirm drift
    not_confirmed: dict = field(default_factory=dict)  # key -> reason
    # groups the main pass found slower: name -> the cases re-run for it
    groups_flagged: dict = field(default_factory=dict)
    groups_confirmed: dict = field(default_factory=dict)  # name -> ratio of the re-run
    groups_not_confirmed: dict = field(default_factory=dict)  # name -> reason
    # clock-dependent counts (Metric.trials) the main pass found worse: (key, metric) -> text
    counts_flagged: list = field(default_factory=list)
    counts_confirmed: dict = field(default_factory=dict)
    counts_not_confirmed: dict = field(default_factory=dict)
    drift: float = 0.0
    spread: float = 0.0  # robust σ of the controls' log ratios around the drift
    processes: int = 0  # worker processes the re-runs used
    folder: str = ""

    def record(self) -> dict:
        def k(key):
            return " · ".join(key)

        return {
            "budget_s": self.budget_s,
            "repeats": self.repeats,
            "elapsed_s": round(self.elapsed_s, 2),
            "processes": self.processes,
            "flagged": [k(x) for x in self.flagged],
            "controls": [k(x) for x in self.controls],
            "drift": math.exp(self.drift),
            "controls_spread": round(self.spread, 4),
            "confirmed": {k(x): round(v, 4) for x, v in self.confirmed.items()},
            "not_confirmed": {k(x): v for x, v in self.not_confirmed.items()},
            "groups_flagged": {n: [k(x) for x in ks] for n, ks in self.groups_flagged.items()},
            "groups_confirmed": {n: round(v, 4) for n, v in self.groups_confirmed.items()},
            "groups_not_confirmed": dict(self.groups_not_confirmed),
            "counts_flagged": [f"{k(x)} {m}" for x, m in self.counts_flagged],
            "counts_confirmed": {f"{k(x)} {m}": v for (x, m), v in self.counts_confirmed.items()},
            "counts_not_confirmed": {
                f"{k(x)} {m}": v for (x, m), v in self.counts_not_confirmed.items()
            },
            "folder": self.folder,
            "rule": (
                f"re-run in {PROCESSES} fresh workers, flagged and control cases interleaved; a "
                f"case (a group: the mean of its re-run cases) confirmed when its re-run over "
                f"its base, after the controls' drift, is significantly more than "
                f"× {noise.MIN_FACTOR:g} (minimum-effect test against the larger of its σ and "
                f"the controls' scatter, Student-t, Benjamini–Hochberg over everything re-run "
                f"at {CONFIRM_ALPHA:g})"
            ),
        }


def _median(x) -> float:
    import numpy as np

    return float(np.median(x)) if len(x) else math.nan


def _controls(cmp, flagged: list, limit: int, exclude: set) -> list:
    """Unflagged timed cases nearest in base time to each flagged one (same family first),
    at least two, at most ``limit``; none of ``exclude`` (the cases of flagged groups)."""
    cands = [k for k, (_fig, v) in cmp.timing.items() if not v.severity and k not in exclude]
    if not cands:
        return []

    def yb(k):
        fig = cmp.timing[k][0]
        return math.log(max(1e-12, _median(cmp.base.cases[k].sample(fig))))

    out: list = []
    per = max(2, limit // max(1, len(flagged)))
    for f in flagged:
        near = sorted(cands, key=lambda k: (k[0] != f[0], abs(yb(k) - yb(f))))
        out += [k for k in near if k not in out][:per]
        if len(out) >= limit:
            break
    return out[:limit]


def _group_cases(cmp, gv, limit: int = GROUP_CASES) -> list:
    """The steadiest timed cases of a flagged group (smallest σ first), at most ``limit``."""
    mine = [k for k in gv.group.cases if k in cmp.timing]
    mine.sort(key=lambda k: (cmp.timing[k][1].sigma, k))
    return mine[:limit]


def confirm(cmp, run_dir: Path, run_id: str, budget_s: float, repeats: int) -> Confirmation:
    """Re-run what the timing gate flagged slower (see the module docstring)."""
    import numpy as np

    from ..results import RunWriter, read_jobs, write_json
    from ..runner import run_job
    from .compare import load_run

    conf = Confirmation(budget_s, repeats)
    flagged = [c.key for c in cmp.changes if c.kind == "timing" and c.severity == "regression"]
    flagged.sort(key=lambda k: -cmp.timing[k][1].ratio)
    conf.flagged = flagged
    groups = [g for g in cmp.groups if g.severity == "regression"]
    conf.groups_flagged = {g.group.name: _group_cases(cmp, g) for g in groups}
    conf.counts_flagged = [
        (c.key, c.what) for c in cmp.changes if c.clock and c.severity == "regression"
    ]
    counted = list(dict.fromkeys(k for k, _ in conf.counts_flagged))
    if not flagged and not counted and not groups:
        return conf
    if budget_s <= 0:
        why = "no confirmation pass (--confirm-budget 0)"
        conf.not_confirmed = {k: why for k in flagged}
        conf.groups_not_confirmed = {n: why for n in conf.groups_flagged}
        conf.counts_not_confirmed = {km: why for km in conf.counts_flagged}
        return conf
    in_groups = [k for ks in conf.groups_flagged.values() for k in ks]
    members = {k for g in groups for k in g.group.cases}
    timed = list(dict.fromkeys(flagged + in_groups))
    conf.controls = _controls(cmp, timed, MAX_CONTROLS, members | set(flagged))
    meta = json.loads((run_dir / "run.json").read_text())
    jobs = read_jobs(run_dir / "jobs.json", meta)
    first = {}
    for j in jobs:
        first.setdefault((*j.key,), j)
    wanted = [k for k in timed + conf.controls if k in first]
    cdir = run_dir / "confirm"
    conf.folder = str(cdir)
    writer = RunWriter(cdir, resume=False)
    cmeta = dict(meta, run_id=f"{run_id}-confirm", status="running", confirm_of=run_id)
    cmeta.pop("recordings", None)
    write_json(cdir / "run.json", cmeta)
    holder = [None]
    t0 = time.monotonic()
    reached: set = set()
    per_process = max(1, math.ceil(repeats / PROCESSES))
    try:
        # the clock-dependent counts first: each such case re-run as often as the nightly ran
        # it (at most 3), its trials counted again
        for k in [k for k in counted if k in first and k not in wanted]:
            for r in range(min(3, max(1, cmp.new.cases[k].n))):
                if time.monotonic() - t0 > budget_s:
                    break
                spec = replace(first[k], repeat=r, series=False)
                writer.write(run_job(holder, spec, f"{run_id}-confirm-counts"))
        for r in range(repeats):
            if r % per_process == 0 and holder[0] is not None:  # a fresh worker process
                holder[0].close()
                holder[0] = None
            if r % per_process == 0:
                conf.processes += 1
            for k in wanted:
                if time.monotonic() - t0 > budget_s:
                    break
                b = cmp.new.cases[k].batch
                spec = replace(
                    first[k],
                    repeat=r,
                    series=False,
                    batch=int(b) if b == b and b >= 1 else None,
                )
                writer.write(run_job(holder, spec, f"{run_id}-confirm"))
                if r >= 2:
                    reached.add(k)
            else:
                continue
            break
    finally:
        writer.close()
        if holder[0] is not None:
            holder[0].close()
    conf.elapsed_s = time.monotonic() - t0
    _confirm_counts(cmp, conf, cdir)
    cmeta.update(
        status="complete", finished=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    )
    write_json(cdir / "run.json", cmeta)
    crun = load_run(cdir)
    if not timed:
        return conf

    def y(run, k, fig):
        return noise.log_median(run.cases[k].sample(fig)) if k in run.cases else math.nan

    def y_base(k, fig):  # the base the first pass used (the baseline, or its nightlies' level)
        return cmp.base_y[k][0] if k in cmp.base_y else y(cmp.base, k, fig)

    ds = []
    for k in conf.controls:
        fig = cmp.timing[k][0]
        v = y(crun, k, fig) - y_base(k, fig)
        if math.isfinite(v):
            ds.append(v)
    conf.drift = float(_median(ds)) if ds else cmp.drift
    # the controls' scatter around that drift: the noise between two processes of the moment
    spread = robust.mad_sigma([d - conf.drift for d in ds]) if len(ds) >= 5 else 0.0
    conf.spread = float(spread) if math.isfinite(spread) else 0.0
    delta = math.log(noise.MIN_FACTOR)

    def rerun(k):  # the drift-corrected log ratio of the re-run and its σ
        fig, v = cmp.timing[k]
        return y(crun, k, fig) - y_base(k, fig) - conf.drift, max(v.sigma, conf.spread), v

    tested = []  # (what, drift-corrected log ratio of the re-run, p, first pass, text)
    for k in flagged:
        if k not in reached:
            conf.not_confirmed[k] = "confirmation budget spent before its re-run"
            continue
        r, sigma, v = rerun(k)
        if not math.isfinite(r):
            conf.not_confirmed[k] = "the re-run has no ok repeat"
            continue
        # H0: at most MIN_FACTOR slower (a first pass inflated by one slow process re-runs
        # near its base), one-sided
        p = float(noise._sf((r - delta) / sigma, v.df))
        tested.append((("case", k), r, p, math.log(v.ratio)))
    for gv in groups:
        name = gv.group.name
        ks = [k for k in conf.groups_flagged[name] if k in reached]
        rs = [x for x in (rerun(k) for k in ks) if math.isfinite(x[0])]
        if len(rs) < 2:
            conf.groups_not_confirmed[name] = "confirmation budget spent before its re-runs"
            continue
        vals = np.array([x[0] for x in rs])
        # their scatter (the re-run cases of one group move together, so their own spread
        # and not their σ one by one), never below the controls' over √n
        se = max(float(np.std(vals, ddof=1)), conf.spread) / math.sqrt(len(vals))
        se = max(se, noise.SIGMA_FLOOR)
        p = float(noise._sf((float(np.mean(vals)) - delta) / se, len(vals) - 1))
        tested.append((("group", name), float(np.mean(vals)), p, gv.effect))
    adj = noise.bh_adjust([x[2] for x in tested])
    for ((kind, what), r, p, first_pass), pa in zip(tested, adj):
        ok = pa <= CONFIRM_ALPHA
        text = (
            f"re-run × {math.exp(r):.2f} after the drift, first pass × {math.exp(first_pass):.2f} "
            f"(p {p:.2g}, BH-adjusted {pa:.2g} over the {len(tested)} re-run tests)"
        )
        if kind == "case":
            (conf.confirmed.__setitem__(what, math.exp(r)) if ok else
             conf.not_confirmed.__setitem__(what, text))  # fmt: skip
        else:
            (conf.groups_confirmed.__setitem__(what, math.exp(r)) if ok else
             conf.groups_not_confirmed.__setitem__(what, text))  # fmt: skip
    return conf


def _confirm_counts(cmp, conf: Confirmation, cdir: Path) -> None:
    """The clock-dependent counts the main pass found worse, judged again on the re-run: the
    same Fisher exact test of the base's k/n against the re-run's, worse, beyond the metric's
    tolerance, Benjamini–Hochberg over the re-run counts at :data:`CONFIRM_ALPHA`. Such a
    count (targets reached within a wall-clock budget) moves with the load of the moment
    beyond its binomial noise, so one night's drop is re-measured before it fails."""
    from .compare import load_run, trial_tests

    if not conf.counts_flagged:
        return
    rows = {}
    try:
        crun = load_run(cdir)
    except InputError:
        crun = None
    for k, m in conf.counts_flagged:
        fam = k[0]
        c = crun.cases.get(k) if crun is not None else None
        if c is None:
            conf.counts_not_confirmed[(k, m)] = "confirmation budget spent before its re-run"
            continue
        tests = trial_tests(
            k,
            cmp.base.cases[k],
            c,
            cmp.new.directions.get(fam) or cmp.base.directions.get(fam) or {},
            cmp.new.tolerances.get(fam) or cmp.base.tolerances.get(fam) or {},
            cmp.new.trials.get(fam) or cmp.base.trials.get(fam) or {},
        )
        rows[(k, m)] = next((t for t in tests if t.metric == m), None)
    got = [km for km, t in rows.items() if t is not None]
    adj = noise.bh_adjust([rows[km].p for km in got]) if got else []
    for km, pa in zip(got, adj):
        t = rows[km]
        text = f"re-run {t.kn}/{t.nn} against the base's {t.kb}/{t.nb} (BH-adjusted p {pa:.2g})"
        if t.worse and t.beyond and pa <= CONFIRM_ALPHA:
            conf.counts_confirmed[km] = text
        else:
            conf.counts_not_confirmed[km] = text
    for km, t in rows.items():
        if t is None:
            conf.counts_not_confirmed[km] = "the re-run's count equals the base's"


def apply_confirmation(cmp, conf: Confirmation) -> None:
    """Turn the unconfirmed timing regressions and clock-dependent counts into "not
    confirmed" changes; a verdict of a case none of whose worse counts stood is a change."""
    for c in cmp.changes:
        if not c.clock or c.severity != "regression":
            continue
        km = (c.key, c.what)
        if km in conf.counts_confirmed:
            c.detail += f"; confirmed: {conf.counts_confirmed[km]}"
        elif km in conf.counts_not_confirmed:
            c.severity = "not confirmed"
            c.detail += f"; not confirmed: {conf.counts_not_confirmed[km]}"
    stood = {k for k, _ in conf.counts_confirmed}
    for k in {k for k, _ in conf.counts_flagged} - stood:
        for c in cmp.changes:
            if (
                c.key == k
                and c.kind in ("success", "solved", "meets_task")
                and (c.severity == "regression")
            ):
                c.severity = "change"
                c.detail += "; its clock-dependent counts were not confirmed by the re-run"
    for c in cmp.changes:
        if c.kind != "group" or c.severity != "regression":
            continue
        name = c.what.split(": solve time")[0]
        if name in conf.groups_confirmed:
            c.detail += f"; confirmed: re-run × {conf.groups_confirmed[name]:.2f}"
        elif name in conf.groups_not_confirmed:
            c.severity = "not confirmed"
            c.detail += f"; not confirmed: {conf.groups_not_confirmed[name]}"
    for c in cmp.changes:
        if c.kind != "timing" or c.severity != "regression":
            continue
        if c.key in conf.confirmed:
            c.detail += f"; confirmed: re-run × {conf.confirmed[c.key]:.2f}"
        elif c.key in conf.not_confirmed:
            c.severity = "not confirmed"
            c.detail += f"; not confirmed: {conf.not_confirmed[c.key]}"
