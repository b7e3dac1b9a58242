"""``qpsolvers:<name>`` backends: every solver in ``qpsolvers.available_solvers``."""

from __future__ import annotations

import warnings
from time import perf_counter

import numpy as np

from bench.backends.base import BackendInfo, no_status_text, package_version, quiet_output
from bench.backends.qp import QP, QPBackend, RawResult
from bench.settings import SOLVER_SETTINGS, check_preset, deep_merge, time_limit_options

# qpsolvers warns (e.g. "OSQP exited with status ...") on ordinary failures; the status is in
# the result, so keep the console quiet.
warnings.filterwarnings("ignore", module=r"qpsolvers(\..*)?")

#: distribution name of each solver, for the version column
DIST = {
    "clarabel": "clarabel",
    "cvxopt": "cvxopt",
    "daqp": "daqp",
    "ecos": "ecos",
    "highs": "highspy",
    "mosek": "Mosek",
    "osqp": "osqp",
    "piqp": "piqp",
    "proxqp": "proxsuite",
    "qpalm": "qpalm",
    "quadprog": "quadprog",
    "scs": "scs",
    "qpoases": "qpoases",
    "hpipm": "hpipm_python",
    "gurobi": "gurobipy",
    "mosek": "mosek",
}


_HIGHS_BANNER_DONE = False


def _swallow_highs_banner() -> None:
    """HiGHS prints a banner at the first ``Highs()`` of a process, whatever the options."""
    global _HIGHS_BANNER_DONE
    if not _HIGHS_BANNER_DONE:
        import highspy

        with quiet_output():
            highspy.Highs()
        _HIGHS_BANNER_DONE = True


def _extras_info(solver: str, sol) -> tuple[str, int | None]:
    """Solver's own status text and iteration count from a qpsolvers Solution, where kept."""
    ex = sol.extras or {}
    info = ex.get("info")
    status = "found" if sol.found else "not found"
    iters = None
    try:
        if solver in ("osqp", "proxqp", "piqp") and info is not None:
            status = getattr(info.status, "name", str(info.status))
            iters = int(info.iter)
        elif solver == "clarabel" and "status" in ex:
            status = getattr(ex["status"], "name", str(ex["status"]))
        elif solver == "quadprog" and "iterations" in ex:
            iters = int(ex["iterations"][0])
        elif solver == "scs" and "status" in ex:  # qpsolvers keeps SCS's info at the top
            status = str(ex["status"])
            iters = ex.get("iter")
        elif solver == "qpalm" and info is not None:
            status = str(getattr(info, "status", status))
            iters = getattr(info, "iter", None)
        elif solver == "ecos" and isinstance(info, dict):
            status = str(info.get("infostring", status))
            iters = info.get("iter")
    except Exception:  # noqa: BLE001, S110 - extras are best effort
        pass
    if status in ("found", "not found"):  # qpsolvers kept nothing of the solver's own status
        status = no_status_text(f"qpsolvers' {solver} interface", status)
    return status, iters


class QpsolversBackend(QPBackend):
    """Through ``qpsolvers.solve_problem``; solve time is qpsolvers' own measurement."""

    def __init__(
        self, solver: str, settings: str = "default", time_limit: float | None = None
    ) -> None:
        self.name = f"qpsolvers:{solver}"
        self.solver = solver
        self.solver_key = solver
        self.settings = check_preset(settings)
        self.time_limit = time_limit
        # qpsolvers takes verbose itself and forwards the rest to the solver unchanged
        self.options = deep_merge(
            SOLVER_SETTINGS.get(solver, {}).get(settings, {}),
            time_limit_options(solver, time_limit),
        )
        import qpsolvers

        self._qpsolvers = qpsolvers
        if solver == "highs":
            _swallow_highs_banner()

    def _solve(self, qp: QP, initvals: np.ndarray | None) -> RawResult:
        qs = self._qpsolvers
        problem = qs.Problem(qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub)
        with warnings.catch_warnings():  # pytest & co. reset the module-level filter
            warnings.simplefilter("ignore")
            t0 = perf_counter()
            sol = qs.solve_problem(
                problem, solver=self.solver, initvals=initvals, verbose=False, **self.options
            )
            t1 = perf_counter()
        status, iters = _extras_info(self.solver, sol)
        t_solve = sol.solve_time if sol.solve_time is not None else t1 - t0
        x = None if sol.x is None else np.asarray(sol.x, dtype=float)
        return x, bool(sol.found), status, iters, float(t_solve), sol.y, sol.z, sol.z_box


def _mosek_unlicensed() -> str:
    """'' if MOSEK can check out a licence, else why not (drake's wheel pulls in the mosek
    package, which qpsolvers then lists, although every solve fails without a licence)."""
    try:
        import mosek

        with mosek.Env() as env:
            env.checkoutlicense(mosek.feature.pts)
        return ""
    except Exception as exc:  # noqa: BLE001 - any failure makes the backend unavailable
        return "installed but unusable: no MOSEK licence (" + " ".join(str(exc).split())[:120] + ")"


#: solvers that qpsolvers lists as soon as their package imports, probed further here
UNUSABLE = {"mosek": _mosek_unlicensed}


def register() -> list[BackendInfo]:
    """One entry per solver qpsolvers found at import (unavailable if its probe says so)."""
    try:
        import qpsolvers
    except Exception as exc:  # noqa: BLE001 - a failing solver is a result
        return [BackendInfo("qpsolvers:*", "qp", False, "", f"qpsolvers not importable: {exc}")]
    qv = qpsolvers.__version__
    out = []
    for solver in qpsolvers.available_solvers:
        ver = package_version(DIST.get(solver, solver))

        def factory(settings="default", time_limit=None, _s=solver):
            return QpsolversBackend(_s, settings, time_limit)

        why = UNUSABLE[solver]() if solver in UNUSABLE else ""
        out.append(
            BackendInfo(
                f"qpsolvers:{solver}",
                "qp",
                not why,
                f"qpsolvers {qv}, {solver} {ver}".strip(),
                why,
                factory if not why else None,
            )
        )
    return out
