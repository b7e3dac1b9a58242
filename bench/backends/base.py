"""What every kind of backend shares: the :class:`BackendInfo` record, building a backend from a
registry (:func:`make_from`), the one probe of casadi plugins (conic and nlpsol), installed
package versions, the text of a solver's exception, and silencing solvers that print.

``qp.py`` (QP backends) and ``nlp.py`` (casadi nlpsol) both import this module; neither
imports the other.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "BackendInfo",
    "casadi_plugin_infos",
    "exc_text",
    "make_from",
    "package_version",
    "quiet_output",
]


@dataclass(frozen=True)
class BackendInfo:
    """One known backend: whether it loads, and how to make it."""

    name: str
    kind: str  # "qp" or "nlp"
    available: bool
    version: str = ""
    reason: str = ""
    factory: Callable[..., Any] | None = None
    package: str = ""  # the plugin distribution it comes from ("" = this repository)

    def row(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "available": self.available,
            "version": self.version,
            "reason": self.reason,
            "package": self.package,
        }


def make_from(infos: dict[str, BackendInfo], name: str, what: str, **kw: Any):
    """Build backend ``name`` from a registry; ValueError naming the available ones otherwise."""
    info = infos.get(name)
    if info is None or not info.available or info.factory is None:
        why = f" ({info.reason})" if info is not None and info.reason else ""
        names = [n for n, i in infos.items() if i.available]
        raise ValueError(
            f"{what} backend {name!r} is {'unavailable' if info else 'unknown'}"
            f"{why}; available: {', '.join(names)}"
        )
    return info.factory(**kw)


def casadi_plugin_infos(
    kind: str, plugins, load: str, make: Callable[..., Any], not_offered: dict[str, str]
) -> list[BackendInfo]:
    """``casadi:<plugin>`` for each plugin that ``casadi.<load>`` loads; ``make(plugin, **kw)``."""
    try:
        import casadi as ca
    except Exception as exc:  # noqa: BLE001 - a failing solver is a result
        return [BackendInfo("casadi:*", kind, False, "", f"casadi not importable: {exc}")]
    ver = f"casadi {package_version('casadi') or ca.__version__}"
    out = []
    for plugin in plugins:
        try:
            getattr(ca, load)(plugin)
        except Exception as exc:  # noqa: BLE001 - a failing solver is a result
            out.append(
                BackendInfo(
                    f"casadi:{plugin}",
                    kind,
                    False,
                    ver,
                    f"casadi {load[5:]} plugin does not load: {str(exc)[:120]}",
                )
            )
            continue
        out.append(
            BackendInfo(
                f"casadi:{plugin}", kind, True, ver, "", lambda _p=plugin, **kw: make(_p, **kw)
            )
        )
    out += [BackendInfo(f"casadi:{p}", kind, False, ver, r) for p, r in not_offered.items()]
    return out


def package_version(dist: str) -> str:
    """Installed version of distribution ``dist`` ('' if unknown)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return ""


def exc_text(exc: BaseException) -> str:
    """One line: the exception type and the last line of its message (≤ 300 characters)."""
    text = str(exc).strip().splitlines()
    return f"exception {type(exc).__name__}: {text[-1] if text else ''}"[:300]


@contextlib.contextmanager
def quiet_output():
    """Send the process's stdout/stderr (file descriptors 1, 2) to /dev/null for a while.

    For solvers that print unconditionally from C/C++ (banners, iteration chatter).  Used
    around setup, and around a solve only outside its timed region.
    """
    import ctypes
    import sys

    if os.environ.get("TRAJBENCH_QUIET") == "1":  # a worker: fds 1 and 2 are /dev/null already
        yield
        return
    libc = ctypes.CDLL(None)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001, S110 - a closed stream needs no flush
            pass
    libc.fflush(None)
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
