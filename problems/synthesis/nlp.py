"""Methods ``nlp_structural`` and ``nlp_minimax`` of the ``synthesis`` family: minimise the
structural error φ(ψ_k; k) − φ̄_k itself (RMS, or the maximum by an epigraph), with φ from the
line–circle intersection of seed 4.74 on the start's assembly branch, from the least-squares
answer, subject to the linkage assembling over the whole input range (and, optionally, a
minimum transmission angle). A phase 1 first moves an infeasible start to the nearest
feasible k; the better feasible of the NLP's answer and the start is kept, and the columns
``improved`` and ``nlp_kept`` say which (so no table credits the NLP with its start's design)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.backends.nlp import nlp_backend
from bench.registry import Choice, Ctx, IntRange, LogRange, Param
from bench.verdicts import KKT, nlp_kkt
from problems.synthesis import fourbar as fb
from problems.synthesis.instance import SynthesisInstance, SynthesisOutput, singular_message
from problems.synthesis.reference import qp_bounds

NLP_PARAMS = (
    Param(
        "margin",
        "float",
        1e-3,
        "assembly margin: (S − C²)/S ≥ margin on the ψ grid (4.74 discriminant, normalised)",
        min=0.0,
        max=0.5,
        space=LogRange(1e-4, 0.1),
    ),
    Param(
        "mu_min_deg",
        "float",
        0.0,
        "minimum transmission angle (0 = no constraint)",
        min=0.0,
        max=89.0,
    ),
    Param(
        "grid",
        "int",
        181,
        "ψ samples of the assembly/transmission constraints",
        min=2,
        max=5000,
        space=IntRange(31, 721, log=True),
    ),
    Param(
        "sqp_qpsol",
        "str",
        "qpoases",
        "QP solver inside casadi:sqpmethod (qrqp is the harness default)",
        choices=("qpoases", "qrqp"),
        space=Choice("qpoases", "qrqp"),
    ),
)
NLP_BACKENDS = ("casadi:ipopt", "casadi:sqpmethod")


def _measure(task: SynthesisInstance, k, branch: int, kind: str) -> float:
    """The NLP's own measure (rad): RMS or max |φ(ψ_k) − φ̄_k|; inf if a task point is unreached."""
    e = fb.structural_error(k, task.psi, task.phi, branch)
    if not np.isfinite(e).all():
        return math.inf
    return float(np.sqrt(np.mean(e**2))) if kind == "rms" else float(np.abs(e).max())


def _feasible(task: SynthesisInstance, k, mu_min_deg: float) -> bool:
    """Assembles over the whole input range (and meets the transmission bound, if any)."""
    if k is None or not np.isfinite(k).all() or not np.isfinite(fb.lengths_from_k(k)).all():
        return False
    if not (fb.assembly_margin(k, task.psi_check) > 0).all():
        return False
    if mu_min_deg > 0:
        cmu = fb.transmission_cos(k, task.psi_check)
        return bool((np.abs(cmu) <= math.cos(math.radians(mu_min_deg)) + 1e-6).all())
    return True


@dataclass
class StructuralProblem:
    """The NLP a structural method poses (phase 2): min f(x) s.t. lbg ≤ g(x) ≤ ubg, lbx ≤ x ≤
    ubx, x = k (RMS) or (k, t) (minimax epigraph) — what the verdict ``solved`` re-measures
    feasibility and stationarity on (evaluate). ``sym`` holds the casadi expressions (x, f,
    g); their function and derivatives are built on first use, in evaluate, outside the
    method's timed setup."""

    kind: str  # "rms" | "max"
    branch: int
    sym: tuple  # casadi (x, f, g)
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    _fg: Any = None

    def variables(self, task: SynthesisInstance, k: np.ndarray) -> np.ndarray:
        """The NLP's x for design k: k itself, or (k, t) with the tightest t = max|e| [deg]."""
        if self.kind == "rms":
            return np.asarray(k, float)
        return np.r_[np.asarray(k, float), _start_t(task, k, self.branch)]

    def kkt(self, x: np.ndarray, active_tol: float) -> KKT:
        """Constraint violation and stationarity at x (bench/verdicts.py ``nlp_kkt``)."""
        if self._fg is None:
            import casadi as ca

            xs, f, g = self.sym
            self._fg = ca.Function("fg", [xs], [ca.gradient(f, xs), g, ca.jacobian(g, xs)])
        gf, g, J = (np.asarray(v, float) for v in self._fg(x))
        return nlp_kkt(
            x, gf.ravel(), g.ravel(), J, self.lbx, self.ubx, self.lbg, self.ubg, active_tol
        )


def _structural_nlp(ctx: Ctx, kind: str) -> Callable[[], SynthesisOutput]:
    """Build the phase-1 and phase-2 NLPs (setup); ``solve`` runs them from the LS answer."""
    import casadi as ca

    task: SynthesisInstance = ctx.instance
    mp = ctx.method_params
    margin, mu_min = mp["margin"], mp["mu_min_deg"]
    nb = nlp_backend(ctx.backend, ctx.settings, ctx.time_limit)
    if nb.plugin in ("sqpmethod", "qrsqp") and mp["sqp_qpsol"] == "qpoases":
        # the harness's sqpmethod default QP solver (qrqp) stalls on these small dense
        # problems (seconds per iteration); qpOASES solves the same QPs in microseconds
        nb.options["qpsol"] = "qpoases"
        nb.options["qpsol_options"] = {"printLevel": "none", "error_on_fail": False}
    if task.singular:
        return lambda: SynthesisOutput(
            None, singular_message(task) + "; no least-squares start", problem="nlp"
        )
    k0 = np.array(task.k_lstsq, float)
    branch = fb.best_branch(k0, task.psi, task.phi)
    sign = np.where(k0 < 0, -1.0, 1.0)
    lbk, ubk = qp_bounds(sign)
    k0c = np.clip(k0, lbk, ubk)
    grid = np.linspace(task.psi_check[0], task.psi_check[-1], mp["grid"])

    k = ca.SX.sym("k", 3)
    g_asm = fb.casadi_assembly_margin(k, grid)
    g_list, lbg, ubg = [g_asm], [np.full(len(grid), margin)], [np.full(len(grid), np.inf)]
    if mu_min > 0:
        cmu = fb.casadi_transmission_cos(k, grid)
        g_list.append(cmu * cmu)
        lbg.append(np.full(len(grid), -np.inf))
        ubg.append(np.full(len(grid), math.cos(math.radians(mu_min)) ** 2))
    # phase 1 (only used when the start is infeasible): nearest k that satisfies them
    scale = np.maximum(np.abs(k0c), 0.1)
    h1 = nb.build({"x": k, "f": ca.sumsqr((k - k0c) / scale), "g": ca.vertcat(*g_list)})
    # phase 2: the structural error itself, on the start's assembly branch
    phi_k = fb.casadi_output_angle(k, task.psi, branch)
    err = ca.atan2(ca.sin(phi_k - task.phi), ca.cos(phi_k - task.phi))
    err_deg = err * (180.0 / math.pi)
    m = task.m
    if kind == "rms":
        x = k
        f = ca.sumsqr(err_deg) / m
        g2, lbg2, ubg2 = list(g_list), list(lbg), list(ubg)
        lbx, ubx = lbk, ubk
    else:  # epigraph: min t  s.t. −t ≤ e_k ≤ t
        t = ca.SX.sym("t")
        x = ca.vertcat(k, t)
        f = t
        g2 = list(g_list) + [err_deg - t, err_deg + t]
        lbg2 = list(lbg) + [np.full(m, -np.inf), np.zeros(m)]
        ubg2 = list(ubg) + [np.zeros(m), np.full(m, np.inf)]
        lbx, ubx = np.r_[lbk, 0.0], np.r_[ubk, np.inf]
    h2 = nb.build({"x": x, "f": f, "g": ca.vertcat(*g2)})
    lbg1, ubg1 = np.concatenate(lbg), np.concatenate(ubg)
    lbg2, ubg2 = np.concatenate(lbg2), np.concatenate(ubg2)
    problem = StructuralProblem(
        kind,
        branch,
        (x, f, ca.vertcat(*g2)),
        np.asarray(lbx, float),
        np.asarray(ubx, float),
        lbg2,
        ubg2,
    )

    def solve() -> SynthesisOutput:
        notes, iters = [], 0
        start_ok = _feasible(task, k0, mu_min)
        start_val = _measure(task, k0, branch, kind) if start_ok else math.inf
        kc = k0c
        if not _feasible(task, k0c, mu_min) or fb.assembly_margin(k0c, grid).min() < margin:
            r1 = nb.solve(h1, k0c, lbk, ubk, lbg1, ubg1)
            iters += r1.iterations or 0
            if r1.x is not None and np.isfinite(r1.x).all():
                kc = r1.x
            notes.append(f"LS start violates the NLP constraints: phase 1 ({r1.status})")
        x0 = kc if kind == "rms" else np.r_[kc, _start_t(task, kc, branch)]
        r2 = nb.solve(h2, x0, lbx, ubx, lbg2, ubg2)
        iters += r2.iterations or 0
        cands = []
        if r2.x is not None and np.isfinite(r2.x).all():
            cands.append(("NLP", r2.x[:3]))
        cands.append(("phase 1", kc) if kc is not k0c else ("LS start", k0))
        best, best_val = None, start_val
        for name, kk in cands:
            if _feasible(task, kk, mu_min):
                val = _measure(task, kk, branch, kind)
                if val < best_val or (best is None and val == best_val and name == "NLP"):
                    best, best_val = (name, np.array(kk, float)), val
        unit = "RMS" if kind == "rms" else "max"
        if math.isfinite(start_val):
            sv = f"{math.degrees(start_val):.4g}°"
        elif _feasible(task, k0, 0.0):
            sv = f"inf (transmission angle below {mu_min:g}°)"
        else:
            sv = "inf (does not assemble)"
        notes.insert(0, f"LS start {unit} {sv}, branch {branch:+d}")
        common = {"solver_status": r2.status, "iterations": iters, "notes": notes}
        common.update(problem="nlp", nlp=problem)
        if best is None:
            if start_ok:
                notes.append(f"NLP ({r2.status}) did not improve: kept the LS start")
                return SynthesisOutput(k0, kept="LS start", improved=False, **common)
            return SynthesisOutput(
                None,
                "the LS start is infeasible (assembly over the input range"
                + (f", transmission ≥ {mu_min:g}°" if mu_min > 0 else "")
                + f") and the NLP found no feasible design ({r2.status})",
                improved=False,
                **common,
            )
        improved = best[0] == "NLP" and best_val < start_val  # start_val = inf if infeasible
        if not improved:
            notes.append(f"NLP ({r2.status}) did not improve on its start")
        notes.append(f"kept {best[0]} ({r2.status}): {unit} {math.degrees(best_val):.4g}°")
        return SynthesisOutput(best[1], kept=best[0], improved=improved, **common)

    return solve


def _start_t(task: SynthesisInstance, k, branch: int) -> float:
    e = fb.structural_error(k, task.psi, task.phi, branch)
    e = np.where(np.isfinite(e), e, math.pi)
    return float(np.degrees(np.abs(e).max()))


def prepare_nlp_structural(ctx: Ctx) -> Callable[[], SynthesisOutput]:
    return _structural_nlp(ctx, "rms")


def prepare_nlp_minimax(ctx: Ctx) -> Callable[[], SynthesisOutput]:
    return _structural_nlp(ctx, "max")
