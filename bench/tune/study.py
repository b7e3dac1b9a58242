"""One seeded study of one method: which parameter values to try next, and which trial won.

The only module of trajbench that imports optuna (pinned in pyproject.toml). A study is driven
by ask and tell in batches (bench/tune/run.py asks as many trials as there are workers, runs
them as cases, tells the results), so its sequence of trials depends only on the seed, the
batch size and the results: the same study on the process executor and on Dask asks the same
trials when the cases give the same values.

- **Trial 0 is the method at its defaults** (the practice of SMAC and irace: the default is a
  candidate), so a tuned configuration is never worse than the default on the training set.
  It counts in the budget. Where a default lies outside the space (a sentinel such as ``k = 0``,
  "the schedule's own"), trial 0 is recorded and competes, but optuna is not told of it.
- **Sampler.** ``grid`` (optuna's GridSampler over a grid of at most ``budget − 1`` points:
  real ranges linearly or logarithmically spaced, integer ranges rounded, every value of a
  Choice); ``tpe`` (optuna's TPESampler: multivariate, constant liar for the batch);
  ``auto``: the grid for one or two parameters, TPE for more.
- **Objective and constraint.** The value is the family's primary metric (its direction), the
  median over the training instances; ``meets_task`` is a constraint told to optuna with
  :meth:`optuna.trial.Trial.set_constraint` (optuna 5's successor of ``constraints_func``):
  the share of training instances on which the trial fails its task (0: admissible). TPE ranks
  every infeasible trial below every feasible one, infeasible ones by that share. An
  inadmissible trial never wins (:func:`winner`).
- **Values that ran.** A sampled real value is rounded to :data:`DIGITS` significant digits
  before it runs (so the method spec, the CSV label and tuned.toml state it exactly); optuna
  keeps the value it proposed. A trial whose rounded values repeat an earlier trial's is not
  run again: its result is the earlier one's (it still counts in the budget).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import optuna
from optuna.distributions import (
    BaseDistribution,
    CategoricalDistribution,
    FloatDistribution,
    IntDistribution,
)

from ..registry import Choice, IntRange, LogRange, Range, Space

#: significant digits of a sampled real value
DIGITS = 4
SAMPLERS = ("auto", "tpe", "grid")
CONSTRAINT = "meets_task"

optuna.logging.set_verbosity(optuna.logging.WARNING)


def optuna_version() -> str:
    return optuna.__version__


def distribution(space: Space) -> BaseDistribution:
    """The optuna distribution of a declared space."""
    if isinstance(space, Range):  # LogRange too
        return FloatDistribution(space.low, space.high, log=isinstance(space, LogRange))
    if isinstance(space, IntRange):
        return IntDistribution(space.low, space.high, log=space.log)
    if isinstance(space, Choice):
        return CategoricalDistribution(space.values)
    raise TypeError(f"no optuna distribution for {space!r}")


def space_record(space: Space) -> dict:
    """A space as run.json records it."""
    if isinstance(space, Range):
        kind = "log" if isinstance(space, LogRange) else "linear"
        return {"kind": kind, "type": "float", "low": space.low, "high": space.high}
    if isinstance(space, IntRange):
        return {"kind": "log" if space.log else "linear", "type": "int", "low": space.low,
                "high": space.high}  # fmt: skip
    return {"kind": "choice", "values": list(space.values)}


def contains(space: Space, value: Any) -> bool:
    if value is None:
        return False
    if isinstance(space, Choice):
        return value in space.values
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return space.low <= value <= space.high


def round_value(space: Space, value: Any) -> Any:
    """A sampled value as it runs: reals to :data:`DIGITS` significant digits (inside the
    range), integers and choices as sampled."""
    if not isinstance(space, Range):
        return value
    v = float(value)
    if v != 0.0:
        v = float(f"{v:.{DIGITS - 1}e}")
    return min(max(v, space.low), space.high)


def grid_values(space: Space, k: int) -> list:
    """At most ``k`` values of a space, spread over it (all of a Choice, all the integers of a
    small IntRange)."""
    if isinstance(space, Choice):
        return list(space.values)
    if isinstance(space, IntRange):
        if space.high - space.low + 1 <= k:
            return list(range(space.low, space.high + 1))
        pts = (
            np.geomspace(space.low, space.high, k)
            if space.log
            else np.linspace(space.low, space.high, k)
        )
        return sorted({round(float(x)) for x in pts})
    if k == 1:
        pts = [math.sqrt(space.low * space.high) if isinstance(space, LogRange) else
               0.5 * (space.low + space.high)]  # fmt: skip
    elif isinstance(space, LogRange):
        pts = np.geomspace(space.low, space.high, k)
    else:
        pts = np.linspace(space.low, space.high, k)
    return sorted({round_value(space, x) for x in pts})


def _size(space: Space) -> int | None:
    """The number of values of a discrete space (None: a real range)."""
    if isinstance(space, Choice):
        return len(space.values)
    if isinstance(space, IntRange):
        return space.high - space.low + 1
    return None


def make_grid(spaces: dict[str, Space], budget: int) -> dict[str, list] | None:
    """A grid of at most ``budget`` points over one or two parameters (None when a discrete
    parameter alone has more values than the budget: TPE then)."""
    names = list(spaces)
    if not names or len(names) > 2 or budget < 1:
        return None
    sizes = {n: _size(spaces[n]) for n in names}
    if len(names) == 1:
        n = names[0]
        return {n: grid_values(spaces[n], budget)}
    a, b = names
    sa, sb = sizes[a], sizes[b]
    if sa is not None and sb is not None and sa * sb <= budget:
        return {a: grid_values(spaces[a], sa), b: grid_values(spaces[b], sb)}
    if sa is not None and sa <= budget // 2 and (sb is None or sb > budget // sa):
        return {a: grid_values(spaces[a], sa), b: grid_values(spaces[b], budget // sa)}
    if sb is not None and sb <= budget // 2:
        return {a: grid_values(spaces[a], budget // sb), b: grid_values(spaces[b], sb)}
    if sa is not None or sb is not None:
        return None
    ka = max(1, math.isqrt(budget))
    return {a: grid_values(spaces[a], ka), b: grid_values(spaces[b], budget // ka)}


class _BatchGrid(optuna.samplers.GridSampler):
    """optuna's GridSampler without its stop: its ``after_trial`` calls ``Study.stop``, which
    optuna allows only inside ``Study.optimize``; a study driven by ask and tell stops itself
    when the grid is used up (:meth:`Study.exhausted`)."""

    def after_trial(self, study, trial, state, values) -> None:
        return None


@dataclass
class TrialResult:
    """What a trial gave over the training instances (bench/tune/run.py aggregates it)."""

    value: float  # the median of the primary metric over the instances (NaN: none)
    violation: float  # the share of instances on which the trial fails its task
    time_s: float  # the median solve_time_s over the instances
    wall_time_s: float  # the cases' wall time, summed (the trial's cost)
    instances: dict[str, dict] = field(default_factory=dict)

    @property
    def admissible(self) -> bool:
        return self.violation <= 0.0 and math.isfinite(self.value)


@dataclass
class TrialRecord:
    number: int
    params: dict[str, Any]  # the tuned parameters as they ran
    origin: str  # "default", "sampled", "repeat of trial N"
    result: TrialResult | None = None

    def to_dict(self) -> dict:
        r = self.result
        out = {"number": self.number, "params": dict(self.params), "origin": self.origin}
        if r is not None:
            out.update(
                value=r.value if math.isfinite(r.value) else None,
                admissible=r.admissible,
                violation=r.violation,
                time_s=r.time_s if math.isfinite(r.time_s) else None,
                wall_time_s=r.wall_time_s,
                instances=r.instances,
            )
        return out


def study_seed(seed: int, *parts: str) -> int:
    """A study's own seed from the run's and its name (method, instance set): studies of one
    run are independent, and the same study gets the same seed in every run."""
    return zlib.crc32(":".join([str(seed), *parts]).encode()) & 0x7FFFFFFF


class Study:
    """A seeded study of one method's parameters ``spaces`` (the Params' declared spaces;
    ``defaults`` their default values), ``budget`` trials, trial 0 the defaults."""

    def __init__(
        self,
        spaces: dict[str, Space],
        defaults: dict[str, Any],
        direction: str,
        budget: int,
        seed: int,
        sampler: str = "auto",
    ):
        if sampler not in SAMPLERS:
            raise ValueError(f"sampler {sampler!r} is not one of {', '.join(SAMPLERS)}")
        self.spaces = dict(spaces)
        self.defaults = {k: defaults.get(k) for k in spaces}
        self.direction = direction
        self.budget = budget
        self.seed = seed
        self.dists = {k: distribution(s) for k, s in self.spaces.items()}
        self.grid = make_grid(self.spaces, budget - 1) if sampler in ("auto", "grid") else None
        if sampler == "grid" and self.grid is None:
            raise ValueError(
                f"a grid of {budget - 1} points cannot cover parameters {', '.join(spaces)} "
                "(a grid takes one or two parameters, each Choice or IntRange smaller than the "
                "budget); use the TPE sampler"
            )
        if sampler == "auto" and len(self.spaces) > 2:
            self.grid = None
        self.kind = "grid" if self.grid is not None else "tpe"
        n_startup = min(10, max(2, budget // 3))
        if self.grid is not None:
            opt_sampler = _BatchGrid(self.grid, seed=seed)
            self.options: dict[str, Any] = {"grid": self.grid, "seed": seed}
        else:
            opt_sampler = optuna.samplers.TPESampler(
                seed=seed, n_startup_trials=n_startup, multivariate=True, constant_liar=True
            )
            self.options = {"seed": seed, "n_startup_trials": n_startup, "multivariate": True,
                            "constant_liar": True}  # fmt: skip
        self._study = optuna.create_study(
            direction="maximize" if direction == "higher" else "minimize", sampler=opt_sampler
        )
        self.records: list[TrialRecord] = []
        self._pending: dict[int, optuna.trial.Trial | None] = {}
        self._seen: dict[tuple, int] = {}
        self._worst: float | None = None

    # ------------------------------------------------------------ asking
    @property
    def asked(self) -> int:
        return len(self.records)

    def exhausted(self) -> bool:
        """The budget is spent, or every grid point has been asked."""
        if self.asked >= self.budget:
            return True
        return self.grid is not None and self.asked >= 1 + math.prod(map(len, self.grid.values()))

    def ask(self, n: int) -> list[TrialRecord]:
        """Up to ``n`` new trials (fewer when the budget or the grid runs out)."""
        out = []
        while len(out) < n and not self.exhausted():
            number = self.asked
            if number == 0:
                params = dict(self.defaults)
                told = all(contains(self.spaces[k], v) for k, v in params.items())
                trial = None
                if told:
                    self._study.enqueue_trial(params)
                    trial = self._study.ask(self.dists)
                rec = TrialRecord(0, params, "default")
            else:
                trial = self._study.ask(self.dists)
                params = {k: round_value(self.spaces[k], trial.params[k]) for k in self.spaces}
                rec = TrialRecord(number, params, "sampled")
            key = tuple(sorted((k, repr(v)) for k, v in params.items()))
            if key in self._seen:
                rec.origin = f"repeat of trial {self._seen[key]}"
            else:
                self._seen[key] = number
            self._pending[number] = trial
            self.records.append(rec)
            out.append(rec)
        return out

    def repeat_of(self, rec: TrialRecord) -> TrialRecord | None:
        """The earlier trial whose values ``rec`` repeats (None: a new configuration)."""
        if not rec.origin.startswith("repeat of trial "):
            return None
        return self.records[int(rec.origin.rsplit(" ", 1)[1])]

    # ------------------------------------------------------------ telling
    def tell(self, rec: TrialRecord, result: TrialResult) -> None:
        rec.result = result
        trial = self._pending.pop(rec.number)
        if trial is None:
            return
        value = result.value
        if math.isfinite(value):
            self._worst = value if self._worst is None else (
                min(self._worst, value) if self.direction == "higher" else max(self._worst, value)
            )  # fmt: skip
        else:  # no value: infeasible anyway; told as the worst seen (unused by TPE's ranking)
            value = self._worst if self._worst is not None else 0.0
        trial.set_constraint(CONSTRAINT, float(result.violation))
        self._study.tell(trial, value)

    # ------------------------------------------------------------ the result
    def winner(self) -> TrialRecord | None:
        return winner(self.records, self.direction)

    def record(self) -> dict:
        """The study as run.json records it (the space, the sampler, every trial)."""
        return {
            "space": {k: space_record(s) for k, s in self.spaces.items()},
            "defaults": self.defaults,
            "budget": self.budget,
            "sampler": self.kind,
            "sampler_options": self.options,
            "optuna": optuna.__version__,
            "trial_log": [r.to_dict() for r in self.records],
        }


def winner(records: list[TrialRecord], direction: str) -> TrialRecord | None:
    """The best admissible trial: the best value in ``direction``, then the shortest median
    solve time, then the earliest; None when no trial is admissible (an inadmissible trial
    never wins)."""
    ok = [r for r in records if r.result is not None and r.result.admissible]
    if not ok:
        return None
    sign = -1.0 if direction == "higher" else 1.0

    def key(r: TrialRecord):
        t = r.result.time_s
        return (sign * r.result.value, t if math.isfinite(t) else math.inf, r.number)

    return min(ok, key=key)
