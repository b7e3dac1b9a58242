"""Method ``qp`` of the ``redundancy`` family: one QP per control step (lean: buffers
preallocated, one backend object, warm start), position limits as velocity dampers
(Haviland & Corke 2020), a slack variant for infeasible steps.  Each step's QP and the
solver's primal-dual answer are kept by reference (the damper bounds, a pure function of q_k,
are recomputed when the suite reads them) for the suite's residual check (evaluate.py)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from bench.backends import make_qp
from bench.backends.qp import QP
from bench.registry import Ctx, LogRange, Param, Range
from problems.redundancy.instance import RedundancyInstance, RedundancyOutput, StepQP
from problems.redundancy.laws import DamperBounds, damper_bounds
from problems.redundancy.resolved_rate import K_PARAM
from problems.redundancy.scales import speed_gain
from problems.redundancy.steps import run_steps

#: qp's default gain: the share of the joint speed limits k_w ∇w(q₀) reaches at the start
QP_GAIN = 2.0
SLACK_BOUND = 1e6  # finite stand-in for an unbounded slack (some QP solvers want finite bounds)

QP_PARAMS = (
    Param(
        "slack",
        "str",
        "auto",
        "auto: slack QP only when the hard QP fails; always; never",
        choices=("auto", "always", "never"),
    ),
    Param("slack_weight", "float", 1e4, "λ, weight of ½‖δ‖² in the slack variant", min=1e-6),
    Param(
        "eta", "float", 1.0, "velocity-damper gain η (rad/s)", min=1e-6, space=LogRange(0.1, 10.0)
    ),
    Param(
        "rho_i", "float", 0.9, "damper influence distance ρi (rad)", min=1e-6, space=Range(0.2, 1.5)
    ),
    Param(
        "rho_s", "float", 0.05, "damper stopping distance ρs (rad)", min=0.0, space=Range(0.0, 0.15)
    ),
    K_PARAM,
    Param(
        "gain",
        "float",
        QP_GAIN,
        "manipulability gain as a share of the joint speed limits: k_w = gain × min_i "
        "q̇max_i / |∂w/∂q_i(q₀)| (as gradient_projection's; scale-free); the front's parameter",
        min=0.0,
        space=LogRange(0.01, 100.0),
    ),
    Param(
        "k_w",
        "float",
        None,
        "the manipulability gain itself (rad²/s per unit of w), replacing the normalised default",
        min=0.0,
    ),
)


class QPSteps(Sequence):
    """The per-step QPs of one ``qp`` run as :class:`StepQP`, built on access from what the
    loop kept: (slack?, c, J_r, v, result) per step and the trajectory for the bounds."""

    def __init__(self, step: QPStep, kept: list, Q: np.ndarray) -> None:
        self.s, self.kept, self.Q = step, kept, Q

    def __len__(self) -> int:
        return len(self.kept)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        slack, c, Jr, v, res = self.kept[k]
        s = self.s
        lb, ub = damper_bounds(self.Q[k], s.q_min_b, s.q_max_b, s.qd_max, *s.damper)
        if not slack:
            qp = QP(s.P, c, A=Jr, b=v, lb=lb, ub=ub)
        else:
            n, r = s.n, s.r
            A = np.hstack((Jr, np.eye(r)))
            qs = np.r_[c, np.zeros(r)]
            qp = QP(s.Ps, qs, A=A, b=v, lb=np.r_[lb, s.lbs[n:]], ub=np.r_[ub, s.ubs[n:]])
        return StepQP(qp, res.x, res.y, res.z, res.z_box)


class QPStep:
    """One QP per step (lean: buffers preallocated, one backend object, warm start):

        min ½‖q̇‖² − k_w ∇wᵀq̇  s.t.  J q̇ = v,  max(−q̇max, damper⁻) ≤ q̇ ≤ min(q̇max, damper⁺)

    and, when that is infeasible (or always, with ``slack="always"``), the slack variant
    x = [q̇; δ], cost ½‖q̇‖² + ½ λ‖δ‖² − k_w ∇wᵀq̇, J q̇ + δ = v."""

    def __init__(self, inst: RedundancyInstance, backend: str, settings: str, time_limit, mp: dict):
        self.QP = QP
        self.solver = make_qp(backend, settings, time_limit)
        n, r = inst.robot.n, len(inst.rows)
        self.n, self.r = n, r
        self.kw = float(mp["k_w"]) if mp["k_w"] is not None else speed_gain(inst, mp["gain"])
        self.q_min, self.q_max, self.qd_max = inst.q_min, inst.q_max, inst.qd_max
        self.q_min_b, self.q_max_b = inst.q_min, inst.q_max
        self.damper = (mp["eta"], mp["rho_i"], mp["rho_s"])
        self.bounds = DamperBounds(inst.q_min, inst.q_max, inst.qd_max, *self.damper)
        self.mode = mp["slack"]
        self.P = np.eye(n)
        self.Ps = np.diag(np.r_[np.ones(n), np.full(r, mp["slack_weight"])])
        self.As = np.zeros((r, n + r))
        self.As[:, n:] = np.eye(r)
        self.qs = np.zeros(n + r)
        self.lbs = np.full(n + r, -SLACK_BOUND)
        self.ubs = np.full(n + r, SLACK_BOUND)
        self.reset()

    def reset(self) -> None:
        self.warm = True
        self.x_prev = None
        self.xs_prev = None
        self.t_solver = 0.0
        self.t_call = 0.0
        self.iters = 0
        self.slack_steps = 0
        self.last_status = ""
        self.kept = []  # per step: (slack?, c, J_r, v, result), by reference

    def __call__(self, q, Jr, v, g):
        lb, ub = self.bounds(q)
        c = -self.kw * g
        if self.mode != "always":
            res = self._solve(self.QP(self.P, c, A=Jr, b=v, lb=lb, ub=ub), self.x_prev)
            if res.found:
                self.x_prev = res.x if self.warm else None
                self.kept.append((False, c, Jr, v, res))
                return res.x
            if self.mode == "never":
                return None
        n = self.n
        self.As[:, :n] = Jr
        self.qs[:n] = c
        self.lbs[:n] = lb
        self.ubs[:n] = ub
        qp = self.QP(self.Ps, self.qs, A=self.As, b=v, lb=self.lbs, ub=self.ubs)
        res = self._solve(qp, self.xs_prev)
        if not res.found:
            return None
        self.slack_steps += 1
        self.xs_prev = res.x if self.warm else None
        self.kept.append((True, c, Jr, v, res))
        return res.x[:n]

    def _solve(self, qp, x0):
        """One solve, warm-started from ``x0``; a backend that rejects the warm start
        (direct:proxqp does, and warm-starts itself from its previous result) is solved cold
        and never passed one again."""
        res = self.solver.solve(qp, initvals=x0, residuals=False)
        self._account(res)
        if not res.found and x0 is not None and res.status.startswith("exception"):
            self.warm = False
            res = self.solver.solve(qp, initvals=None, residuals=False)
            self._account(res)
        return res

    def _account(self, res) -> None:
        self.t_solver += res.solve_time_s
        self.t_call += res.call_time_s
        self.iters += res.iterations or 0
        self.last_status = res.status

    def output(self, t, Q, ns, failed_at=None) -> RedundancyOutput:
        Q = Q.copy()
        return RedundancyOutput(
            t,
            Q,
            ns.copy(),
            self.t_solver,
            self.t_call,
            self.iters,
            self.slack_steps,
            failed_at,
            f"QP failed at step {failed_at} ({self.last_status})" if failed_at is not None else "",
            self.last_status,
            step_qps=QPSteps(self, self.kept[: len(ns)], Q),
        )


def prepare_qp(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    """Build the per-step QP on the case's backend (setup); ``solve`` runs the control loop."""
    mp = ctx.method_params
    if not mp["rho_s"] < mp["rho_i"]:
        raise ValueError("qp: rho_s must be smaller than rho_i")
    inst = ctx.instance
    step = QPStep(inst, ctx.backend, ctx.settings, ctx.time_limit, mp)
    return lambda: run_steps(inst, "qp", qp_step=step, K=mp["K"])
