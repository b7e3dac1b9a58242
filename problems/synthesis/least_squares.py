"""Least-squares methods of the ``synthesis`` family on the design error e = Tk − b (seed
4.66–4.73): ``normal_equations`` (TᵀTk = Tᵀb, 4.71, Cholesky), ``qr``, ``svd`` (the
generalised inverse T† = VΣ⁻¹Uᵀ, 4.72–4.73), and ``qp_ls``, the bounded least squares
½‖Tk − b‖² with finite links as the QP P = TᵀT, q = −Tᵀb on every QP backend."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bench.backends import make_qp
from bench.backends.qp import ls_to_qp
from bench.registry import Choice, Ctx, Param
from problems.synthesis.instance import SynthesisInstance, SynthesisOutput, singular_message
from problems.synthesis.reference import orientation_sign, qp_bounds

QP_LS_PARAMS = (
    Param(
        "orientation",
        "str",
        "task",
        "task: k2, k3 > 0 in the task's angles; auto: mount each link along the "
        "unconstrained answer's sign (ψ+π / φ+π, seed after 4.65)",
        choices=("task", "auto"),
        space=Choice("task", "auto"),
    ),
)


def _least_squares(ctx: Ctx, kind: str) -> Callable[[], SynthesisOutput]:
    task: SynthesisInstance = ctx.instance
    T, b = task.T, task.b

    def solve() -> SynthesisOutput:
        if task.singular:
            return SynthesisOutput(None, singular_message(task))
        if kind == "normal_equations":  # TᵀT k = Tᵀb (4.71), Cholesky of the 3×3 normal matrix
            L = np.linalg.cholesky(T.T @ T)
            k = np.linalg.solve(L.T, np.linalg.solve(L, T.T @ b))
        elif kind == "qr":  # T = QR, R k = Qᵀb
            Q, R = np.linalg.qr(T)
            k = np.linalg.solve(R, Q.T @ b)
        else:  # generalised inverse T† = V Σ⁻¹ Uᵀ (4.72–4.73)
            U, s, Vt = np.linalg.svd(T, full_matrices=False)
            k = Vt.T @ ((U.T @ b) / s)
        return SynthesisOutput(k, solver_status=kind)

    return solve


def prepare_normal_equations(ctx: Ctx) -> Callable[[], SynthesisOutput]:
    return _least_squares(ctx, "normal_equations")


def prepare_qr(ctx: Ctx) -> Callable[[], SynthesisOutput]:
    return _least_squares(ctx, "qr")


def prepare_svd(ctx: Ctx) -> Callable[[], SynthesisOutput]:
    return _least_squares(ctx, "svd")


def prepare_qp_ls(ctx: Ctx) -> Callable[[], SynthesisOutput]:
    """The backend object and the bounds (setup); ``solve`` forms the QP P = TᵀT, q = −Tᵀb
    (seed 4.71) and solves it once. The suite's residuals are computed in evaluate, outside
    the timed region, from the answer and the multipliers the backend returned."""
    task: SynthesisInstance = ctx.instance
    backend = make_qp(ctx.backend, ctx.settings, ctx.time_limit)
    orientation = ctx.method_params["orientation"]
    lb, ub = qp_bounds(orientation_sign(orientation, task.k_lstsq))

    def solve() -> SynthesisOutput:
        if task.singular:
            return SynthesisOutput(None, singular_message(task), problem=f"box:{orientation}")
        qp = ls_to_qp(task.T, task.b, lb=lb, ub=ub)
        r = backend.solve(qp, residuals=False)
        return SynthesisOutput(
            r.x if r.found else None,
            "" if r.found else f"QP backend: {r.status}",
            solver_status=r.status,
            iterations=r.iterations,
            qp_solver_time_s=r.solve_time_s,
            qp_call_time_s=r.call_time_s,
            problem=f"box:{orientation}",
            qp=qp,
            qp_raw=r,
        )

    return solve
