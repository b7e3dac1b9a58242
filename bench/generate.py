"""Generated held-out instances (issue 24 §1): each family's seeded generator
(``Family.generate``, ``problems/<family>/generate.py``) over a list of robots, turned into a
suite of fully resolved instances: the TOML text of one (``trajbench generate ... >
suite.toml``), which ``trajbench run --suite suite.toml`` runs without the generator, or the
suite itself (:func:`bench.suites.generated_suite`, the built-in suite ``generated``).

Seeds. Instance ``index`` of family F on robot R under ``seed`` S is drawn from its own
stream, ``numpy.random.default_rng([S, index, draw, crc32(F), crc32(R)])``: it does not
depend on ``count``, on the other robots or families asked for, or on the order they are
given in, and two seeds give independent instances, so a train set and a test set are two
seeds (issue 27). Its name says all four: ``F-R-sS-index`` (``F-sS-index`` for a family
without a robot, synthesis).

Validity. Every instance is resolved and checked by the family's own ``validate`` (the
parameters type-checked, reachability included) before it is kept; one that fails is drawn
again (``draw`` + 1), at most :data:`MAX_DRAWS` times, then left out with the reason. A
generator's ValueError is drawn again too (at most :data:`GENERATOR_DRAWS` times): when every
draw of a robot's first instance raises, the robot cannot run the family (too few joints, no
dynamics, not redundant) and is skipped with the generator's reason;
:attr:`GeneratedSet.skipped` lists both.
"""

from __future__ import annotations

import json
import math
import tomllib
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .registry import Family, InputError, families, get_family

#: draws of one instance before it is left out (each checked by the family's validate) ...
MAX_DRAWS = 10
#: ... of which at most this many may end in the generator's own ValueError (it gave up, or
#: the robot cannot run the family: so when every draw of a robot's first instance does)
GENERATOR_DRAWS = 3
#: the built-in ``generated`` suite and the nightly's generated share: one instance of every
#: family on every roster robot that can run it, seed GENERATED_SEED (a fixed seed: the
#: nightly's cases are the same instances every night, so compare matches them; the seeds
#: that develop or judge a method are others, README "Generated instances")
GENERATED_SEED = 2024
#: what the generated suite costs (measured: README "Generated instances")
GENERATED_TIME = (
    "about 10 min with --workers 2 the first time on a machine, compiling collocation's NLPs; "
    "4-5 min once they are in the compile cache"
)


@dataclass(frozen=True)
class GeneratedInstance:
    """One generated instance: its family, name, robot (the name a suite gives it; "" for a
    family without a robot), seed, index and resolved parameters."""

    family: str
    name: str
    robot: str
    seed: int
    index: int
    params: dict


@dataclass(frozen=True)
class Skip:
    """A (family, robot) left out, or one instance given up on (``index`` ≥ 0), and why."""

    family: str
    robot: str
    reason: str
    index: int = -1

    def line(self) -> str:
        what = f"{self.family} on {self.robot}" if self.robot else self.family
        if self.index >= 0:
            return f"{what}: instance {self.index} left out (no valid draw): {self.reason}"
        return f"{what}: skipped: {self.reason}"


@dataclass
class GeneratedSet:
    """What :func:`generate_set` drew: the instances, what was left out, and how."""

    seed: int
    count: int
    instances: list[GeneratedInstance] = field(default_factory=list)
    skipped: list[Skip] = field(default_factory=list)
    command: str = ""

    def selections(self) -> list[dict]:
        """Per family and default backend, the ``[[case]]`` of the set: every method of the
        family at its defaults, on its default backend only, on every instance drawn."""
        out = []
        for fam_name in dict.fromkeys(g.family for g in self.instances):
            names = [g.name for g in self.instances if g.family == fam_name]
            for backend, methods in _default_backend_groups(get_family(fam_name)).items():
                out.append(
                    {"family": fam_name, "instances": names, "methods": methods,
                     "backends": [backend]}
                )  # fmt: skip
        return out

    def toml(self, name: str = "generated") -> str:
        """The set as a TOML suite file (``trajbench run --suite``): every instance's every
        parameter written out, so it runs and reproduces without the generator."""
        lines = [
            f"# {self.command or 'trajbench generate'}",
            (
                f"# seed {self.seed}, {self.count} per family and robot; an instance's name "
                "is family-robot-sSEED-INDEX"
            ),
        ]
        lines += [f"# {s.line()}" for s in self.skipped]
        lines += ["", f"name = {toml_value(name)}"]
        robots: dict[str, dict] = {}
        for g in self.instances:
            rb = g.params.get("robot")
            if isinstance(rb, dict):
                robots[rb["name"]] = rb
        for d in robots.values():
            lines += ["", "[[robot]]"] + [f"{k} = {toml_value(v)}" for k, v in d.items()]
        for g in self.instances:
            lines += ["", "[[instance]]", f"family = {toml_value(g.family)}"]
            lines.append(f"name = {toml_value(g.name)}")
            for k, v in g.params.items():
                if v is None:
                    continue
                v = v["name"] if isinstance(v, dict) and k == "robot" else v
                lines.append(f"{k} = {toml_value(v)}")
        for sel in self.selections():
            lines += ["", "[[case]]"] + [f"{k} = {toml_value(v)}" for k, v in sel.items()]
        return "\n".join(lines) + "\n"


def _default_backend_groups(fam: Family) -> dict[str, list[str]]:
    """The family's methods grouped by their default backend (so each runs there only), and,
    where a peer runs on a backend of its own users' interface (pink on qpsolvers:daqp), every
    method of ours that accepts that backend beside it: the like-for-like rows, so a peer's
    ratio is never only against our fastest interface."""
    from . import backends as bk

    out: dict[str, list[str]] = {}
    for m in fam.methods.values():
        out.setdefault(m.default_backend, []).append(m.name)
    for peer in (m for m in fam.methods.values() if m.peer):
        b = peer.default_backend
        for m in fam.methods.values():
            if not m.peer and m.name not in out[b] and bk.accepts(m.backends, b):
                out[b].append(m.name)
    return out


def toml_value(v: Any) -> str:
    """A parameter value as TOML text that reads back to the same value (floats by repr,
    inline tables for dicts; None has no TOML form and is left out of lists and tables).
    The one TOML writer of the suite: generated suites, ``tuned.toml``, the CLI's sweeps."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        inner = ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items() if x is not None)
        return "{ " + inner + " }" if inner else "{}"
    raise TypeError(f"no TOML form for {v!r}")


def toml_key(k: str) -> str:
    """A TOML key: bare where TOML allows it, else quoted."""
    bare = k.replace("_", "").replace("-", "").isalnum() and k.isascii()
    return k if bare else json.dumps(k)


def instance_name(family: str, robot: str, seed: int, index: int) -> str:
    """``family-robot-sSEED-INDEX`` (``family-sSEED-INDEX`` without a robot)."""
    return "-".join([family] + ([robot] if robot else []) + [f"s{seed}", str(index)])


def instance_rng(family: str, robot: str, seed: int, index: int, draw: int) -> np.random.Generator:
    """The stream of one draw of one instance (module docstring)."""
    key = [seed, index, draw, zlib.crc32(family.encode()), zlib.crc32(robot.encode())]
    return np.random.default_rng(key)


def parse_setting(text: str) -> tuple[str, Any]:
    """``key=value`` (the value in TOML syntax: 1000, 1e-6, "nominal", [0.1, 0.2]; a bare word
    is a string) -> (key, value); InputError if malformed."""
    key, sep, val = text.partition("=")
    key, val = key.strip(), val.strip()
    if not sep or not key or not val:
        raise InputError(f"--set '{text}': expected KEY=VALUE (e.g. targets=1000)")
    try:
        return key, tomllib.loads(f"v = {val}")["v"]
    except tomllib.TOMLDecodeError:
        return key, val


def _robot_label(robot: str | dict) -> str:
    return robot["name"] if isinstance(robot, dict) else robot


def _takes_robot(fam: Family) -> bool:
    return any(p.name == "robot" for p in fam.params)


def _check_settings(fams: list[Family], settings: dict[str, Any]) -> None:
    """Every ``--set`` key is a parameter of some selected family and its value has that
    parameter's type (InputError otherwise)."""
    for k, v in settings.items():
        owners = [f for f in fams if any(p.name == k for p in f.params)]
        if not owners:
            known = sorted({p.name for f in fams for p in f.params})
            raise InputError(
                f"--set {k}: no selected family has a parameter '{k}' (they have: "
                + ", ".join(known)
                + ")"
            )
        for f in owners:
            next(p for p in f.params if p.name == k).check(v, f"--set ({f.name})")


def generate_set(
    family: Sequence[str] | None = None,
    robot: Sequence[str | dict] | None = None,
    count: int = 1,
    seed: int = 0,
    settings: dict[str, Any] | None = None,
    command: str = "",
) -> GeneratedSet:
    """Draw ``count`` instances per family × robot (module docstring).

    ``family``: names (default: every family with a generator); ``robot``: names or
    definitions (default: the roster, problems/robots/roster.py); ``settings``: parameter
    values set on every instance of the families that have them (``targets = 1000``), before
    the family's validate. InputError on bad input, on a family without a generator that was
    named, and when nothing can be generated (every robot named left out: the reasons)."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise InputError(f"--count must be a positive integer, got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"--seed must be a non-negative integer, got {seed!r}")
    if family:
        fams = [get_family(f) for f in dict.fromkeys(family)]
        lacking = [f.name for f in fams if f.generate is None]
        if lacking:
            have = [f.name for f in families().values() if f.generate is not None]
            raise InputError(
                f"family {lacking[0]} has no generator (problems/{lacking[0]}/generate.py); "
                f"families with one: {', '.join(have) or 'none'}"
            )
    else:
        fams = [f for f in families().values() if f.generate is not None]
    without = [f.name for f in families().values() if f.generate is None and not family]
    settings = dict(settings or {})
    _check_settings(fams, settings)
    if robot:
        robots = _checked_robots(robot)
    else:
        from problems.robots.roster import roster

        robots = [r.name for r in roster()]
    out = GeneratedSet(seed, count, command=command)
    out.skipped += [
        Skip(f, "", "the family has no generator (problems/<family>/generate.py)") for f in without
    ]
    for fam in fams:
        over = {k: v for k, v in settings.items() if any(p.name == k for p in fam.params)}
        for rb in robots if _takes_robot(fam) else [None]:
            _draw_robot(out, fam, rb, over)
    _refuse_empty(out, fams, named=bool(family) and bool(robot))
    return out


def _checked_robots(robot: Sequence[str | dict]) -> list[str | dict]:
    """The robots named, each checked as an instance's robot parameter is (InputError)."""
    from .registry import _robot_value

    out, seen = [], set()
    for rb in robot:
        v = _robot_value(rb, "--robot")
        if _robot_label(v) not in seen:
            seen.add(_robot_label(v))
            out.append(v)
    return out


def _draw_robot(out: GeneratedSet, fam: Family, rb: str | dict | None, over: dict) -> None:
    """``out.count`` instances of ``fam`` on ``rb`` appended to ``out`` (or the skips).

    A draw the family's validate refuses is drawn again (at most MAX_DRAWS draws); a draw the
    generator itself gives up on (ValueError) too, at most GENERATOR_DRAWS times: when every
    draw of the first instance raises, the robot cannot run the family and is skipped."""
    label = _robot_label(rb) if rb is not None else ""
    for index in range(out.count):
        name = instance_name(fam.name, label, out.seed, index)
        reason, raised = "", 0
        for draw in range(MAX_DRAWS):
            rng = instance_rng(fam.name, label, out.seed, index, draw)
            try:
                params = fam.generate(rng, rb)
            except ValueError as e:
                reason, raised = _one_line(e), raised + 1
                if raised < GENERATOR_DRAWS:
                    continue
                if index == 0 and raised == draw + 1:  # every draw: the robot cannot run it
                    out.skipped.append(Skip(fam.name, label, reason))
                    return
                break
            try:
                resolved = fam.resolve_params({**params, **over}, name)
            except InputError as e:
                reason = _one_line(e).removeprefix(f"{name}: ")
                continue
            out.instances.append(
                GeneratedInstance(fam.name, name, label, out.seed, index, resolved)
            )
            break
        if not out.instances or out.instances[-1].name != name:
            out.skipped.append(Skip(fam.name, label, reason, index))


def _one_line(e: Exception) -> str:
    return " ".join(str(e).split())


def _refuse_empty(out: GeneratedSet, fams: list[Family], named: bool) -> None:
    """InputError when the whole request yields no instance, or a family named with the
    robots named does (an explicit request for robots that cannot run it)."""
    for fam in fams:
        if any(g.family == fam.name for g in out.instances):
            continue
        if named or not out.instances:
            why = "; ".join(
                (f"{s.robot}: " if s.robot else "") + s.reason
                for s in out.skipped
                if s.family == fam.name
            )
            raise InputError(
                f"no {fam.name} instance can be generated for the robots asked ({why})"
            )


def generated_set() -> GeneratedSet:
    """The set of the built-in suite ``generated`` (and the nightly's generated share):
    :data:`GENERATED_SEED`, one instance of every family with a generator on every roster
    robot that can run it."""
    return generate_set(seed=GENERATED_SEED, count=1, command="the built-in suite generated")
