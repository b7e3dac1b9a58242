"""``casadi:<plugin>`` NLP backends through ``casadi.nlpsol``.

``build`` makes the solver once per instance (setup time); ``solve`` calls it and returns an
:class:`NLPResult`.  Solver output is silenced through bench.settings; a solver exception is
a result with ``found=False``, never raised.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from time import perf_counter_ns
from typing import Any

import numpy as np

from bench.backends.base import (
    BackendInfo,
    casadi_plugin_infos,
    exc_text,
    make_from,
    mark_stateful,
    quiet_output,
)
from bench.settings import check_preset, deep_merge, solver_options

#: nlpsol plugins offered, in table order
PLUGINS = ("ipopt", "sqpmethod", "blocksqp", "feasiblesqpmethod", "qrsqp", "fatrop", "bonmin")
#: plugins that load but are not offered, with the reason
NOT_OFFERED = {
    "alpaqa": "loads, but its casadi options are undocumented here and it prints on every "
    "solve; not offered",
}
#: plugins that print from C++ regardless of options: solved with stdout/stderr silenced
#: (the redirect is outside the timed region)
NOISY = frozenset({"blocksqp", "feasiblesqpmethod", "qrsqp", "bonmin", "fatrop"})
_COMMON = {"print_time": False, "record_time": True, "error_on_fail": False}
#: inner QP solvers of the SQP plugins whose memory keeps a hot start between NLP calls (the
#: NLP handle, built once in prepare, cannot be reset: such cases are timed as single calls)
STATEFUL_QPSOL = {
    "qpoases": "the inner qpOASES hot-starts from the previous call",
    "osqp": "the inner OSQP warm-starts from the previous call",
}


@dataclass
class NLPResult:
    """Outcome of one nlpsol call (times in seconds)."""

    x: np.ndarray | None
    f: float
    g: np.ndarray | None
    lam_g: np.ndarray | None
    lam_x: np.ndarray | None
    found: bool
    status: str
    iterations: int | None
    solve_time_s: float
    call_time_s: float


class NLPBackend:
    """One casadi nlpsol plugin under one accuracy preset."""

    def __init__(
        self,
        plugin: str,
        settings: str = "default",
        time_limit: float | None = None,
        options: dict[str, Any] | None = None,
    ) -> None:
        import casadi

        self._ca = casadi
        self.plugin = plugin
        self.name = f"casadi:{plugin}"
        self.settings = check_preset(settings)
        self.time_limit = time_limit
        opts = deep_merge(solver_options(self.name, settings, time_limit), _COMMON)
        self.options = deep_merge(opts, options or {})

    def __repr__(self) -> str:
        return f"<NLPBackend {self.name} settings={self.settings}>"

    def build(self, nlp: dict[str, Any] | str):
        """casadi nlpsol for ``nlp`` = dict(x=..., f=..., g=..., p=...), or the path of a
        compiled library of the NLP's functions (casadi's generate_dependencies, compiled);
        call once per instance."""
        if not isinstance(nlp, str):
            nlp = {k: v for k, v in nlp.items() if v is not None}
        with quiet_output():
            return self._ca.nlpsol(f"nlp_{self.plugin}", self.plugin, nlp, self.options)

    def solve(self, handle, x0, lbx=None, ubx=None, lbg=None, ubg=None, p=None) -> NLPResult:
        """Solve from ``x0``; bounds default to ±inf (casadi's defaults)."""
        qpsol = self.options.get("qpsol")
        if qpsol in STATEFUL_QPSOL:  # its QP solver hot-starts from the previous NLP's last QP
            mark_stateful(f"{self.name} with qpsol {qpsol}: {STATEFUL_QPSOL[qpsol]}")
        args = {"x0": x0}
        for key, val in (("lbx", lbx), ("ubx", ubx), ("lbg", lbg), ("ubg", ubg), ("p", p)):
            if val is not None:
                args[key] = val
        quiet = quiet_output() if self.plugin in NOISY else contextlib.nullcontext()
        with quiet:
            t0 = perf_counter_ns()
            try:
                out = handle(**args)
            except Exception as exc:  # noqa: BLE001 - a failing solver is a result
                out = exc
            t1 = perf_counter_ns()
        if isinstance(out, Exception):
            t = (t1 - t0) * 1e-9
            return NLPResult(None, float("nan"), None, None, None, False, exc_text(out), None, t, t)
        try:
            st = handle.stats()
        except Exception:  # noqa: BLE001 - a failing solver is a result
            st = {}
        x = np.asarray(out["x"], dtype=float).ravel()
        found = bool(st.get("success", False)) and bool(np.isfinite(x).all())
        status = str(st.get("return_status", "success" if found else "failed"))
        it = st.get("iter_count")
        t_solve = st.get("t_wall_total") or (t1 - t0) * 1e-9
        return NLPResult(
            x,
            float(out["f"]),
            np.asarray(out["g"], dtype=float).ravel(),
            np.asarray(out["lam_g"], dtype=float).ravel(),
            np.asarray(out["lam_x"], dtype=float).ravel(),
            found,
            status,
            None if it is None else int(it),
            float(t_solve),
            (t1 - t0) * 1e-9,
        )


def nlp_backend_infos() -> list[BackendInfo]:
    """Every nlpsol plugin considered: available if casadi loads it (probed once)."""
    return list(_infos().values())


def _probe_infos() -> list[BackendInfo]:
    return casadi_plugin_infos(
        "nlp",
        PLUGINS,
        "load_nlpsol",
        lambda p, settings="default", time_limit=None, options=None: NLPBackend(
            p, settings, time_limit, options
        ),
        NOT_OFFERED,
    )


_INFOS: dict[str, BackendInfo] | None = None


def _infos() -> dict[str, BackendInfo]:
    global _INFOS
    if _INFOS is None:
        _INFOS = {i.name: i for i in _probe_infos()}
    return _INFOS


def nlp_backend_names(available_only: bool = True) -> list[str]:
    """Names of casadi nlpsol backends."""
    return [n for n, i in _infos().items() if i.available or not available_only]


def nlp_backend(
    name: str,
    settings: str = "default",
    time_limit: float | None = None,
    options: dict[str, Any] | None = None,
) -> NLPBackend:
    """Make the NLP backend ``name`` (e.g. ``casadi:ipopt``); ValueError if unknown/unavailable."""
    return make_from(
        _infos(), name, "NLP", settings=settings, time_limit=time_limit, options=options
    )
