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
    "after_case",
    "call_epoch",
    "casadi_plugin_infos",
    "exc_text",
    "make_from",
    "mark_stateful",
    "new_call",
    "package_version",
    "quiet_output",
    "stateful_reasons",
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
        }


# ---------------------------------------------------------------- re-entrant solve() calls

#: Incremented by the harness before every call of a case's ``solve()`` (bench/case.py): a
#: backend that keeps state between its own calls (a kept solver object, its warm start)
#: drops it when the epoch it last saw differs, so every ``solve()`` call starts from the
#: state the first one did (docs/architecture.md, "The life of one case").
_EPOCH = [0]
_AFTER_CASE: list[Callable[[], None]] = []
_STATEFUL: list[str] = []  # why a backend used in this case cannot start each call afresh


def new_call() -> None:
    """A new ``solve()`` call begins (one increment: cheap enough inside the timed batch)."""
    _EPOCH[0] += 1


def call_epoch() -> int:
    """The current ``solve()`` call's number (see :func:`new_call`)."""
    return _EPOCH[0]


def mark_stateful(reason: str) -> None:
    """A backend used in this case keeps state between ``solve()`` calls that it cannot
    reset: the harness then times the case as single calls (bench/case.py)."""
    if reason not in _STATEFUL:
        _STATEFUL.append(reason)


def stateful_reasons(clear: bool = False) -> list[str]:
    """The reasons :func:`mark_stateful` recorded (``clear``: and forget them)."""
    out = list(_STATEFUL)
    if clear:
        _STATEFUL.clear()
    return out


def on_after_case(hook: Callable[[], None]) -> None:
    """Register ``hook`` to run after each case's timed solve (outside the timed region)."""
    if hook not in _AFTER_CASE:
        _AFTER_CASE.append(hook)


def after_case() -> None:
    """Run the registered after-case hooks (bench/case.py calls it after the timed solve)."""
    for hook in _AFTER_CASE:
        hook()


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
    except Exception as exc:
        return [BackendInfo("casadi:*", kind, False, "", f"casadi not importable: {exc}")]
    ver = f"casadi {package_version('casadi') or ca.__version__}"
    out = []
    for plugin in plugins:
        try:
            getattr(ca, load)(plugin)
        except Exception as exc:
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


#: DAQP's exit flags (daqp's ``exitflag``; its documentation, "Exit flags"), for the
#: backends that reach DAQP directly or through casadi
DAQP_EXIT = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "overdetermined initial active set",
}


def no_status_text(interface: str, extra: str = "") -> str:
    """The status a backend records when the interface it calls keeps no status text of its
    solver: said in so many words, never a bare "None" (issue 28 §8)."""
    return f"{interface} reports no status text" + (f": {extra}" if extra else "")


def exc_text(exc: BaseException) -> str:
    """One line: the exception type and the last line of its message (≤ 300 characters)."""
    text = str(exc).strip().splitlines()
    return f"exception {type(exc).__name__}: {text[-1] if text else ''}"[:300]


@contextlib.contextmanager
def captured_output():
    """Send the process's stdout/stderr (file descriptors 1, 2) to a temporary file for a while
    and yield a list that holds, once the block ends, what was written there (one string):
    for a solver that says a thing only by printing it (SuperSCS's status through casadi)."""
    import ctypes
    import io
    import sys
    import tempfile

    libc = ctypes.CDLL(None)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001, S110 - a closed stream has nothing to flush
            pass
    libc.fflush(None)
    saved = [os.dup(1), os.dup(2)]
    streams = (sys.stdout, sys.stderr)
    py = io.StringIO()  # casadi prints through Python's sys.stdout where it is redirected
    out: list[str] = []
    with tempfile.TemporaryFile() as tmp:
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            sys.stdout = sys.stderr = py
            yield out
        finally:
            sys.stdout, sys.stderr = streams
            libc.fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace") + py.getvalue())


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
        except Exception:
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
