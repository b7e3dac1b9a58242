"""Method ``qp_tube`` of the ``redundancy`` family: one QP per control step that spends the
spare freedom and the tracking tolerance on manipulability, without ever passing a limit, and
a self-motion explorer that takes the arm off a ridge of w when a better one pays.

    min ½ q̇ᵀ(I + k_w h N) q̇ − k_w ∇w(q_k)ᵀq̇,   N = (−∇²w(q_k))₊
    s.t. v − ε/Δt ≤ J_r q̇ ≤ v + ε/Δt,   v = e/Δt − ½Δt a          (tracking tube)
         max(−q̇max, β(q_min − q_k)/Δt) ≤ q̇ ≤ min(q̇max, β(q_max − q_k)/Δt)   (limits)

* k_w = ``gain`` × min_i q̇max_i / |∂w/∂q_i(q₀)| (scales.py): scale-free, the same climb on a
  planar arm (w ≈ 1) and on an iiwa (w ≈ 0.1); at the default gain the unconstrained step
  would drive joints far beyond their limits, so the climb runs along the speed bounds;
* the optional look-ahead (``horizon`` h = share × the path's duration; 0 by default) adds
  minus the concave part of w's second-order model over h (N = the positive part of −∇²w by
  eigen-decomposition, so the QP stays convex);
* e is the dead-beat error to the *next* sample, x_d(t_{k+1}) − x(q_k) (as pink's FrameTask
  at gain 1), not a K e loop: the error of one step never accumulates;
* a = J̇ q̇ (the classical acceleration at q̈ = 0) feeds the second-order drift of the
  linearised task forward (``drift``), first at the previous step's velocity and then, for
  each of the ``refine`` re-linearisations, at the step's own answer (the QP solved again):
  the task error left by a step is then third order in its motion, so that the tube can take
  nearly all of the tolerance at any control period;
* ε = ``tube`` × the instance tolerance / sqrt(rows of that kind) per task row (a box inside
  the tolerance ball; ``tube = 0`` gives equality rows): the arm may leave the path by up to
  ε wherever that raises w — the slack-relaxed tracking of Haviland & Corke's MMC (2020),
  with a hard bound on the slack so that tracking stays admissible;
* one step covers at most the fraction β of the distance to a position limit (pink's
  ConfigurationLimit form), instead of ``qp``'s velocity dampers, whose influence distance
  (0.9 rad) holds joints away from the limits where w is often largest;
* the explorer (explore.py; ``explore``): probe samples along the self-motion of the task
  point, a few per step inside the step's time, find whether a ridge beyond the arm's own
  local maximum of w pays for the way there; a transit then replaces −k_w∇w by a pull along
  the self-motion towards it. A start that is a local maximum of w along the self-motion —
  a symmetric default start is one — is no longer a trap (issue 24).

When the QP is infeasible (the tube cannot be kept within the speed limits) during a transit,
the transit ends and the step is solved again as a climb; when it is still infeasible, the
slack variant x = [q̇; δ], cost ½q̇ᵀ(I + k_w h N)q̇ + ½λ‖δ‖², tube rows on J_r q̇ + δ, is
solved instead (counted as slack steps; the limits are never relaxed; a step that cannot keep
the tube spends nothing on w).  The kinematics, the QP data and the explorer come from
problems/redundancy/tube_kernel.py (one C call per build, or pinocchio and numpy); on
``direct:daqp`` the QP goes to a ``daqp.Model`` set up at the first step of every solve and
updated from step to step (workspace and working set kept: a warm start), on any other QP
backend through the suite's uniform QP interface, warm-started with the previous solution.
Each step's QP data (the last one solved) and the solver's primal-dual answer are recorded
(the data by the C code, the answer after the step's clock stops) for the suite's residual
check (evaluate.py).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from ctypes import c_int
from time import perf_counter_ns

import numpy as np

from bench.backends.qp import QP
from bench.registry import Ctx, IntRange, LogRange, Param, Range
from problems.redundancy.explore import explore_settings
from problems.redundancy.instance import (
    RedundancyInstance,
    RedundancyOutput,
    StepQP,
    tube_bounds,
)
from problems.redundancy.qp import SLACK_BOUND
from problems.redundancy.scales import speed_gain
from problems.redundancy.tube_kernel import make_kernel

#: defaults: the gain as a share of the joint speed limits (scales.speed_gain) and the
#: look-ahead as a share of the path's duration
TUBE_GAIN = 30.0
TUBE_HORIZON = 0.0
TUBE_EXPLORE = 0.1
TUBE_REFINE = 1
TUBE_TUBE = 0.9


TUBE_PARAMS = (
    Param(
        "gain",
        "float",
        TUBE_GAIN,
        "manipulability gain as a share of the joint speed limits: k_w = gain × min_i "
        "q̇max_i / |∂w/∂q_i(q₀)|, so that the unconstrained step k_w∇w at the start drives the "
        "fastest-pushed joint at gain × its limit (> 1: the climb runs at the speed limits; "
        "scale-free: w's magnitude cancels)",
        min=0.0,
        space=LogRange(1.0, 1000.0),
    ),
    Param(
        "k_w",
        "float",
        None,
        "the gain of −k_w∇wᵀq̇ itself (rad²/s per unit of w), replacing the normalised default",
        min=0.0,
    ),
    Param(
        "tube",
        "float",
        TUBE_TUBE,
        "tracking box half-width as a fraction of the instance tolerance (0: exact tracking)",
        min=0.0,
        max=1.0,
        space=Range(0.0, 0.95),
    ),
    Param(
        "beta",
        "float",
        0.5,
        "a step covers at most this fraction of the distance to a position limit",
        min=1e-3,
        max=1.0,
        space=Range(0.1, 1.0),
    ),
    Param(
        "horizon",
        "float",
        TUBE_HORIZON,
        "look-ahead of the second-order model of w as a share of the path's duration T: "
        "h = horizon × T adds ½ h q̇ᵀ(−∇²w)₊q̇ to the cost per unit k_w (0: first order only)",
        min=0.0,
        max=1.0,
        space=Range(0.0, 0.2),
    ),
    Param(
        "explore",
        "float",
        TUBE_EXPLORE,
        "the self-motion explorer (explore.py): the share of the path's duration one "
        "exploration cycle may take, which sets its probe samples per step (0: no explorer, "
        "the greedy climb only)",
        min=0.0,
        max=1.0,
        space=Range(0.0, 0.5),
    ),
    Param("drift", "bool", True, "feed the second-order drift ½Δt·J̇q̇ forward"),
    Param(
        "refine",
        "int",
        TUBE_REFINE,
        "re-linearisations of a step: the drift recomputed at the step's own velocity and the "
        "QP solved again (the step's second-order task error then follows its own motion, not "
        "the previous step's)",
        min=0,
        max=5,
        space=IntRange(0, 3),
    ),
    Param(
        "kernel",
        "str",
        "auto",
        "step kinematics: codegen (casadi → C), pinocchio, or auto (codegen when a C "
        "compiler works)",
        choices=("auto", "codegen", "pinocchio"),
    ),
    Param("slack_weight", "float", 1e4, "λ of the slack variant (infeasible steps)", min=1e-6),
)


def daqp_step_qp(
    H: np.ndarray,
    f: np.ndarray,
    A: np.ndarray,
    bu: np.ndarray,
    bl: np.ndarray,
    equality: bool,
    x: np.ndarray,
    lam: np.ndarray | None,
) -> StepQP:
    """A QP in daqp's form (min ½xᵀHx + fᵀx, bl ≤ [x; A x] ≤ bu; rows equalities when
    ``equality``) and daqp's answer (x, λ: Hx + f + [I; A]ᵀλ = 0, λ > 0 where an upper bound
    is active) as the suite's QP form with its duals (bench/backends/qp.py)."""
    n = len(f)
    lb, ub, ru, rl = bl[:n], bu[:n], bu[n:], bl[n:]
    zb = None if lam is None else lam[:n]
    lr = None if lam is None else lam[n:]
    if equality:
        return StepQP(QP(H, f, A=A, b=ru, lb=lb, ub=ub), x, lr, None, zb)
    z = None if lr is None else np.r_[np.maximum(lr, 0.0), np.maximum(-lr, 0.0)]
    return StepQP(QP(H, f, G=np.vstack((A, -A)), h=np.r_[ru, -rl], lb=lb, ub=ub), x, None, z, zb)


class TubeSteps(Sequence):
    """The per-step QPs of one ``qp_tube`` run as :class:`StepQP` (built on access from the
    recorded arrays; a slack step's QP is the slack variant it solved)."""

    def __init__(self, buf, m: int, equality: bool, lams: list, qps: list, slack: dict) -> None:
        self.b, self.m, self.equality = buf, m, equality
        self.lams, self.qps, self.slack = lams, qps, slack

    def __len__(self) -> int:
        return self.m

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(self.m))]
        if not 0 <= k < self.m:
            raise IndexError(k)
        if k in self.slack:
            return self.slack[k]
        if self.qps:  # recorded in the suite's form already (QP backends other than daqp)
            return self.qps[k]
        b = self.b
        H = b.rec_H[k] if b.rec_H is not None else np.eye(b.n)
        return daqp_step_qp(
            H,
            b.rec_f[k],
            b.rec_A[k],
            b.rec_bu[k],
            b.rec_bl[k],
            self.equality,
            b.rec_x[k],
            self.lams[k],
        )


class TubeRun:
    """The step loop of one ``qp_tube`` case (kernel, buffers and QP solver made in prepare;
    ``__call__`` is the timed solve and starts from the same state every time)."""

    def __init__(self, ctx: Ctx) -> None:
        inst: RedundancyInstance = ctx.instance
        mp = ctx.method_params
        self.inst = inst
        self.n, self.r = inst.robot.n, len(inst.rows)
        self.equality = not mp["tube"] > 0.0
        k_w = float(mp["k_w"]) if mp["k_w"] is not None else speed_gain(inst, mp["gain"])
        h = float(mp["horizon"]) * float(inst.params["duration"])
        self.kernel = make_kernel(
            inst,
            tube_bounds(inst, mp["tube"]),
            k_w,
            mp["beta"],
            mp["drift"],
            h,
            mp["kernel"],
            explore_settings(inst, mp["explore"]),
        )
        self.lookahead = h > 0.0
        self.refine = int(mp["refine"])
        self.direct = ctx.backend == "direct:daqp"
        if self.direct:
            import daqp

            from bench.settings import solver_options

            self.daqp = daqp
            self.opts = solver_options("daqp", ctx.settings, ctx.time_limit)
        else:
            from bench.backends import make_qp

            self.solver = make_qp(ctx.backend, ctx.settings, ctx.time_limit)
        n, r = self.n, self.r
        self.sense = np.zeros(n + r, dtype=c_int)
        if self.equality:
            self.sense[n:] = 5  # daqp: equality rows
        # slack variant x = [q̇; δ]: ½xᵀHs x + fsᵀx, bls ≤ [x; As x] ≤ bus
        self.Hs = np.diag(np.r_[np.ones(n), np.full(r, float(mp["slack_weight"]))])
        self.As = np.zeros((r, n + r))
        self.As[:, n:] = np.eye(r)
        self.fs = np.zeros(n + r)
        self.bus = np.empty(n + 2 * r)
        self.bls = np.empty(n + 2 * r)
        self.bus[n : n + r] = SLACK_BOUND
        self.bls[n : n + r] = -SLACK_BOUND
        self.senses = np.zeros(n + 2 * r, dtype=c_int)
        if self.equality:
            self.senses[n + r :] = 5

    # ------------------------------------------------------------------ solvers
    def _slack(self) -> StepQP | None:
        """The slack variant of the current step, solved; None when that fails too."""
        b, n, r = self.kernel.buf, self.n, self.r
        self.Hs[:n, :n] = b.Hq
        self.As[:, :n] = b.A
        self.fs[:n] = 0.0  # a step that cannot keep the tube spends nothing on w
        self.bus[:n] = b.bu[:n]
        self.bls[:n] = b.bl[:n]
        self.bus[n + r :] = b.bu[n:]
        self.bls[n + r :] = b.bl[n:]
        H, f, A, bu, bl = (a.copy() for a in (self.Hs, self.fs, self.As, self.bus, self.bls))
        if self.direct:
            x, _, flag, info = self.daqp.solve(H, f, A, bu, bl, self.senses, **self.opts)
            self.iters += int(info.get("iterations") or 0)
            if flag <= 0:
                return None
            return daqp_step_qp(H, f, A, bu, bl, self.equality, x, info.get("lam"))
        qp = self._qp(H, f, A, bu[n + r :], bl[n + r :], bl[: n + r], bu[: n + r])
        res = self.solver.solve(qp, residuals=False)
        self.iters += res.iterations or 0
        return StepQP(qp, res.x, res.y, res.z, res.z_box) if res.found else None

    def _qp(self, H, f, A, bu_rows, bl_rows, lb, ub) -> QP:
        """The suite's QP form of ``bl_rows ≤ A x ≤ bu_rows``, ``lb ≤ x ≤ ub`` (arrays owned)."""
        if self.equality:
            return QP(H, f, A=A, b=bu_rows.copy(), lb=lb.copy(), ub=ub.copy())
        return QP(
            H, f, G=np.vstack((A, -A)), h=np.r_[bu_rows, -bl_rows], lb=lb.copy(), ub=ub.copy()
        )

    # ------------------------------------------------------------------ loop
    def __call__(self) -> RedundancyOutput:
        return self._run_direct() if self.direct else self._run_generic()

    def _start(self):
        """Every solve starts from the same state: q_0, no previous velocity, fresh records,
        the kernel's look-ahead warm start reset, no solver model (set up at step 0)."""
        k = self.kernel
        k.buf.reset(self.inst.q0)
        k.bind()
        self.iters = 0
        self.slack = {}
        T = self.inst.path.steps
        return T, np.zeros(T - 1, dtype=np.int64), np.zeros(T - 1, dtype=np.int64)

    def _new_model(self):
        """A daqp.Model set up on the current step's data (the suite's accuracy preset)."""
        b = self.kernel.buf
        model = self.daqp.Model()
        model.setup(b.Hq, b.f, b.A, b.bu, b.bl, self.sense)
        if self.opts:
            s = model.settings
            s.update(self.opts)
            model.settings = s
        return model

    def _run_direct(self) -> RedundancyOutput:
        T, ns, qp_ns = self._start()
        kern, b = self.kernel, self.kernel.buf
        build, advance, clock = kern.build, kern.advance, perf_counter_ns
        f, A, bu, bl, Hq = b.f, b.A, b.bu, b.bl, b.Hq
        lookahead, n = self.lookahead, self.n
        lams = [None] * (T - 1)
        model = None  # set up at the first step and after a slack step, else updated
        for k in range(T - 1):
            t0 = clock()
            build(k)
            t1 = clock()
            if model is None:
                model = self._new_model()
            elif lookahead:
                model.update(H=Hq, f=f, A=A, bupper=bu, blower=bl)
            else:
                model.update(f=f, A=A, bupper=bu, blower=bl)
            x, _, flag, info = model.solve()
            if flag <= 0 and kern.transit_abort():  # the transit's pull is infeasible: climb
                self.iters += info["iterations"]
                build(k)
                model = self._new_model()
                x, _, flag, info = model.solve()
            for _ in range(self.refine if flag > 0 else 0):  # the drift at this velocity
                self.iters += info["iterations"]
                np.clip(x, bl[:n], bu[:n], out=b.qdp)
                build(k)
                model.update(H=Hq, f=f, A=A, bupper=bu, blower=bl)
                x, _, flag, info = model.solve()
                if flag <= 0:
                    break
            t2 = clock()
            self.iters += info["iterations"]
            if flag <= 0:
                sq = self._slack()
                if sq is None:
                    ns[k] = clock() - t0
                    return self._output(
                        k, ns, qp_ns, lams, [], f"QP failed at step {k} (daqp {flag})"
                    )
                self.slack[k] = sq
                x = sq.x
                model = None  # its working set belongs to the infeasible problem
            advance(k, x)
            ns[k] = clock() - t0
            qp_ns[k] = t2 - t1
            lams[k] = info["lam"]
        return self._output(None, ns, qp_ns, lams, [])

    def _run_generic(self) -> RedundancyOutput:
        T, ns, qp_ns = self._start()
        kern, b = self.kernel, self.kernel.buf
        build, advance, clock = kern.build, kern.advance, perf_counter_ns
        n = self.n
        qps: list[StepQP] = []
        x_prev = None
        warm = True
        for k in range(T - 1):
            t0 = clock()
            build(k)
            t1 = clock()
            qp = self._qp(
                b.Hq.copy(), b.f.copy(), b.A.copy(), b.bu[n:], b.bl[n:], b.bl[:n], b.bu[:n]
            )
            res = self.solver.solve(qp, initvals=x_prev, residuals=False)
            if not res.found and kern.transit_abort():  # the transit's pull is infeasible
                self.iters += res.iterations or 0
                build(k)
                qp = self._qp(
                    b.Hq.copy(), b.f.copy(), b.A.copy(), b.bu[n:], b.bl[n:], b.bl[:n], b.bu[:n]
                )
                res = self.solver.solve(qp, initvals=x_prev, residuals=False)
            if not res.found and x_prev is not None and res.status.startswith("exception"):
                warm = False  # the backend rejects a warm start: solve cold from now on
                res = self.solver.solve(qp, initvals=None, residuals=False)
            for _ in range(self.refine if res.found else 0):  # the drift at this velocity
                self.iters += res.iterations or 0
                np.clip(res.x, b.bl[:n], b.bu[:n], out=b.qdp)
                build(k)
                qp = self._qp(
                    b.Hq.copy(), b.f.copy(), b.A.copy(), b.bu[n:], b.bl[n:], b.bl[:n], b.bu[:n]
                )
                res = self.solver.solve(qp, initvals=res.x if warm else None, residuals=False)
                if not res.found:
                    break
            t2 = clock()
            self.iters += res.iterations or 0
            if res.found:
                x = res.x
                x_prev = x if warm else None
                sq = StepQP(qp, x, res.y, res.z, res.z_box)
            else:
                sq = self._slack()
                if sq is None:
                    ns[k] = clock() - t0
                    return self._output(
                        k, ns, qp_ns, [], qps, f"QP failed at step {k} ({res.status})"
                    )
                self.slack[k] = sq
                x = sq.x
                x_prev = None
            advance(k, np.ascontiguousarray(x[:n], float))
            ns[k] = clock() - t0
            qp_ns[k] = t2 - t1
            qps.append(sq)
        return self._output(None, ns, qp_ns, [], qps)

    def _explorer_note(self) -> str:
        k = self.kernel
        if not k.explore.on:
            return ""
        t, c, e, *ends = (int(x) for x in k.stats)
        return f"; explorer: {c} cycles, {e} probes, {t} transits, sweep ends {ends}"

    def _output(self, failed_at, ns, qp_ns, lams, qps, msg: str = "") -> RedundancyOutput:
        b = self.kernel.buf
        m = len(ns) if failed_at is None else failed_at
        sp = self.inst.path
        t = sp.t if failed_at is None else sp.t[: failed_at + 1]
        return RedundancyOutput(
            t,
            b.Q[: len(t)].copy(),
            ns[:m].copy(),
            iterations=self.iters,
            slack_steps=len(self.slack),
            failed_at=failed_at,
            fail_msg=msg,
            solver_status="ok" if failed_at is None else "failed",
            note=f"kernel {self.kernel.kind}" + self._explorer_note(),
            step_qps=TubeSteps(b, m, self.equality, lams, qps, dict(self.slack)),
            kin_ns=b.kin_ns[:m].copy(),
            build_ns=b.build_ns[:m].copy(),
            qp_ns=qp_ns[:m].copy(),
            codegen_s=self.kernel.codegen_s,
        )


def prepare_qp_tube(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    """Kernel (generated and compiled, or found in the cache), buffers, solver (setup);
    ``solve`` runs the control loop."""
    return TubeRun(ctx)
