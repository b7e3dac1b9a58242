"""Method ``collocation`` of the ``min_time`` family: time-domain direct transcription in the
path coordinate with free final time (problems/min_time/collocation_nlp.py: states (s, ṡ) and
control s̈, or with a jerk limit states (s, ṡ, s̈) and control s⃛, exact integration, normalised
units), built once per instance and grid size (cached on the instance; the setup of the first
call), its functions compiled to C (``codegen``, the engine's compile cache), casadi:ipopt.

Rows: the NLP carries the rows that can bind (velocity joints that set the velocity bound,
acceleration / torque joints whose rows survive the path-domain pruning); the others are
checked on the solution and, if violated, added back and the problem re-solved from the
solution, inside the timed solve (an NLP built then, without codegen, every call alike).
Guess: the 3-4-5 baseline, or with ``warm_start=path`` the toppra solution (computed inside
the timed solve) and, without a jerk limit, Ipopt's warm-start options."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from bench.registry import Choice, Ctx, Param
from problems import codegen as cg
from problems.min_time import collocation_nlp as mc
from problems.min_time.instance import (
    DEFAULT_GRIDPOINTS,
    MinTimeInstance,
    MinTimeOutput,
    grid_param,
    method_grid,
    on_path,
    toppra_problem,
)
from problems.min_time.path_domain import convex_rows
from problems.min_time.scaled import scaled_duration
from problems.min_time.trajectory import ConstAccelTimeLaw, IntegratorTimeLaw, ScaledTimeLaw

#: the collocation's default number of time nodes (the path-domain methods' default grid size:
#: at 200 nodes it misses the acceleration check on toppra's out-and-back robustness paths)
NODES = DEFAULT_GRIDPOINTS

PARAMS = (
    grid_param(
        NODES,
        "number of time nodes K (a count on the normalised motion, the same on every "
        "instance; the NLP's size and solve time grow with K, its compiled code does not)",
    ),
    Param(
        "warm_start",
        "str",
        "none",
        "initial guess: 'none' (the 3-4-5 baseline) or 'path' (the toppra solution, "
        "computed in the timed solve, and Ipopt's warm-start options)",
        choices=("none", "path"),
        space=Choice("none", "path"),
    ),
    Param(
        "codegen",
        "bool",
        True,
        "compile the NLP's functions to C (cached per machine) when a C compiler is found",
    ),
)

#: Ipopt options of a warm start from a good initial point (a small initial barrier
#: parameter, the start not pushed away from its bounds)
WARM_IPOPT = {"mu_init": 1e-6, "bound_push": 1e-9, "bound_frac": 1e-9}
MAX_SOLVES = 4  # 1 + re-solves with rows added back


def prepare_collocation(ctx: Ctx) -> Callable[[], MinTimeOutput]:
    inst: MinTimeInstance = ctx.instance
    mp = ctx.method_params
    grid = method_grid(inst, mp.get("gridpoints", NODES))
    K = len(grid)
    warm = mp.get("warm_start", "none") == "path"
    codegen = bool(mp.get("codegen", True)) and cg.probe()[0]
    _, _, tp = convex_rows(inst, grid)
    cache = inst.__dict__.setdefault("_colloc_cache", {})
    # with a jerk limit the toppra profile (piecewise-constant s̈) is no jerk-feasible start:
    # Ipopt's warm-start options then cost iterations (measured: 130 against 47), so only
    # the guess changes
    ipopt = WARM_IPOPT if warm and inst.qddd_max is None else {}

    def make(select, compiled: bool) -> mc.CollocationNLP:
        return mc.CollocationNLP(
            inst, grid, select, ctx.backend, ctx.settings, ctx.time_limit, compiled, ipopt
        )

    select = mc.binding_rows(inst, grid, tp.sources)
    key = (K, tuple(sorted(select.items())), ctx.backend, ctx.settings, codegen, warm)
    if key not in cache:
        cache[key] = make(select, codegen)
    nlp = cache[key]
    st, T0, _, _ = scaled_duration(inst, "poly345", 2001)
    T0 = T0 if st == "ok" and math.isfinite(T0) and T0 > 0 else 1.0
    x_base = nlp.guess_from_law(ScaledTimeLaw("poly345", T0))
    second_order = any(x is not None for x in (inst.qd_max, inst.qdd_max, inst.tau_max))
    prob = toppra_problem(inst, grid, "toppra:seidel") if warm and second_order else None

    def solve():
        x0 = x_base
        cur = nlp
        if prob is not None:
            pr = prob.solve()
            if pr.ok:
                x0 = cur.guess_from_law(ConstAccelTimeLaw(pr.gridpoints, pr.sd))
        r = cur.solve_once(x0)
        spent, solves, timings = r.solver_time_s, 1, dict(r.timings)
        while r.ok and solves < MAX_SOLVES:  # rows left out but violated: add, re-solve from r
            bad = cur.violated(r)
            if not bad:
                break
            sel = {k: tuple(sorted(set(cur.select[k]) | set(bad.get(k, ())))) for k in cur.select}
            cur = make(sel, False)
            r = cur.solve_once(np.clip(r.x, cur.lbx, cur.ubx))
            spent += r.solver_time_s
            solves += 1
            for k_, v_ in r.timings.items():
                timings[k_] = timings.get(k_, 0.0) + v_
        if not r.ok:
            stt = "infeasible" if "nfeasib" in r.status else "failed"
            return MinTimeOutput(
                stt, r.status, f"ipopt: {r.status}", iterations=r.iterations, solver_time=spent
            )
        law = IntegratorTimeLaw(r.t, r.s, np.maximum(r.sd, 0.0), r.u, r.sdd)
        msg = "" if solves == 1 else f"{solves} solves (rows added back after a check)"
        return MinTimeOutput(
            "ok",
            r.status,
            msg,
            r.T,
            on_path(inst, law),
            np.column_stack([r.s, r.sd]),
            r.iterations,
            r.T,
            solver_time=spent,
            timings=timings,
        )

    return solve
