"""Method ``convex`` of the ``min_time`` family: the path-domain problem of Verscheure et al.
2009 in a = s̈, b = ṡ² with b' = 2a, τ = m(s) a + c(s) b + g(s) (m = M q', c = M q'' +
C(q, q') q', g = G), minimising Σ 2Δs/(√b_k + √b_{k+1}); as an SOCP on Clarabel / ECOS through
their own APIs (CSC arrays assembled in problems/min_time/socp.py) or as the convex NLP in b on
casadi:ipopt. The limits are imposed at both ends of every interval with that interval's a_k —
the same "Interpolation" discretisation as toppra, so both solve the same problem.

Setup: the shared coefficients (problems/min_time/path_data.py, cached on the instance), the
normalised rows, the row pruning and the CSC arrays. Timed solve: the solver (construction
included) and the time law.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable
from importlib.metadata import version
from time import perf_counter_ns

import numpy as np

from bench.backends.nlp import nlp_backend
from bench.registry import Choice, Ctx, Param
from bench.settings import solver_options
from problems.min_time import socp, toppra_method
from problems.min_time.instance import (
    DEFAULT_GRIDPOINTS,
    MinTimeInstance,
    MinTimeOutput,
    cannot_honour,
    method_grid,
    on_path,
)
from problems.min_time.path_data import path_coefficients, second_order_rows, time_scale
from problems.min_time.trajectory import ConstAccelTimeLaw

SOCP_BACKENDS = {"direct:clarabel-socp": "clarabel", "direct:ecos-socp": "ecos"}

PARAMS = (
    toppra_method.GRID,
    Param(
        "tuning",
        "str",
        "fast",
        "Clarabel only: 'fast' (default: iterative refinement of the KKT solves off; the "
        "preset's tolerances unchanged, the same durations on every built-in instance) or "
        "'default' (the solver's own settings under the preset)",
        choices=tuple(socp.CLARABEL_TUNINGS),
        space=Choice(*socp.CLARABEL_TUNINGS),
    ),
    Param(
        "build",
        "str",
        "setup",
        "Clarabel only: where the solver object is constructed (equilibration, presolve, "
        "symbolic factorisation): 'setup' (default: in prepare, as toppra evaluates its "
        "constraints there, reused by every solve() call: the timed region is its iterations "
        "only) or 'solve' (inside the timed solve)",
        choices=("solve", "setup"),
        space=Choice("solve", "setup"),
    ),
)


def socp_probe(mod: str) -> Callable[[], tuple[bool, str, str]]:
    """The probe of a direct SOCP backend: is solver module ``mod`` installed (not imported)."""

    def probe():
        if importlib.util.find_spec(mod) is None:
            return False, "", f"{mod} is not installed"
        return True, f"{mod} {version(mod)}", ""

    return probe


def convex_rows(inst: MinTimeInstance, s: np.ndarray, loose: bool = True):
    """(rows, B, two-point rows) of the path-domain problem on grid s: the shared
    coefficients, normalised by each limit and by the ṡ² scale B, a eliminated, implied rows
    dropped; with ``loose`` the huge velocity bounds are left out (checked on the solution)."""
    rows = second_order_rows(inst, path_coefficients(inst, s))
    B = time_scale(rows)
    tp = socp.two_point_rows(rows, s, B, loose_vmax=socp.LOOSE_VMAX if loose else np.inf)
    return rows, B, tp


def prepare_convex(ctx: Ctx) -> Callable[[], MinTimeOutput]:
    """Verscheure et al. 2009 on the grid: the SOCP on clarabel / ecos, or the convex NLP in
    b̃ = ṡ²/B on Ipopt, both on the same pruned, normalised rows."""
    inst: MinTimeInstance = ctx.instance
    skip = cannot_honour(inst, "convex")
    if skip:
        return skip
    s = method_grid(inst, ctx.method_params.get("gridpoints", DEFAULT_GRIDPOINTS))
    _, B, tp = convex_rows(inst, s)
    if ctx.backend in SOCP_BACKENDS:
        return _prepare_socp(ctx, inst, s, B, tp)
    return _prepare_nlp(ctx, inst, s, B, tp)


def _prepare_nlp(ctx: Ctx, inst: MinTimeInstance, s, B, tp) -> Callable[[], MinTimeOutput]:
    import casadi as ca
    import scipy.sparse as sp

    N = len(s)
    nb = N - 2
    ds = np.diff(s)
    x = ca.SX.sym("x", nb)
    b = ca.vertcat(0, x, 0)
    f = ca.sum1(2 * ca.DM(ds) / (ca.sqrt(b[:-1]) + ca.sqrt(b[1:])))
    # rows c0 b̃_k + c1 b̃_{k+1} ≤ h (b̃_0 = b̃_{N−1} = 0 dropped)
    m0, m1 = tp.k >= 1, tp.k + 1 <= nb
    ri = np.arange(tp.count)
    G = sp.csc_matrix(
        (
            np.concatenate([tp.c0[m0], tp.c1[m1]]),
            (np.concatenate([ri[m0], ri[m1]]), np.concatenate([tp.k[m0] - 1, tp.k[m1]])),
        ),
        shape=(tp.count, nb),
    )
    g = ca.mtimes(ca.DM(G), x) if tp.count else ca.SX(0, 1)
    # bound_relax_factor 0: Ipopt then keeps b strictly inside b > 0, so √b stays defined
    nlp = nlp_backend(
        ctx.backend, ctx.settings, ctx.time_limit, options={"ipopt": {"bound_relax_factor": 0.0}}
    )
    h = nlp.build({"x": x, "f": f, "g": g})
    ubx = np.full(nb, np.inf)
    ubx[tp.vel - 1] = tp.vmax
    lbx = np.zeros(nb)
    # start: a small profile b̃ = β·4σ(1−σ) below every bound
    sig = s[1:-1]
    x0 = 0.5 * np.minimum(ubx, 1.0) * 4 * sig * (1 - sig) + 1e-6
    lbg = np.full(tp.count, -np.inf)

    def solve():
        r = nlp.solve(h, x0, lbx, ubx, lbg, tp.h)
        spent = r.solve_time_s
        if r.x is not None and r.found and tp.loose_violated(r.x):
            ubx2 = ubx.copy()
            ubx2[tp.loose - 1] = tp.loose_max
            r = nlp.solve(h, r.x, lbx, ubx2, lbg, tp.h)
            spent += r.solve_time_s
        if r.x is None or not r.found:
            st = "infeasible" if "nfeasib" in r.status else "failed"
            return MinTimeOutput(
                st, r.status, f"ipopt: {r.status}", iterations=r.iterations, solver_time=spent
            )
        sd = np.sqrt(B * np.concatenate([[0.0], np.maximum(r.x, 0.0), [0.0]]))
        law = ConstAccelTimeLaw(s, sd)
        return MinTimeOutput(
            "ok",
            r.status,
            "",
            law.duration,
            on_path(inst, law),
            np.column_stack([s, sd]),
            r.iterations,
            r.f / math.sqrt(B),
            solver_time=spent,
        )

    return solve


def _prepare_socp(ctx: Ctx, inst: MinTimeInstance, s, B, tp) -> Callable[[], MinTimeOutput]:
    """The SOCP (problems/min_time/socp.py) on clarabel or ecos; if a velocity bound left out
    of it binds, it is put back and the problem solved again (inside the timed solve)."""
    data = socp.assemble(tp, s, B)
    solver = SOCP_BACKENDS[ctx.backend]
    opts = solver_options(solver, ctx.settings, ctx.time_limit)
    mp = ctx.method_params
    tuning, build = mp.get("tuning", "fast"), mp.get("build", "setup")
    if solver != "clarabel":  # Clarabel's options: ECOS has neither
        tuning, build = "default", "solve"
    opts = {**opts, **socp.CLARABEL_TUNINGS[tuning]} if solver == "clarabel" else opts
    run = socp.SOLVERS[solver]
    if build == "setup":  # constructed once here; each solve() restarts it from scratch
        t0 = perf_counter_ns()
        built = socp.clarabel_solver(data, opts)
        setup_s = (perf_counter_ns() - t0) * 1e-9

        def run(d, o, _run=run):
            return socp.clarabel_result(built, setup_s) if d is data else _run(d, o)

    def solve():
        d = data
        r = run(d, opts)
        spent = r.solver_time_s
        if r.ok and tp.loose_violated(r.x[: d.nb]):  # a left-out bound binds: put it back
            d = socp.assemble(convex_rows(inst, s, loose=False)[2], s, B)
            r = run(d, opts)
            spent += r.solver_time_s
        if not r.ok:
            st = "infeasible" if r.infeasible else "failed"
            return MinTimeOutput(
                st,
                r.status,
                f"{ctx.backend}: {r.status}",
                iterations=r.iterations,
                solver_time=spent,
            )
        sd = d.sd(r.x)
        law = ConstAccelTimeLaw(s, sd)
        return MinTimeOutput(
            "ok",
            r.status,
            "",
            law.duration,
            on_path(inst, law),
            np.column_stack([s, sd]),
            r.iterations,
            socp.duration(d, r.x),
            solver_time=spent,
        )

    return solve
