"""Suites: built-in (`quick`, `nightly`, collected from the families; `all`, every built-in
instance × method × available backend) or TOML files (README), and the CLI filters on them.

Without ``--suite`` the filters select from ``all`` (with no filter at all, ``run`` runs
``quick``). A suite expands into a list of :class:`bench.case.CaseSpec`, one per case ×
repeat. Every name is checked here, before anything runs, so bad input exits 2 with one line
("did you mean" for a near miss, the accepted names per family) and nothing is measured; an
empty selection says which suite it searched and where the filters would have matched.

A TOML suite may define robots (``[[robot]]`` tables, problems/robots/definitions.py); an
instance's ``robot = "NAME"`` naming one gets the robot's canonical definition in its
resolved parameters, so it reaches the workers in the case spec and is recorded in run.json.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from . import backends as bk
from .case import CaseSpec, params_key
from .names import unknown_message
from .registry import (
    Family,
    InputError,
    families,
    get_family,
    match_label,
    method_defaults,
    method_specs,
    param_summary,
    parse_method_spec,
    resolve_method,
    split_specs,
)
from .settings import PRESETS

BUILTIN = ("quick", "nightly", "all", "generated")
#: The quick suite's QP backends for every family's ``qp`` method: one solver through its own
#: API, one through qpsolvers, one casadi conic plugin (the three paths a QP can take).
QUICK_QP = ["direct:daqp", "qpsolvers:proxqp", "casadi:qpoases"]
#: The repeats of a quick-suite selection whose times the report compares (one method on
#: several backends): a timing verdict needs this many (report/comparisons.py
#: MIN_TIMING_REPEATS); the rest of the quick suite runs once and is ranked by quality only.
QUICK_TIMING_REPEAT = 3


@dataclass
class Selection:
    family: str
    instances: list[str]
    methods: list[str]
    backends: list[str] | None = None
    settings: list[str] = field(default_factory=lambda: ["default"])
    repeat: int | None = None


@dataclass
class Suite:
    name: str
    selections: list[Selection]
    repeat: int = 1
    user_instances: dict[tuple[str, str], dict] = field(default_factory=dict)  # (family, name)
    timeout: float = 600.0  # seconds per case × repeat unless --timeout says otherwise
    robots: dict[str, dict] = field(default_factory=dict)  # [[robot]] name -> definition
    # cases drawn only when the suite is expanded (the nightly's generated share): a function
    # returning the suite whose selections and instances join this one's (:meth:`complete`)
    more: Callable[[], Suite] | None = None
    tuning: dict = field(default_factory=dict)  # [tuning] of a tuned.toml (bench/tune/)

    def complete(self) -> Suite:
        """This suite with its deferred cases (``more``) joined, drawn once; itself."""
        if self.more is not None:
            extra, self.more = self.more(), None
            self.selections += extra.selections
            self.user_instances = {**self.user_instances, **extra.user_instances}
        return self


@dataclass
class Filters:
    family: list[str] | None = None
    instance: list[str] | None = None
    method: list[str] | None = None
    backend: list[str] | None = None
    settings: list[str] | None = None
    repeat: int | None = None
    timeout: float | None = None

    @classmethod
    def from_args(cls, a) -> Filters:
        """The filters of parsed ``run`` / ``nightly`` arguments (attributes ``family``, ...,
        ``timeout``; a missing one is None): values comma-separated or repeated, commas inside
        a spec's parentheses kept, ``--method`` sweeps expanded
        (:func:`bench.registry.method_specs`)."""

        def flat(v):
            return [t for x in v for t in split_specs(x)] or None if v else None

        m = getattr(a, "method", None)
        return cls(
            family=flat(getattr(a, "family", None)),
            instance=flat(getattr(a, "instance", None)),
            method=(method_specs(m) or None) if m else None,
            backend=flat(getattr(a, "backend", None)),
            settings=flat(getattr(a, "settings", None)),
            repeat=getattr(a, "repeat", None),
            timeout=getattr(a, "timeout", None),
        )

    @property
    def selects(self) -> bool:
        """Does any filter narrow the selection (repeat and timeout do not)?"""
        return any((self.family, self.instance, self.method, self.backend, self.settings))

    def describe(self) -> str:
        """The filters as the command line spells them."""
        parts = []
        for k in ("family", "instance", "method", "backend", "settings"):
            v = getattr(self, k)
            if v:
                parts.append(f"--{k} {','.join(v)}")
        return " ".join(parts)


def builtin_suite(name: str, flt: Filters | None = None, generated: bool = True) -> Suite:
    """``quick`` and ``nightly`` as the families declare them (the nightly with the generated
    set too, :data:`NIGHTLY_GENERATED_REPEAT` repeats, unless ``generated`` is false: its
    instances are drawn, which takes a while); ``all``: every built-in instance × method ×
    available backend at the settings ``flt`` names (default: default); ``generated``:
    :func:`generated_suite`."""
    if name == "generated":
        return generated_suite()
    sels: list[Selection] = []
    for fam in families().values():
        if name == "all":
            sels.append(
                Selection(
                    fam.name,
                    list(fam.instances),
                    list(fam.methods),
                    None,
                    list((flt and flt.settings) or ["default"]),
                )
            )
            continue
        for s in fam.suites.get(name, []):
            sels.append(
                Selection(
                    fam.name,
                    list(s["instances"]),
                    list(s["methods"]),
                    s.get("backends"),
                    list(s.get("settings", ["default"])),
                    s.get("repeat"),
                )
            )
    # the nightly's limit keeps one pathological solver from eating the night; a timed-out case
    # is not repeated (bench/runner.py)
    return Suite(
        name,
        sels,
        repeat=5 if name == "nightly" else 1,
        timeout=60.0 if name == "nightly" else 600.0,
        # the generated set, the same instances every night (bench/generate.py), drawn when
        # the suite is expanded (not to name it, nor to refuse bad input first)
        more=_nightly_generated if name == "nightly" and generated else None,
    )


def _nightly_generated() -> Suite:
    """The nightly's generated share: the generated suite at NIGHTLY_GENERATED_REPEAT."""
    gen = generated_suite()
    for sel in gen.selections:
        sel.repeat = NIGHTLY_GENERATED_REPEAT
    return gen


#: repeats of the generated set's cases in the nightly (each family's built-in share has its own)
NIGHTLY_GENERATED_REPEAT = 3
_GENERATED: Suite | None = None


def generated_suite() -> Suite:
    """The built-in suite ``generated`` (bench/generate.py ``generated_set``: a fixed seed, one
    instance of every family on every roster robot that can run it, every method at its
    defaults on its default backend); drawn once per process."""
    global _GENERATED
    if _GENERATED is None:
        from .generate import generated_set

        _GENERATED = suite_of(generated_set(), "generated")
    return Suite(
        _GENERATED.name,
        [Selection(**vars(s)) for s in _GENERATED.selections],
        user_instances=dict(_GENERATED.user_instances),
    )


def suite_of(gs, name: str, repeat: int = 1, timeout: float = 600.0) -> Suite:
    """A :class:`bench.generate.GeneratedSet` as a suite (the cases its TOML would hold)."""
    sels = [
        Selection(c["family"], c["instances"], c["methods"], c["backends"]) for c in gs.selections()
    ]
    user = {(g.family, g.name): g.params for g in gs.instances}
    return Suite(name, sels, repeat=repeat, user_instances=user, timeout=timeout)


def load_suite(name_or_file: str | None, flt: Filters | None = None) -> Suite:
    """The suite ``--suite`` names; without one, ``all`` when a filter selects, else ``quick``."""
    if name_or_file is None:
        name_or_file = "all" if flt is not None and flt.selects else "quick"
    if name_or_file in BUILTIN:
        return builtin_suite(name_or_file, flt)
    path = Path(name_or_file)
    if not name_or_file.endswith(".toml"):
        raise InputError(
            unknown_message("suite", name_or_file, BUILTIN) + " or a path to a .toml file"
        )
    if not path.is_file():
        raise InputError(f"suite file '{name_or_file}' does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: malformed TOML: {e}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    return parse_toml_suite(data, str(path))


def _req(d: dict, key: str, kind: type, where: str, default=None):
    if key not in d:
        if default is not None:
            return default
        raise InputError(f"{where}: missing required key '{key}'")
    v = d[key]
    if kind is list:
        if isinstance(v, str):
            v = [v]
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v) or not v:
            raise InputError(f"{where}: '{key}' must be a non-empty list of strings, got {v!r}")
    elif kind is int:
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise InputError(f"{where}: '{key}' must be a positive integer, got {v!r}")
    elif kind is str and not isinstance(v, str):
        raise InputError(f"{where}: '{key}' must be a string, got {v!r}")
    return v


def _tables(data: dict, key: str, where: str) -> list:
    t = data.get(key, [])
    if not isinstance(t, list):
        raise InputError(f"{where}: '{key}' must be an array of tables ([[{key}]])")
    return t


def _robots(data: dict, where: str) -> dict[str, dict]:
    """The suite's ``[[robot]]`` tables as canonical definitions (URDF paths relative to the
    suite file's folder), each checked by building it."""
    from problems.robots import robot_definition

    out: dict[str, dict] = {}
    for i, t in enumerate(_tables(data, "robot", where)):
        w = f"{where}: [[robot]] #{i + 1}"
        if not isinstance(t, dict):
            raise InputError(f"{w}: must be a table")
        try:
            d = robot_definition(t, Path(where).parent)
        except ValueError as e:
            raise InputError(f"{w}: {e}") from None
        if d["name"] in out:
            raise InputError(f"{w}: a robot named '{d['name']}' is already defined above")
        out[d["name"]] = d
    return out


def parse_toml_suite(data: dict, where: str) -> Suite:
    allowed = ("name", "repeat", "settings", "timeout", "robot", "instance", "case", "tuning")
    for k in data:
        if k not in allowed:
            raise InputError(f"{where}: " + unknown_message("top-level key", k, allowed))
    name = _req(data, "name", str, where, default=Path(where).stem)
    repeat = _req(data, "repeat", int, where, default=1)
    settings = _req(data, "settings", list, where, default=["default"])
    robots = _robots(data, where)
    user: dict[tuple[str, str], dict] = {}
    for i, t in enumerate(_tables(data, "instance", where)):
        w = f"{where}: [[instance]] #{i + 1}"
        if not isinstance(t, dict):
            raise InputError(f"{w}: must be a table")
        fam = get_family(_req(t, "family", str, w))
        nm = _req(t, "name", str, w)
        over = {k: v for k, v in t.items() if k not in ("family", "name")}
        rb = over.get("robot")
        if isinstance(rb, str) and rb in robots:
            over["robot"] = robots[rb]
        elif isinstance(rb, dict):  # an inline definition: its URDF path is the suite's too
            from problems.robots import robot_definition

            try:
                over["robot"] = robot_definition({"name": nm, **rb}, Path(where).parent)
            except ValueError as e:
                raise InputError(f"{w} ('{nm}'): parameter 'robot': {e}") from None
        user[(fam.name, nm)] = fam.resolve_params(over, f"{w} ('{nm}')")
    cases = data.get("case", [])
    if not isinstance(cases, list) or not cases:
        raise InputError(f"{where}: no [[case]] tables: a suite needs at least one case")
    case_keys = ("family", "instances", "methods", "backends", "settings", "repeat")
    sels = []
    for i, t in enumerate(cases):
        w = f"{where}: [[case]] #{i + 1}"
        if not isinstance(t, dict):
            raise InputError(f"{w}: must be a table")
        extra = sorted(set(t) - set(case_keys))
        if extra:
            raise InputError(f"{w}: " + unknown_message("key", extra[0], case_keys))
        fam = get_family(_req(t, "family", str, w))
        methods = method_specs(_req(t, "methods", list, w, default=list(fam.methods)))
        for m in methods:  # each spec in its family, the error naming the table
            try:
                resolve_method(fam, m)
            except InputError as e:
                raise InputError(f"{w}: {e}") from None
        sels.append(
            Selection(
                fam.name,
                _req(t, "instances", list, w),
                methods,
                _req(t, "backends", list, w) if "backends" in t else None,
                _req(t, "settings", list, w, default=settings),
                _req(t, "repeat", int, w) if "repeat" in t else None,
            )
        )
    timeout = data.get("timeout", 600.0)
    if (
        isinstance(timeout, bool)
        or not isinstance(timeout, (int, float))
        or not (math.isfinite(timeout) and timeout > 0)
    ):
        raise InputError(
            f"{where}: 'timeout' must be a positive number of seconds, got {timeout!r}"
        )
    tuning = data.get("tuning", {})  # written by trajbench tune, recorded in run.json
    if not isinstance(tuning, dict):
        raise InputError(f"{where}: 'tuning' must be a table ([tuning]), got {tuning!r}")
    return Suite(
        name,
        sels,
        repeat=repeat,
        user_instances=user,
        timeout=float(timeout),
        robots=robots,
        tuning=tuning,
    )


# ---------------------------------------------------------------- checking the filters


def _check_known(values, known, what: str, listing: str = "") -> None:
    for v in values or []:
        if v not in _flat_names(known):
            raise InputError(unknown_message(what, v, known, listing=listing))


def _flat_names(known) -> set[str]:
    if isinstance(known, dict):
        return {n for names in known.values() for n in names}
    return set(known)


def _instances_by_family(suite: Suite) -> dict[str, list[str]]:
    out = {f.name: list(f.instances) for f in families().values()}
    for fam, nm in suite.user_instances:
        out.setdefault(fam, [])
        if nm not in out[fam]:
            out[fam].append(nm)
    return out


def check_filters(flt: Filters, suite: Suite) -> None:
    """Every name of the filters exists somewhere (InputError with "did you mean" if not)."""
    suite.complete()
    fams = families()
    _check_known(flt.family, list(fams), "family")
    _check_known(flt.settings, list(PRESETS), "settings")
    all_backends = list(dict.fromkeys(b.name for b in bk.backend_table()))
    _check_known(flt.backend, all_backends, "backend", "trajbench list backends --all")
    if flt.instance:
        _check_known(
            flt.instance, _instances_by_family(suite), "instance", "trajbench list instances"
        )
    if flt.method:
        by_fam = {f.name: list(f.methods) for f in fams.values()}
        _check_known(
            [parse_method_spec(m)[0] for m in flt.method],
            by_fam,
            "method",
            "trajbench list methods",
        )
        method_filter(flt, suite)  # a spec's parameters, in the families it applies to
    if flt.timeout is not None and not (math.isfinite(flt.timeout) and flt.timeout > 0):
        raise InputError(f"--timeout must be a positive number of seconds, got {flt.timeout}")


# ---------------------------------------------------------------- expanding


def _filter_families(flt: Filters, suite: Suite) -> tuple[list[Family], str]:
    """The families a method filter is read in: those ``--family`` names, else those that
    hold an instance ``--instance`` names, else every family; and how they were chosen
    ("" for every family)."""
    fams = families()
    if flt.family:
        return [fams[f] for f in flt.family if f in fams], "--family"
    if flt.instance:
        by = _instances_by_family(suite)
        owners = [f for f in fams.values() if set(flt.instance) & set(by.get(f.name, ()))]
        if owners:
            return owners, "--instance"
    return list(fams.values()), ""


def method_filter(flt: Filters, suite: Suite) -> dict[str, list[str]]:
    """Per family, the ``--method`` specs that apply to it. A spec is resolved in each
    family that holds its method among those the filters name or imply (:func:`_filter_
    families`): a plain name applies to every one; a spec with parameters to each family whose
    method takes them — InputError, in one line naming the family and the parameters its
    method accepts, when one of them does not (ik_targets' ``dls`` takes ``lam``,
    ik_tracking's ``k``: ``dls(k=0.01)`` needs ``--family ik_tracking`` when both families
    are in the selection)."""
    cands, how = _filter_families(flt, suite)
    out: dict[str, list[str]] = {f.name: [] for f in cands}
    for spec in flt.method or []:
        name, kw = parse_method_spec(spec)
        owners = [f for f in cands if name in f.methods]
        if not kw:
            for f in owners:
                out[f.name].append(spec)
            continue
        good, bad = [], []
        for f in owners:
            try:
                resolve_method(f, spec)
                good.append(f)
            except InputError as e:
                bad.append((f, str(e)))
        if bad:
            takers = [
                f.name
                for f in families().values()
                if f not in good and name in f.methods and _resolves(f, spec)
            ]
            if len(good) + len(bad) > 1:  # several families: say whose spec it is
                takes = "; ".join(
                    f"{_of(f.name)} takes {param_summary(f.methods[name])}"
                    for f in [*good, *(b[0] for b in bad)]
                )
                head = (
                    f"method '{spec}' is ambiguous: "
                    if good
                    else f"method '{spec}': no {name} of "
                    + " or ".join(f.name for f, _ in bad)
                    + " takes these parameters: "
                )
                if good:
                    head += (
                        "families "
                        + " and ".join(f.name for f in [*good, *(b[0] for b in bad)])
                        + f" each have a method {name}, with other parameters: "
                    )
                tail = ""
                if good:
                    tail = (
                        f"; '{spec}' is {' and '.join(_of(f.name) for f in good)}: "
                        + ("add" if not how else "narrow the selection to")
                        + " --family "
                        + ",".join(f.name for f in good)
                    )
                raise InputError(head + takes + tail)
            fix = f" ('{spec}' is {' and '.join(_of(t) for t in takers)}: --family {','.join(takers)})"
            raise InputError(bad[0][1] + (fix if takers else ""))
        for f in good:
            out[f.name].append(spec)
    return out


def _of(name: str) -> str:
    """The possessive of a family name: ``ik_tracking's``, ``ik_targets'``."""
    return name + ("'" if name.endswith("s") else "'s")


def _resolves(fam: Family, spec: str) -> bool:
    try:
        resolve_method(fam, spec)
    except InputError:
        return False
    return True


@dataclass(frozen=True)
class _Pick:
    """One selected case × repeat before its instance parameters are resolved."""

    family: str
    instance: str
    method: str
    backend: str
    settings: str
    repeat: int


def _picks(suite: Suite, flt: Filters) -> list[_Pick]:
    """The suite's case × repeat list after the filters, by name only (no parameters).

    A ``--method`` spec the suite holds (its label, read by :func:`match_label`) selects the
    suite's cases of that spec; a plain name, every variant of the method; a spec with
    parameters the suite does not hold runs that variant where the suite runs its method
    (instances, backends and settings as the other filters leave them)."""
    suite.complete()
    all_backends = [b.name for b in bk.backend_table()]
    per_family = method_filter(flt, suite) if flt.method else {}
    out: list[_Pick] = []
    seen: set = set()
    for sel in suite.selections:
        fam = get_family(sel.family)
        if flt.family and fam.name not in flt.family:
            continue
        for s in sel.settings:
            if s not in PRESETS:
                raise InputError(unknown_message("settings", s, list(PRESETS)))
        defaults = method_defaults(fam)
        wanted = per_family.get(fam.name, [])
        held = {
            match_label(resolve_method(fam, m)[2], defaults)
            for x in suite.selections
            if x.family == fam.name
            for m in x.methods
        }
        for inst in sel.instances:
            if (fam.name, inst) not in suite.user_instances and inst not in fam.instances:
                mine = list(fam.instances) + [n for f, n in suite.user_instances if f == fam.name]
                raise InputError(
                    unknown_message("instance", inst, mine, where=f"family {fam.name}")
                )
            if flt.instance and inst not in flt.instance:
                continue
            for mspec in sel.methods:
                method, _, label = resolve_method(fam, mspec)
                specs = [mspec]
                if flt.method:
                    specs = _variants(fam, mspec, method.name, label, wanted, held, defaults)
                for spec in specs:
                    label = match_label(resolve_method(fam, spec)[2], defaults)
                    for b in _backends_for(method, sel.backends, all_backends, flt.backend):
                        if flt.backend and b not in flt.backend:
                            continue
                        for s in sel.settings:
                            if flt.settings and s not in flt.settings:
                                continue
                            n = flt.repeat or sel.repeat or suite.repeat
                            for r in range(n):
                                k = (fam.name, inst, label, b, s, r)
                                if k not in seen:
                                    seen.add(k)
                                    out.append(_Pick(fam.name, inst, spec, b, s, r))
    return out


def _variants(
    fam: Family,
    mspec: str,
    name: str,
    label: str,
    wanted: list[str],
    held: set[str],
    defaults: dict,
) -> list[str]:
    """What the method filter ``wanted`` makes of the suite's spec ``mspec`` (see
    :func:`_picks`): [] when it leaves it out."""
    out = []
    own = match_label(label, defaults)
    for w in wanted:
        wname, kw = parse_method_spec(w)
        if wname != name:
            continue
        if not kw:
            out.append(mspec)
            continue
        target = match_label(resolve_method(fam, w)[2], defaults)
        if target == own or target not in held:
            out.append(w)  # the user's words: the label states what they asked for
    return list(dict.fromkeys(out))


def _params(fam: Family, inst: str, suite: Suite) -> dict:
    if (fam.name, inst) in suite.user_instances:
        return suite.user_instances[(fam.name, inst)]
    return fam.resolve_params(dict(fam.instances[inst]), f"instance {inst}")


def expand(suite: Suite, flt: Filters) -> list[CaseSpec]:
    """The suite's case × repeat list after the CLI filters; InputError on any bad name and
    on an empty selection (saying where the filters would have matched)."""
    check_filters(flt, suite)
    picks = _picks(suite, flt)
    if not picks:
        raise InputError(_empty_message(suite, flt))
    resolved: dict[tuple[str, str], tuple] = {}
    jobs: list[CaseSpec] = []
    for p in picks:
        if (p.family, p.instance) not in resolved:
            params = _params(get_family(p.family), p.instance, suite)
            resolved[(p.family, p.instance)] = params_key(params)
        jobs.append(
            CaseSpec(
                p.family,
                p.instance,
                resolved[(p.family, p.instance)],
                p.method,
                p.backend,
                p.settings,
                p.repeat,
                flt.timeout or suite.timeout,
                series=(p.repeat == 0),
            )
        )
    return jobs


def _backends_for(
    method, listed: list[str] | None, all_backends: list[str], named=None
) -> list[str]:
    if listed is None:  # every available one; the fault-injecting test:* ones only when named
        faults = [
            b
            for b in named or ()
            if b.startswith("test:") and bk.is_available(b) and bk.accepts(method.backends, b)
        ]
        return (bk.expand(method.backends) + faults) or [method.default_backend]
    for b in listed:
        if b not in all_backends:
            raise InputError(
                unknown_message("backend", b, all_backends, listing="trajbench list backends")
            )
    mine = [b for b in listed if bk.accepts(method.backends, b)]
    return mine or [method.default_backend]


# ---------------------------------------------------------------- an empty selection, explained


def _cases(picks: list[_Pick]) -> int:
    return len({(p.family, p.instance, p.method, p.backend, p.settings) for p in picks})


def _why_nothing(flt: Filters) -> str:
    """Why no built-in case at all combines the filters: the first filter value that fits
    none of the others."""
    fams = [f for f in families().values() if not flt.family or f.name in flt.family]
    names = ", ".join(f.name for f in fams)
    for inst in flt.instance or []:
        owners = [f.name for f in families().values() if inst in f.instances]
        if owners and not any(inst in f.instances for f in fams):
            return f"instance {inst} is of family {', '.join(owners)}, not {names}"
    for m in flt.method or []:
        name = parse_method_spec(m)[0]
        owners = [f.name for f in families().values() if name in f.methods]
        if not any(name in f.methods for f in fams):
            return f"method {name} is of family {', '.join(owners)}, not {names}"
    for b in flt.backend or []:
        info = [x for x in bk.backend_table() if x.name == b]
        if info and not any(x.available for x in info):
            return f"backend {b} is not available here: {info[0].reason or 'not installed'}"
        users = [
            f"{f.name}.{m.name}"
            for f in fams
            for m in f.methods.values()
            if (not flt.method or m.name in [parse_method_spec(x)[0] for x in flt.method])
            and b in bk.expand(m.backends)
        ]
        if not users:
            takers = [
                f"{f.name}.{m.name}"
                for f in families().values()
                for m in f.methods.values()
                if b in bk.expand(m.backends)
            ]
            return f"no selected method runs on backend {b}" + (
                f" (it serves {', '.join(takers[:6])})" if takers else ""
            )
    return "no built-in case combines them"


def _empty_message(suite: Suite, flt: Filters) -> str:
    what = flt.describe() or "the suite's own cases"
    head = f"the selection is empty: no case of suite {suite.name} matches {what}"
    if suite.name == "all":
        head = f"the selection is empty: no built-in case matches {what}"
        return f"{head}: {_why_nothing(flt)} (see trajbench list instances / methods / backends)"
    elsewhere = []
    for other in ("quick", "nightly"):
        if other != suite.name:
            n = _cases(_picks(builtin_suite(other, flt, generated=False), flt))
            if n:
                elsewhere.append(f"--suite {other} holds {n} such case{'s' * (n != 1)}")
    n_all = _cases(_picks(builtin_suite("all", flt), flt))
    if n_all:
        elsewhere.append(f"drop --suite to select from all built-in cases ({n_all})")
    if not elsewhere:
        return f"{head}: {_why_nothing(flt)}"
    return f"{head}; " + ", or ".join(elsewhere)
