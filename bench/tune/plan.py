"""What a tune tunes: the methods (one study each per set of training instances), their
search spaces, the training and test instances.

- **Methods.** The cases the suite (``--suite``; default ``quick``, or ``all`` — every method —
  with ``--tune-on`` or a filter) and the filters select for the family (as ``trajbench run``
  would expand them): one study per method, on the method's default backend when the
  selection runs it there (else the first selected backend, or the one ``--backend`` names),
  from the selection's plain spec of the method when it has one (else its first spec, whose
  given parameters stay fixed). The space is every declared ``Param.space`` the spec does not
  fix; a method with none has nothing to tune (its tuned row is its default row).
- **Instances.** Without ``--tune-on``: one study per method × instance, evaluated on the same
  instance (*per instance, train = test*). With ``--tune-on A`` (``--evaluate-on B``): one
  study per method over every instance of A, evaluated on every instance of B (default: A
  again). A and B are each a suite (a built-in name, or a TOML file such as ``trajbench
  generate`` writes: its instances of the family) or instance names (built-in ones or those
  of ``--suite``). Two instances are the same when their resolved parameters are, whatever
  their names: the split says whether the test set is disjoint from the training set.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..case import params_key
from ..names import unknown_message
from ..registry import (
    Family,
    InputError,
    Space,
    get_family,
    parse_method_spec,
    resolve_method,
)
from ..suites import BUILTIN, Filters, Suite, expand, load_suite


@dataclass
class Target:
    """One study: ``method`` (its ``base`` spec) on ``backend`` × ``settings``, tuned over the
    instances ``train`` and evaluated on ``test``."""

    method: str
    base: str
    backend: str
    settings: str
    fixed: dict[str, str]  # parameters the base spec gives (text), kept in every trial
    spaces: dict[str, Space]
    defaults: dict
    train: list[str]
    test: list[str]

    @property
    def name(self) -> str:
        where = self.train[0] if len(self.train) == 1 else f"{len(self.train)} instances"
        return f"{self.method} on {self.backend} ({where})"


@dataclass
class Plan:
    family: Family
    targets: list[Target]
    train: dict[str, dict]  # training instance name -> resolved parameters
    test: dict[str, dict]  # test instance name -> resolved parameters
    per_instance: bool
    suite: str  # the suite the methods came from
    notes: list[str] = field(default_factory=list)

    @property
    def split(self) -> str:
        """``per instance``, ``disjoint``, ``train = test`` or ``overlapping``."""
        if self.per_instance:
            return "per instance"
        keys = {params_key(p) for p in self.train.values()}
        shared = sum(params_key(p) in keys for p in self.test.values())
        if shared == 0:
            return "disjoint"
        if shared == len(self.test) == len(self.train):
            return "train = test"
        return "overlapping"

    @property
    def label(self) -> str:
        """The split in words, for the report and the closing line."""
        n, m = len(self.train), len(self.test)
        s = "s" * (n != 1)
        if self.per_instance:
            return f"tuned per instance on {n} instance{s} (train = test)"
        if self.split == "disjoint":
            return f"tuned on {n} instance{s}, evaluated on {m} other{'s' * (m != 1)}"
        if self.split == "train = test":
            return f"tuned and evaluated on the same {n} instance{s} (train = test)"
        keys = {params_key(p) for p in self.train.values()}
        shared = sum(params_key(p) in keys for p in self.test.values())
        return f"tuned on {n} instance{s}, evaluated on {m}, {shared} of them also in training"


def _suite_instances(suite: Suite, fam: Family) -> dict[str, dict]:
    """A suite's instances of ``fam`` (those its cases name, then its other [[instance]]
    tables), resolved."""
    from ..suites import _params

    names: list[str] = []
    for sel in suite.selections:
        if sel.family == fam.name:
            names += [n for n in sel.instances if n not in names]
    names += [n for f, n in suite.user_instances if f == fam.name and n not in names]
    for n in names:
        if (fam.name, n) not in suite.user_instances and n not in fam.instances:
            raise InputError(
                unknown_message("instance", n, list(fam.instances), where=f"suite {suite.name}")
            )
    return {n: _params(fam, n, suite) for n in names}


def instance_set(text: str, fam: Family, src: Suite | None, option: str) -> dict[str, dict]:
    """The instances ``--tune-on`` / ``--evaluate-on`` names (InputError when it names none
    of the family's)."""
    if text in BUILTIN or text.endswith(".toml"):
        suite = load_suite(text, Filters(family=[fam.name]))
        out = _suite_instances(suite, fam)
        if not out:
            raise InputError(f"{option} {text}: the suite holds no instance of family {fam.name}")
        return out
    out: dict[str, dict] = {}
    mine = list(fam.instances) + [
        n for f, n in (src.user_instances if src else {}) if f == fam.name
    ]
    for name in [t.strip() for t in text.split(",") if t.strip()]:
        if src is not None and (fam.name, name) in src.user_instances:
            out[name] = src.user_instances[(fam.name, name)]
        elif name in fam.instances:
            out[name] = fam.resolve_params(dict(fam.instances[name]), f"instance {name}")
        else:
            raise InputError(
                f"{option}: "
                + unknown_message("instance", name, mine, where=f"family {fam.name}")
                + " or a suite (quick, nightly, all, a .toml file)"
            )
    if not out:
        raise InputError(f"{option} names no instance (instance names, or a suite)")
    return out


def _pick(specs: list[tuple[str, str, str]], method, backend_filter) -> tuple[str, str, str]:
    """The (spec, backend, settings) of a method's study among the selected cases."""
    plain = [s for s in specs if parse_method_spec(s[0])[1] == {}]
    pool = plain or specs
    base = pool[0][0]
    pool = [s for s in pool if s[0] == base]
    for want in ([*backend_filter] if backend_filter else []) + [method.default_backend]:
        for s in pool:
            if s[1] == want:
                return s
    return pool[0]


def make_plan(
    family: str,
    suite: str | None,
    flt: Filters,
    tune_on: str | None,
    evaluate_on: str | None,
) -> Plan:
    """The studies of a tune (InputError on bad input, before anything runs)."""
    fam = get_family(family)
    if not fam.primary:
        raise InputError(
            f"family {fam.name} declares no primary metric (Family.primary): tune optimises it"
        )
    if evaluate_on and not tune_on:
        raise InputError("--evaluate-on needs --tune-on (the instances to tune on)")
    if flt.family and flt.family != [fam.name]:
        raise InputError("tune takes one family: --family F")
    flt = Filters(
        family=[fam.name],
        instance=None if tune_on else flt.instance,
        method=flt.method,
        backend=flt.backend,
        settings=flt.settings,
        timeout=flt.timeout,
    )
    src_name = suite or ("all" if tune_on or flt.selects else "quick")
    src = load_suite(src_name, flt)
    jobs = expand(src, flt)
    by_method: dict[str, list[tuple[str, str, str]]] = {}
    insts: dict[str, dict] = {}
    for j in jobs:
        name = parse_method_spec(j.method)[0]
        key = (j.method, j.backend, j.settings)
        if key not in by_method.setdefault(name, []):
            by_method[name].append(key)
        insts.setdefault(j.instance, {k: _thaw(v) for k, v in j.params})
    for m in flt.method or []:
        if parse_method_spec(m)[0] not in by_method:
            raise InputError(
                f"--method {m}: suite {src.name} runs no such case of family {fam.name}"
                f" (it runs {', '.join(by_method)})"
            )
    if tune_on:
        train = instance_set(tune_on, fam, src, "--tune-on")
        test = instance_set(evaluate_on, fam, src, "--evaluate-on") if evaluate_on else train
    else:
        train = test = insts
    targets = []
    for name, specs in by_method.items():
        method = fam.methods[name]
        base, backend, settings = _pick(specs, method, flt.backend)
        fixed = parse_method_spec(base)[1]
        resolve_method(fam, base)
        spaces = {p.name: p.space for p in method.params if p.space and p.name not in fixed}
        defaults = {p.name: p.default for p in method.params if p.name in spaces}
        sets = [([i], [i]) for i in train] if not tune_on else [(list(train), list(test))]
        for tr, te in sets:
            targets.append(Target(name, base, backend, settings, fixed, spaces, defaults, tr, te))
    return Plan(fam, targets, train, test, per_instance=not tune_on, suite=src.name)


def _thaw(v):
    from ..case import thaw

    return thaw(v)
