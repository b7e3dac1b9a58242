"""Method ``pink`` of the ``redundancy`` family, a peer: pink's ``solve_ik`` step by step on the same path.

Tasks: a FrameTask on the tool frame (cost 1 on the task's axes, target x_d(t_{k+1}) each step,
gain 1, i.e. dead-beat) plus pink's ManipulabilityTask (same rows) or a PostureTask towards q0;
limits: pink's ConfigurationLimit and VelocityLimit on a copy of the robot's pinocchio model
carrying the instance's limits; QP solver: the backend's qpsolvers solver with the suite's
accuracy preset; warm-started with the previous step's displacement (``initvals``, which
``solve_ik`` forwards to ``qpsolvers.solve_problem``), as our ``qp`` is, unless
``warm_start=false``.  Pink's QP is nearly singular (its damping 1e-12), so the warm start
changes its answer, not only its time.  Step time = set_target + solve_ik (pink's task and
limit matrices, qpsolvers, the solver) + integrate + update.

For the suite's residual check (evaluate.py), ``qpsolvers.solve_problem`` is wrapped during
the solve by a recorder that keeps each step's ``Problem`` and ``Solution`` by reference (a
function call and a list append per step, inside pink's step time); pink itself is called
exactly as its users call it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from time import perf_counter_ns

import numpy as np

from bench.backends.qp import QP
from bench.registry import Ctx, LogRange, Param, Range
from bench.settings import solver_options
from problems.redundancy.instance import RedundancyOutput, StepQP
from problems.redundancy.scales import scales


def step_qp(problem, solution) -> StepQP:
    """One of pink's step QPs (a qpsolvers ``Problem``, variable Δq = q̇Δt) and its
    ``Solution`` as the suite's QP form and duals."""
    pr, so = problem, solution
    return StepQP(
        QP(pr.P, pr.q, G=pr.G, h=pr.h, A=pr.A, b=pr.b, lb=pr.lb, ub=pr.ub),
        so.x,
        so.y,
        so.z,
        so.z_box,
    )


class PinkSteps(Sequence):
    """The per-step QPs of one pink run as :class:`StepQP`, built on access."""

    def __init__(self, kept: list) -> None:
        self.kept = kept

    def __len__(self) -> int:
        return len(self.kept)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        return step_qp(*self.kept[k])


#: pink's defaults, scale-free (the Param texts): the cost is the best of 1e-5 … 1e-2 over
#: the development sets that stays admissible most often (at a Panda's w(q₀) ≈ 0.085 it is
#: pink's cost ≈ 0.012); the rate is pink's own manipulability_rate 0.1 at that w(q₀)
PINK_COST = 1e-3
PINK_RATE = 1.0

PINK_PARAMS = (
    Param(
        "secondary",
        "str",
        "manipulability",
        "pink's second task: its ManipulabilityTask or a PostureTask towards q0",
        choices=("manipulability", "posture"),
    ),
    Param(
        "cost",
        "float",
        PINK_COST,
        "weight of the secondary task (the frame task has cost 1): the ManipulabilityTask's "
        "cost is this / w(q₀), so that its residual weighs the same whatever w's magnitude "
        "(scale-free); a PostureTask takes it as is",
        min=0.0,
        space=LogRange(1e-5, 1.0),
    ),
    Param(
        "rate",
        "float",
        PINK_RATE,
        "requested increase of w per control step as a share of w(q₀): the "
        "ManipulabilityTask's manipulability_rate (w per step of pink's Δq) is this × w(q₀) "
        "(scale-free; pink's own default 0.1 is ≈ 1 × a Panda's w)",
        min=0.0,
        space=LogRange(1e-2, 100.0),
    ),
    Param(
        "gain",
        "float",
        1.0,
        "ManipulabilityTask gain (enters pink's QP only as gain·rate)",
        min=0.0,
        max=1.0,
        space=Range(0.05, 1.0),
    ),
    Param("warm_start", "bool", True, "pass the previous solution to the QP solver (initvals)"),
    Param(
        "free_rotation",
        "bool",
        False,
        "position tasks: set the FrameTask target's rotation to the tool's current one (so "
        "that pink's SE(3) error is the plain position error)",
    ),
)


def prepare_pink(ctx: Ctx) -> Callable[[], RedundancyOutput]:
    """pink's tasks, limits and model copy (setup); ``solve`` steps pink.solve_ik along the path."""
    import pink
    import pinocchio as pin
    import qpsolvers
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask, ManipulabilityTask, PostureTask

    inst = ctx.instance
    mp = ctx.method_params
    r, rows, sp = inst.robot, inst.rows, inst.path
    model = pin.Model(r.model)
    model.lowerPositionLimit = inst.q_min.copy()
    model.upperPositionLimit = inst.q_max.copy()
    model.velocityLimit = inst.qd_max.copy()
    data = model.createData()
    pos_cost = np.array([1.0 if i in rows else 0.0 for i in range(3)])
    rot_cost = np.array([1.0 if i + 3 in rows else 0.0 for i in range(3)])
    frame = FrameTask("tool", position_cost=pos_cost, orientation_cost=rot_cost)
    if mp["secondary"] == "manipulability":
        w0 = max(scales(inst).w0, 1e-12)
        if r.planar:
            mask = "planar_xy" if len(rows) == 2 else np.array([1.0, 1, 0, 0, 0, 1])
        else:
            mask = "position" if len(rows) == 3 else None
        second = ManipulabilityTask(
            "tool",
            model,
            cost=mp["cost"] / w0,
            gain=mp["gain"],
            manipulability_rate=mp["rate"] * w0,
            mask=mask,
        )
    else:
        second = PostureTask(cost=mp["cost"])
        second.set_target(inst.q0.copy())
    tasks = [frame, second]
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    solver = ctx.backend.split(":", 1)[1]
    opts = solver_options(solver, ctx.settings, ctx.time_limit)
    targets = [pin.SE3(sp.R[k], sp.p[k]) for k in range(sp.steps)]
    dt = inst.dt
    warm = bool(mp["warm_start"])
    # position task: the target's rotation is the tool's current one, so that pink's SE(3)
    # log error is the plain position error (its translation part is V(φ)⁻¹ p otherwise)
    free_rot = not inst.orient and mp["free_rotation"]

    def solve() -> RedundancyOutput:
        T = sp.steps
        Q = np.empty((T, r.n))
        ns = np.empty(T - 1, dtype=np.int64)
        conf = pink.Configuration(model, data, inst.q0.copy())
        Q[0] = conf.q
        clock = perf_counter_ns
        kept: list = []  # (Problem, Solution) of every step, by reference
        solve_problem = qpsolvers.solve_problem

        def recording(problem, *args, **kwargs):
            sol = solve_problem(problem, *args, **kwargs)
            kept.append((problem, sol))
            return sol

        dq = None  # the previous solution (a displacement, pink's QP variable)
        qpsolvers.solve_problem = recording
        try:
            for k in range(T - 1):
                t0 = clock()
                if free_rot:
                    Tk = conf.get_transform_frame_to_world("tool")
                    frame.set_target(pin.SE3(Tk.rotation, sp.p[k + 1]))
                else:
                    frame.set_target(targets[k + 1])
                try:
                    v = pink.solve_ik(
                        conf,
                        tasks,
                        dt,
                        solver=solver,
                        limits=limits,
                        safety_break=False,
                        initvals=dq,
                        **opts,
                    )
                except Exception as exc:  # noqa: BLE001 -- NoSolutionFound or a solver error ends the run
                    ns[k] = clock() - t0
                    return RedundancyOutput(
                        sp.t[: k + 1],
                        Q[: k + 1].copy(),
                        ns[:k].copy(),
                        failed_at=k,
                        fail_msg=f"pink failed at step {k}: {type(exc).__name__}",
                        solver_status="failed",
                        step_qps=PinkSteps(kept[:k]),
                    )
                conf.integrate_inplace(v, dt)
                if warm:
                    dq = v * dt
                ns[k] = clock() - t0
                Q[k + 1] = conf.q
        finally:
            qpsolvers.solve_problem = solve_problem
        return RedundancyOutput(sp.t, Q, ns, solver_status="ok", step_qps=PinkSteps(kept))

    return solve
