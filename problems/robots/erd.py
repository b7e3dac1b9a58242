"""The URDFs example-robot-data ships, found in the installed package's files (never on the
network), by name: the file's stem (``ur10_robot``, ``xarm7``, ``z1``), also without a
``_robot`` suffix when no other file has that stem (``ur10``); a stem two packages share is
named ``<package>/<stem>`` (``anymal_b_simple/anymal``), the package folder without its
``_description`` / ``_data`` suffix."""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cache

from problems.robots.urdf import erd_robots_dir

__all__ = ["ErdUrdf", "erd_urdfs"]


@dataclass(frozen=True)
class ErdUrdf:
    """One URDF of example-robot-data: its name, the other names it answers to, its path."""

    name: str
    aliases: tuple[str, ...]
    path: str

    @property
    def relpath(self) -> str:
        return os.path.relpath(self.path, erd_robots_dir())


def _package(folder: str) -> str:
    for suffix in ("_description", "_data"):
        if folder.endswith(suffix):
            return folder[: -len(suffix)]
    return folder


@cache
def _entries() -> tuple[ErdUrdf, ...]:
    root = erd_robots_dir()
    files = []
    for pkg in sorted(os.listdir(root)):
        for sub in ("urdf", "robots"):
            d = os.path.join(root, pkg, sub)
            if os.path.isdir(d):
                files += [
                    (pkg, os.path.join(d, f)) for f in sorted(os.listdir(d)) if f.endswith(".urdf")
                ]
    stems = [os.path.basename(p)[: -len(".urdf")] for _, p in files]
    out = []
    for (pkg, path), stem in zip(files, stems):
        name = stem if stems.count(stem) == 1 else f"{_package(pkg)}/{stem}"
        short = stem[: -len("_robot")] if stem.endswith("_robot") else ""
        aliases = (short,) if short and short not in stems else ()
        out.append(ErdUrdf(name, aliases, path))
    return tuple(out)


def erd_urdfs() -> dict[str, ErdUrdf]:
    """Every name (and alias) of an example-robot-data URDF -> its entry, in package order
    (empty when the package is not installed)."""
    try:
        entries = _entries()
    except ValueError:
        return {}
    out: dict[str, ErdUrdf] = {}
    for e in entries:
        out[e.name] = e
        for a in e.aliases:
            out.setdefault(a, e)
    return out
