"""Plugins by entry point: what another installed package adds without editing this repository.

Three entry-point groups (docs/architecture.md, "Plugins"): ``trajbench.backends`` (a
``register()`` returning ``BackendInfo`` records, QP or NLP), ``trajbench.families`` (a
``Family``) and ``trajbench.robots`` (a function building a ``Robot``; the entry point's name
is the robot's name). Each entry point is loaded once per process; one that fails to import
is kept as an unavailable :class:`Plugin` with the reason, never raised. This module is the
engine's (robots are engine objects); ``bench/plugins.py`` reads the other two groups with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

GROUPS = ("trajbench.backends", "trajbench.families", "trajbench.robots")
_CACHE: dict[str, list[Plugin]] = {}


@dataclass(frozen=True)
class Plugin:
    """One entry point of a plugin group: the object it names, or why it did not load."""

    group: str
    name: str
    value: str  # "module:attribute"
    package: str  # the distribution that declares it
    version: str
    obj: Any = None
    reason: str = ""  # why it is unavailable ("" when it loaded)

    @property
    def available(self) -> bool:
        return not self.reason

    @property
    def source(self) -> str:
        """``package version`` for listings."""
        return f"{self.package} {self.version}".strip()


def plugins(group: str) -> list[Plugin]:
    """Every entry point of ``group``, loaded (cached per process; :func:`clear` forgets)."""
    if group not in _CACHE:
        out = []
        for ep in sorted(entry_points(group=group), key=lambda e: e.name):
            dist = getattr(ep, "dist", None)
            pkg = dist.metadata["Name"] if dist is not None else ""
            ver = dist.version if dist is not None else ""
            try:
                obj, reason = ep.load(), ""
            except Exception as e:  # noqa: BLE001 - a broken plugin is listed, never fatal
                text = " ".join(str(e).split())
                obj, reason = None, f"does not import: {type(e).__name__}: {text}"[:300]
            out.append(Plugin(group, ep.name, ep.value, pkg or "", ver or "", obj, reason))
        _CACHE[group] = out
    return _CACHE[group]


def clear() -> None:
    """Forget the loaded plugins (after the installed distributions changed)."""
    _CACHE.clear()


def robot_builders() -> dict[str, Plugin]:
    """The robots of ``trajbench.robots``, by name (available or not)."""
    return {p.name: p for p in plugins("trajbench.robots")}
