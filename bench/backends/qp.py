"""Uniform QP interface, residual checks, least-squares entry and the QP backend registry.

Every QP backend takes the qpsolvers form

    min ½ xᵀPx + qᵀx   s.t.  Gx ≤ h,  Ax = b,  lb ≤ x ≤ ub

and returns a :class:`QPResult` whose residuals are computed by the suite (qpsolvers'
``Solution`` conventions), never taken from the solver.  Backends register by guarded
imports: a missing or broken solver is listed as unavailable with a reason, never an error.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from time import perf_counter_ns
from typing import Any

import numpy as np

from bench.backends.base import _EPOCH, BackendInfo, exc_text, make_from
from bench.settings import check_preset, solver_options

NAN = float("nan")


@dataclass
class QP:
    """Dense QP in qpsolvers form (None where a constraint block is absent)."""

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.q.shape[0]


@dataclass
class QPResult:
    """Outcome of one backend call; times in seconds, residuals computed by the suite."""

    x: np.ndarray | None
    found: bool
    status: str
    iterations: int | None
    solve_time_s: float
    call_time_s: float
    primal_residual: float = NAN
    dual_residual: float = NAN
    duality_gap: float = NAN
    y: np.ndarray | None = None
    z: np.ndarray | None = None
    z_box: np.ndarray | None = None
    objective: float = NAN

    def is_optimal(self, tol: float) -> bool:
        """True when found and all three residuals are below ``tol`` (nan counts as failing)."""
        return bool(
            self.found
            and self.primal_residual <= tol
            and self.dual_residual <= tol
            and self.duality_gap <= tol
        )


# --------------------------------------------------------------------------- residuals


def primal_dual_residuals(
    qp: QP,
    x: np.ndarray | None,
    y: np.ndarray | None,
    z: np.ndarray | None,
    z_box: np.ndarray | None,
) -> tuple[float, float, float]:
    """(primal residual, dual residual, duality gap) as in qpsolvers' ``Solution``.

    r_p = max(‖Ax−b‖∞, [Gx−h]⁺, [lb−x]⁺, [x−ub]⁺);  r_d = ‖Px + q + Aᵀy + Gᵀz + z_box‖∞;
    r_g = |xᵀPx + qᵀx + bᵀy + hᵀz + lbᵀz_box⁻ + ubᵀz_box⁺|.  nan where x, or a dual that the
    problem needs, is missing.
    """
    if x is None:
        return NAN, NAN, NAN
    P, q, G, h, A, b, lb, ub = qp.P, qp.q, qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub
    rp = 0.0
    if G is not None and G.shape[0]:
        rp = max(rp, float((G @ x - h).max()))
    if A is not None and A.shape[0]:
        rp = max(rp, float(np.abs(A @ x - b).max()))
    if lb is not None:
        rp = max(rp, float((lb - x).max()))
    if ub is not None:
        rp = max(rp, float((x - ub).max()))
    Px = P @ x
    grad = Px + q
    gap = float(x @ Px + q @ x)
    has_duals = True
    if A is not None and A.shape[0]:
        if y is None:
            has_duals = False
        else:
            grad = grad + A.T @ y
            gap += float(b @ y)
    if has_duals and G is not None and G.shape[0]:
        if z is None:
            has_duals = False
        else:
            grad = grad + G.T @ z
            gap += float(h @ z)
    if has_duals and (lb is not None or ub is not None):
        if z_box is None:
            has_duals = False
        else:
            grad = grad + z_box
            if lb is not None:
                fin = np.isfinite(lb)
                gap += float(lb[fin] @ np.minimum(z_box[fin], 0.0))
            if ub is not None:
                fin = np.isfinite(ub)
                gap += float(ub[fin] @ np.maximum(z_box[fin], 0.0))
    if not has_duals:
        return rp, NAN, NAN
    return rp, float(np.abs(grad).max()) if grad.size else 0.0, abs(gap)


# --------------------------------------------------------------------------- backends

#: What ``_solve`` returns: x, found, status, iterations, solve_time_s, y, z, z_box.
RawResult = tuple[
    np.ndarray | None,
    bool,
    str,
    int | None,
    float,
    np.ndarray | None,
    np.ndarray | None,
    np.ndarray | None,
]


class QPBackend:
    """Base class: subclasses implement :meth:`_solve`; this class times, guards and checks."""

    name: str = ""
    #: key into bench.settings tables
    solver_key: str = ""
    #: the ``solve()`` call (bench/backends/base.py ``new_call``) this object last served
    _epoch: int = -1

    def __init__(self, settings: str = "default", time_limit: float | None = None) -> None:
        self.settings = check_preset(settings)
        self.time_limit = time_limit
        self.options: dict[str, Any] = solver_options(self.solver_key, settings, time_limit)

    def reset(self) -> None:
        """Forget everything kept from earlier calls (solver objects, their warm starts,
        preallocated buffers): the next call starts as the first did. Called at the first
        QP of every new ``solve()`` call of the case (bench/backends/base.py, ``new_call``)."""
        self._key = None

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name} settings={self.settings}>"

    def _solve(self, qp: QP, initvals: np.ndarray | None) -> RawResult:  # pragma: no cover
        raise NotImplementedError

    def solve(self, qp: QP, initvals: np.ndarray | None = None, residuals: bool = True) -> QPResult:
        """Solve ``qp``; exceptions and non-finite answers become ``found=False``, never raise."""
        t0 = perf_counter_ns()
        if self._epoch != _EPOCH[0]:  # a new solve() call: start from the first call's state
            self._epoch = _EPOCH[0]
            self.reset()
        try:
            x, found, status, iters, t_solve, y, z, z_box = self._solve(qp, initvals)
        except Exception as exc:  # noqa: BLE001 - a solver failure is a result, not an error
            x, found, status, iters, y, z, z_box = (
                None,
                False,
                exc_text(exc),
                None,
                None,
                None,
                None,
            )
            t_solve = NAN
        t1 = perf_counter_ns()
        if found and (x is None or not np.isfinite(x).all()):
            found, status = False, f"{status} (non-finite x)"
        res = QPResult(
            x,
            found,
            status,
            iters,
            t_solve if not math.isnan(t_solve) else (t1 - t0) * 1e-9,
            (t1 - t0) * 1e-9,
            y=y,
            z=z,
            z_box=z_box,
        )
        if residuals and x is not None and np.isfinite(x).all():
            res.primal_residual, res.dual_residual, res.duality_gap = primal_dual_residuals(
                qp, x, y, z, z_box
            )
            res.objective = float(0.5 * x @ (qp.P @ x) + qp.q @ x)
        return res

    def solve_ls(
        self,
        R: np.ndarray,
        s: np.ndarray,
        G: np.ndarray | None = None,
        h: np.ndarray | None = None,
        A: np.ndarray | None = None,
        b: np.ndarray | None = None,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
        W: np.ndarray | None = None,
        initvals: np.ndarray | None = None,
    ) -> QPResult:
        """min ½‖Rx − s‖²_W as the QP P = RᵀWR, q = −RᵀWs (W a vector of weights or a matrix)."""
        qp = ls_to_qp(R, s, G, h, A, b, lb, ub, W)
        return self.solve(qp, initvals=initvals)


def ls_to_qp(R, s, G=None, h=None, A=None, b=None, lb=None, ub=None, W=None) -> QP:
    """Convert a weighted least-squares problem to QP form (seed 4.71: the normal equations)."""
    R = np.asarray(R, dtype=float)
    s = np.asarray(s, dtype=float)
    if W is None:
        WR = R
    else:
        W = np.asarray(W, dtype=float)
        WR = W[:, None] * R if W.ndim == 1 else W @ R
    P = R.T @ WR
    P = 0.5 * (P + P.T)
    return QP(P, -(WR.T @ s), G, h, A, b, lb, ub)


# --------------------------------------------------------------------------- registry


_QP_MODULES = (
    "bench.backends.qpsolvers_backend",
    "bench.backends.direct",
    "bench.backends.casadi_conic",
)
_REGISTRY: dict[str, BackendInfo] | None = None


def _collect(module_names: tuple[str, ...], kind: str) -> dict[str, BackendInfo]:
    out: dict[str, BackendInfo] = {}
    for mod_name in module_names:
        try:
            infos = importlib.import_module(mod_name).register()
        except Exception as exc:  # noqa: BLE001 - a broken backend module is never fatal
            infos = [BackendInfo(f"{mod_name}:*", kind, False, "", exc_text(exc))]
        for info in infos:
            out[info.name] = info
    return out


def _registry() -> dict[str, BackendInfo]:
    global _REGISTRY
    if _REGISTRY is None:
        _REGISTRY = _collect(_QP_MODULES, "qp")
    return _REGISTRY


def qp_backend_names(available_only: bool = True) -> list[str]:
    """Names of QP backends (``qpsolvers:*``, ``direct:*``, ``casadi:*``)."""
    return [n for n, i in _registry().items() if i.available or not available_only]


def qp_backend(name: str, settings: str = "default", time_limit: float | None = None) -> QPBackend:
    """Make the QP backend ``name``; ValueError if it is unknown or unavailable."""
    return make_from(_registry(), name, "QP", settings=settings, time_limit=time_limit)
