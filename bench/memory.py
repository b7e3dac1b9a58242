"""Peak resident memory growth of a worker over a case's prepare + solve (``peak_rss_mb``).

Linux only, from the kernel's own counters, nothing inside the timed region: before
``prepare``, glibc's ``malloc_trim(0)`` hands the heap freed by earlier cases back to the OS
(else a case could reuse it without its RSS growing), then writing ``5`` to
``/proc/self/clear_refs`` resets the high-water mark ``VmHWM`` to the current ``VmRSS``; after
the solve, ``VmHWM − VmRSS(start)`` is the peak growth. ``getrusage``'s ``ru_maxrss`` is not
used: it cannot be reset, so a case after a larger one would show no growth at all. Where
the reset is refused (another OS, a restricted /proc) the column is NaN and run.json says so.
"""

from __future__ import annotations

import ctypes
import math
import os

_STATUS = "/proc/self/status"
_CLEAR = "/proc/self/clear_refs"
_STATE: dict[str, object] = {}


def _libc_trim():
    try:
        return ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return None


def _read_kb(field: str) -> int | None:
    try:
        with open(_STATUS, "rb") as fh:
            for line in fh:
                if line.startswith(field):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def method() -> str:
    """How ``peak_rss_mb`` is measured here (recorded in run.json), or why it is not."""
    if "method" not in _STATE:
        ok = os.path.exists(_CLEAR) and _read_kb(b"VmHWM:") is not None
        if ok:
            try:
                with open(_CLEAR, "w") as fh:
                    fh.write("5")
            except OSError:
                ok = False
        _STATE["method"] = (
            "VmHWM − VmRSS over prepare + solve, high-water mark reset through "
            "/proc/self/clear_refs after malloc_trim(0)"
            if ok
            else "unavailable (no resettable VmHWM on this OS): peak_rss_mb is NaN"
        )
        _STATE["ok"] = ok
        _STATE["trim"] = _libc_trim()
    return str(_STATE["method"])


def start() -> int | None:
    """Begin a measurement: trim the heap, reset the high-water mark; the start RSS in kB
    (None where it cannot be measured)."""
    method()
    if not _STATE["ok"]:
        return None
    trim = _STATE["trim"]
    if trim is not None:
        trim(0)
    try:
        with open(_CLEAR, "w") as fh:
            fh.write("5")
    except OSError:
        return None
    return _read_kb(b"VmRSS:")


def peak_growth_mb(start_kb: int | None) -> float:
    """MiB the peak RSS rose above the start of the measurement (NaN if not measured)."""
    if start_kb is None:
        return math.nan
    hwm = _read_kb(b"VmHWM:")
    return math.nan if hwm is None else max(0, hwm - start_kb) / 1024.0
