"""Backends and families from installed plugins (entry-point groups ``trajbench.backends`` and
``trajbench.families``; robots: ``trajbench.robots``, read by the engine).

- ``trajbench.backends``: ``name = "module:register"``, where ``register()`` returns a list of
  :class:`bench.backends.base.BackendInfo` of kind ``qp`` (factory ``(settings=, time_limit=)``
  → a :class:`bench.backends.qp.QPBackend`) or ``nlp`` (factory ``(settings=, time_limit=,
  options=)`` → an object with ``build(nlp)`` and ``solve(handle, x0, ...)`` as
  :class:`bench.backends.nlp.NLPBackend`). The QP and NLP registries add them after their own.
- ``trajbench.families``: ``name = "module:FAMILY"``, a :class:`bench.registry.Family`; its
  ``suites`` put it into ``quick`` and ``nightly`` like a built-in family.

A plugin that fails to import, or whose ``register()`` raises, is listed as unavailable with
the reason (``trajbench list plugins``), never an error. Families are taken from the entry
points by :func:`bench.registry.plugin_families`; ``bench.api.reload_plugins`` forgets them
all after the installed distributions changed. Workers load the same entry points,
so a plugin must be importable in the environment the workers run in.
"""

from __future__ import annotations

from problems.robots.plugins import GROUPS, Plugin, clear, plugins

from .backends.base import BackendInfo, exc_text

__all__ = ["GROUPS", "Plugin", "backend_infos", "broken", "clear", "plugins"]

_BACKENDS: list[BackendInfo] | None = None


def _registered() -> list[BackendInfo]:
    """Every backend the ``trajbench.backends`` plugins register, stamped with their package;
    a plugin whose ``register()`` fails becomes one unavailable row ``<entry point>:*``."""
    global _BACKENDS
    if _BACKENDS is None:
        rows: list[BackendInfo] = []
        for p in plugins("trajbench.backends"):
            if not p.available:
                continue
            try:
                infos = list(p.obj())
                bad = [i for i in infos if not isinstance(i, BackendInfo)]
                if bad:
                    raise TypeError(f"register() returned {type(bad[0]).__name__}, not BackendInfo")
            except Exception as e:  # noqa: BLE001 - a broken plugin is listed, never fatal
                rows.append(BackendInfo(f"{p.name}:*", "qp", False, p.source, exc_text(e)))
                continue
            for i in infos:
                rows.append(
                    BackendInfo(i.name, i.kind, i.available, i.version or p.source, i.reason,
                                i.factory, package=p.package)
                )  # fmt: skip
        _BACKENDS = rows
    return _BACKENDS


def backend_infos(kind: str) -> list[BackendInfo]:
    """The plugin backends of one kind (``qp`` or ``nlp``), available or not."""
    return [b for b in _registered() if b.kind == kind]


def broken() -> list[Plugin]:
    """Every plugin entry point that did not load, in group order (for listings)."""
    return [p for g in GROUPS for p in plugins(g) if not p.available]
