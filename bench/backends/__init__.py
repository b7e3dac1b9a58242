"""Every backend the suite knows, by kind, with availability (qpsolvers-style guarded registration).

Kinds: ``qp`` (bench/backends/qp.py: ``qpsolvers:*``, ``direct:*``, ``casadi:<conic>``), ``nlp``
(bench/backends/nlp.py: ``casadi:<nlpsol>``), ``numpy`` (closed forms), and whatever a family
declares in ``Family.extra_backends`` (``toppra:seidel``, peers, compiled paths). A missing
solver is never an error: it is listed as unavailable with the reason.

Families call :func:`make_qp` (not ``qp.qp_backend`` directly) so that the fault-injecting test
backends (``test:raise|abort|hang|nan``, enabled by ``TRAJBENCH_TEST_BACKENDS=1``) reach them.
"""

from __future__ import annotations

from collections.abc import Callable

from ..registry import BACKEND_KINDS, test_fixtures_enabled
from .base import BackendInfo  # one record type for every kind of backend

_EXTRA: dict[str, tuple[str, Callable[[], tuple[bool, str, str]]]] = {}
_TABLE: list[BackendInfo] | None = None


def register_backend(name: str, kind: str, probe: Callable[[], tuple[bool, str, str]]) -> None:
    """Register a backend of no family (``probe() -> (available, version, reason)``); a family
    declares its own in ``Family.extra_backends`` instead."""
    global _TABLE
    _EXTRA[name] = (kind, probe)
    _TABLE = None


register_backend("numpy", "numpy", lambda: (True, __import__("numpy").__version__, ""))


def backend_table() -> list[BackendInfo]:
    """Every known backend with availability, version and the reason when unavailable."""
    global _TABLE
    if _TABLE is None:
        from ..registry import families
        from . import nlp, qp

        rows = list(qp._registry().values()) + nlp.nlp_backend_infos()
        extra = [(n, kind, probe) for n, (kind, probe) in _EXTRA.items()]
        extra += [(b.name, b.kind, b.probe) for f in families().values() for b in f.extra_backends]
        for name, kind, probe in extra:
            try:
                ok, version, reason = probe()
            except Exception as e:  # a broken probe is an unavailable backend, not an error
                ok, version, reason = False, "", f"{type(e).__name__}: {e}"
            rows.append(BackendInfo(name, kind, ok, version, reason))
        from ..plugins import plugins  # a backend plugin that does not import: one row

        rows += [
            BackendInfo(f"{p.name}:*", "plugin", False, p.source, p.reason, package=p.package)
            for p in plugins("trajbench.backends")
            if not p.available
        ]
        _TABLE = rows
    if test_fixtures_enabled():  # decided per call, never cached: tests toggle it
        from .faults import FAULTS

        return _TABLE + [BackendInfo(f"test:{f}", "qp", True, "test", "") for f in FAULTS]
    return _TABLE


def backend_names(kind: str | None = None, available_only: bool = True) -> list[str]:
    return [
        b.name
        for b in backend_table()
        if (kind is None or b.kind == kind) and (b.available or not available_only)
    ]


def is_available(name: str) -> bool:
    return any(b.name == name and b.available for b in backend_table())


KINDS = BACKEND_KINDS


def expand(tokens: tuple[str, ...] | list[str]) -> list[str]:
    """Concrete available backend names for a method's accepted tokens (kinds or names). A
    kind never expands to the fault-injecting ``test:*`` backends: they run only where named
    (a nightly with a planted slowdown, which needs TRAJBENCH_TEST_BACKENDS=1, would otherwise
    add a hanging backend to every selection that lists no backends)."""
    out: list[str] = []
    for tok in tokens:
        if tok in KINDS:
            names = [n for n in backend_names(tok) if not n.startswith("test:")]
        else:
            names = [tok] if is_available(tok) else []
        out += [n for n in names if n not in out]
    return out


def accepts(tokens: tuple[str, ...] | list[str], name: str) -> bool:
    """Does a method with these accepted tokens accept backend ``name`` (available or not)?"""
    kinds = {b.kind for b in backend_table() if b.name == name}  # casadi:fatrop is qp and nlp
    return name in tokens or bool(kinds & set(tokens))


#: bench/export.py sets this to wrap every QP backend made while it records a method's QPs
QP_WRAPPER: Callable | None = None


def make_qp(name: str, settings: str = "default", time_limit: float | None = None):
    """A QP backend object (see bench/backends/qp.py for the uniform interface)."""
    if name.startswith("test:") and test_fixtures_enabled():
        from .faults import fault_backend

        return fault_backend(name)
    from .qp import qp_backend

    made = qp_backend(name, settings, time_limit)
    return made if QP_WRAPPER is None else QP_WRAPPER(made)
