"""``casadi:<plugin>`` QP backends through ``casadi.conic`` (dense sparsity).

casadi's form is  lba ≤ a·x ≤ uba,  lbx ≤ x ≤ ubx; G rows get lba = −inf, A rows lba = uba = b.
Building a conic Function is slow (ms), so one is cached per (plugin, shape, options) for the
whole process.  casadi's multipliers are positive at an active upper bound, which is
qpsolvers' convention for z and z_box.

Two plugins keep state in the Function's memory between calls (:data:`STATEFUL`: qpOASES
hot-starts from the previous active set, OSQP warm-starts from the previous iterate) and casadi
offers no way to reset that memory: for them every new ``solve()`` call of a case takes a
never-called Function from a pool that is refilled after the case, outside its timed region
(:func:`refill`), and they report it (``mark_stateful``) so that the harness times the case as
single calls (bench/case.py).
"""

from __future__ import annotations

from time import perf_counter_ns
from typing import Any

import numpy as np

from bench.backends.base import (
    DAQP_EXIT,
    BackendInfo,
    captured_output,
    casadi_plugin_infos,
    mark_stateful,
    no_status_text,
    on_after_case,
    quiet_output,
)
from bench.backends.qp import QP, QPBackend, RawResult
from bench.settings import deep_merge

#: general-QP plugins tried, in table order
PLUGINS = ("qpoases", "osqp", "proxqp", "highs", "daqp", "qrqp", "ipqp", "superscs")
#: plugins that load but need an OCP-structured QP (stage-wise ordering, N/nx/nu); not a
#: dense general-QP backend, so listed as unavailable here
STRUCTURED = {
    "fatrop": "OCP-structured solver (needs N/nx/nu stage ordering); not a general "
    "dense QP backend",
    "hpipm": "OCP-structured solver (needs N/nx/nu stage ordering); rejects a dense general QP",
}
#: plugins that print warnings from C++ during a solve (ipqp: "LDL factorization has zeros in
#: D"); solved with stdout/stderr silenced, the redirect outside the timed region
NOISY = frozenset({"ipqp"})
_COMMON = {"error_on_fail": False, "print_time": False, "record_time": True}
#: plugins whose casadi interface keeps no status text (casadi's SuperSCS interface leaves its
#: ``return_status`` out of ``stats()``) but whose solver prints it when verbose: the options
#: that make it print (read after a failure only, ``CasadiConic._printed_status``)
PRINTED_STATUS = {"superscs": {"superscs": {"verbose": 1}}}
_CACHE: dict[tuple, Any] = {}
#: plugins whose Function memory keeps a hot/warm start between calls (measured: a repeated
#: solve of the same QP takes 0 iterations (qpOASES) or ends on other last digits (OSQP))
STATEFUL = {
    "qpoases": "casadi's qpOASES Function hot-starts from its previous call and cannot be reset",
    "osqp": "casadi's OSQP Function warm-starts from its previous call and cannot be reset",
}
_FRESH: dict[tuple, list] = {}  # stateful plugins: never-called Functions per key
_USED: set[tuple] = set()  # keys taken from _FRESH since the last refill


def _build(plugin: str, n: int, m: int, options: dict):
    import casadi as ca

    with quiet_output():  # qpOASES prints its banner regardless of printLevel
        return ca.conic(
            f"qp_{plugin}_{n}_{m}",
            plugin,
            {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)},
            options,
        )


def refill() -> None:
    """One never-called Function for each stateful key used since the last refill (after a
    case, outside its timed region)."""
    while _USED:
        key = _USED.pop()
        pool = _FRESH.setdefault(key, [])
        if not pool:
            plugin, n, m, _ = key
            pool.append(_build(plugin, n, m, _OPTIONS[key]))


_OPTIONS: dict[tuple, dict] = {}
on_after_case(refill)


class CasadiConic(QPBackend):
    """One casadi conic plugin; the conic Function is cached per shape."""

    def __init__(
        self, plugin: str, settings: str = "default", time_limit: float | None = None
    ) -> None:
        self.plugin = plugin
        self.name = self.solver_key = f"casadi:{plugin}"
        super().__init__(settings, time_limit)
        self.options = deep_merge(self.options, _COMMON)
        import casadi

        self._ca = casadi
        self._opt_key = repr(sorted(self.options.items()))
        self._fns: dict[tuple[int, int], Any] = {}  # (n, m) -> Function, this solve() call
        self._asked = False  # a printed status read in this solve() call (PRINTED_STATUS)

    def reset(self) -> None:
        """A new ``solve()`` call: stateful plugins take never-called Functions again."""
        self._fns = {}
        self._asked = False

    def _printed_status(self, n: int, m: int, args: dict) -> str:
        """The status a plugin only prints (:data:`PRINTED_STATUS`), after a failed solve: the
        same QP solved again by a verbose copy of its Function with the output captured, its
        status line read. Only after the first failure of a ``solve()`` call (its cost, a
        few ms, is in that call's time but outside the solver's own, the failed call's
        ``t_wall_solver``); "" when it prints none."""
        import re

        key = (self.plugin, n, m, self._opt_key, "verbose")
        fn = _CACHE.get(key)
        if fn is None:
            fn = _CACHE[key] = _build(
                self.plugin, n, m, deep_merge(self.options, PRINTED_STATUS[self.plugin])
            )
        with captured_output() as out:
            fn(**args)
        found = re.findall(r"^\s*Status:\s*(.+?)\s*$", out[0], re.MULTILINE)
        return f"{found[-1]} (SuperSCS's printed status)" if found else ""

    def _function(self, n: int, m: int):
        key = (self.plugin, n, m, self._opt_key)
        if self.plugin in STATEFUL:  # a never-called Function for every solve() call
            pool = _FRESH.get(key)
            fn = pool.pop() if pool else _build(self.plugin, n, m, self.options)
            _OPTIONS[key] = self.options
            _USED.add(key)
            mark_stateful(f"{self.name}: {STATEFUL[self.plugin]}")
        else:
            fn = _CACHE.get(key)
            if fn is None:
                fn = _CACHE[key] = _build(self.plugin, n, m, self.options)
        self._fns[(n, m)] = fn
        return fn

    def _solve(self, qp: QP, initvals) -> RawResult:
        n = qp.q.shape[0]
        m_in = 0 if qp.G is None else qp.G.shape[0]
        m_eq = 0 if qp.A is None else qp.A.shape[0]
        m = m_in + m_eq
        fn = self._fns.get((n, m))
        if fn is None:
            fn = self._function(n, m)
        if m_in and m_eq:
            M = np.concatenate((qp.G, qp.A))
            lba = np.concatenate((np.full(m_in, -np.inf), qp.b))
            uba = np.concatenate((qp.h, qp.b))
        elif m_in:
            M, lba, uba = qp.G, np.full(m_in, -np.inf), qp.h
        elif m_eq:
            M, lba, uba = qp.A, qp.b, qp.b
        else:
            M, lba, uba = np.zeros((0, n)), np.zeros(0), np.zeros(0)
        args = {
            "h": qp.P,
            "g": qp.q,
            "a": M,
            "lba": lba,
            "uba": uba,
            "lbx": -np.inf if qp.lb is None else qp.lb,
            "ubx": np.inf if qp.ub is None else qp.ub,
        }
        if initvals is not None:
            args["x0"] = np.asarray(initvals, dtype=float)
        if self.plugin in NOISY:
            with quiet_output():
                t0 = perf_counter_ns()
                out = fn(**args)
                t1 = perf_counter_ns()
        else:
            t0 = perf_counter_ns()
            out = fn(**args)
            t1 = perf_counter_ns()
        st = fn.stats()
        t = st.get("t_wall_solver") or st.get("t_wall_total") or (t1 - t0) * 1e-9
        if (
            self.plugin in PRINTED_STATUS
            and not st.get("success")
            and not st.get("return_status")
            and not self._asked
        ):  # once per solve() call: a later failure of the call keeps casadi's words
            self._asked = True
            st = {**st, "return_status": self._printed_status(n, m, args)}
        x = np.asarray(out["x"]).ravel()
        lam_a = np.asarray(out["lam_a"]).ravel()
        box = qp.lb is not None or qp.ub is not None
        it = st.get("iter_count")
        return (
            x,
            bool(st.get("success")),
            status_text(self.plugin, st),
            None if it is None or it < 0 else int(it),
            float(t),
            lam_a[m_in:] if m_eq else None,
            lam_a[:m_in] if m_in else None,
            np.asarray(out["lam_x"]).ravel() if box else None,
        )


def status_text(plugin: str, stats: dict) -> str:
    """The solver's own status from casadi's ``stats()``: its ``return_status`` (DAQP's
    integer exit flag in words); where the plugin's interface sets none (casadi's SuperSCS
    interface keeps the status SCS returns to itself), casadi's unified status and a sentence
    saying so, never "None"."""
    rs = stats.get("return_status")
    if isinstance(rs, str) and rs:
        return rs
    if isinstance(rs, (int, float)) and not isinstance(rs, bool):
        code = int(rs)
        return DAQP_EXIT.get(code, f"exit flag {code}") if plugin == "daqp" else f"status {code}"
    unified = stats.get("unified_return_status") or "no unified status"
    return no_status_text(
        f"casadi's {plugin} interface",
        f"{'solved' if stats.get('success') else 'not solved'}, casadi's unified status {unified}",
    )


def register() -> list[BackendInfo]:
    """Plugins that load (general QP) plus the structured ones, unavailable with the reason."""
    return casadi_plugin_infos(
        "qp",
        PLUGINS,
        "load_conic",
        lambda p, settings="default", time_limit=None: CasadiConic(p, settings, time_limit),
        STRUCTURED,
    )
