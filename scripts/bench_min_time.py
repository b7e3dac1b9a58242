#!/usr/bin/env python
"""Benchmarks of the min_time family (issues 7, 13 §3 and 15).

    .venv/bin/python scripts/bench_min_time.py --issue15 [--repeat 7]   # every table below
    .venv/bin/python scripts/bench_min_time.py --speed     # toppra vs convex vs collocation
    .venv/bin/python scripts/bench_min_time.py --profile   # where the time goes
    .venv/bin/python scripts/bench_min_time.py --robust    # toppra's robustness problems
    .venv/bin/python scripts/bench_min_time.py --scaled [--scales 1e-3,1e-6]
    .venv/bin/python scripts/bench_min_time.py --jerk      # jerk limits, ruckig
    .venv/bin/python scripts/bench_min_time.py --drake     # Drake's TOPP-RA vs toppra
    .venv/bin/python scripts/bench_min_time.py --target     # toppra, panda, 200 points
    .venv/bin/python scripts/bench_min_time.py --sweep [--repeat 3] [--colloc-max 500]

Times are perf_counter_ns around prepare (setup) and solve, exactly as the harness times them
(bench/case.py), and beside them the process CPU time of the solve (process_time_ns; on a
shared machine it moves far less than the wall time); the suite's checks (evaluate) run once
per case, untimed.  In the speed tables the methods of one instance run round-robin,
``--repeat`` rounds, after one warm-up round, and the median (and the minimum) of each is
printed: compare within one run, as ratios.  "own" is the solver's own reported time
(Clarabel solve_time, which counts its setup; ECOS info.timing.runtime; Ipopt
t_wall_total); toppra and Drake report none.  What each side does outside its timed solve:
toppra evaluates its constraints on the grid in setup (its solver-wrapper constructor);
Drake builds its Toppra object and adds the limits (where it evaluates the constraints) in
setup, the plant once per robot and process; convex computes the shared coefficients (cached
on the instance: paid once), its normalised rows, the row pruning and the CSC arrays in
setup, and constructs and runs the solver in the timed solve (``build=setup``: constructed in
setup); collocation builds (and compiles, cached on disk) its NLP in the setup of its first
call per instance and grid size.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from bench.case import get_instance
from bench.registry import Ctx, get_family, resolve_method
from problems.min_time import instance as mt

FAM = get_family("min_time")


# ---------------------------------------------------------------- one case


class Case:
    """One instance × method × backend: prepared and solved on demand, timed like the
    harness, judged once by the family's evaluate."""

    def __init__(self, instance: str, method: str, backend: str | None = None, **over):
        self.instance, self.method = instance, method
        grid = over.pop("gridpoints", None)  # the method's discretisation (issue 24 §2)
        name = method.split("(")[0]
        if grid is not None and any(p.name == "gridpoints" for p in FAM.methods[name].params):
            method = (
                f"{method[:-1]},gridpoints={grid})"
                if "(" in method
                else (f"{method}(gridpoints={grid})")
            )
        base = dict(mt.INSTANCES.get(instance, {}), **over)
        self.params = FAM.resolve_params(base, instance)
        self.inst = get_instance(FAM, instance + repr(sorted(over.items())), self.params)
        self.m, self.mp, self.label = resolve_method(FAM, method)
        self.backend = backend or self.m.default_backend
        self.ctx = Ctx(
            FAM, instance, self.inst, self.params, self.m, self.mp, self.backend, "default"
        )
        self.setups, self.solves, self.cpu, self.out = [], [], [], None

    def run(self) -> None:
        t0 = time.perf_counter_ns()
        solve = self.m.prepare(self.ctx)
        t1 = time.perf_counter_ns()
        c1 = time.process_time_ns()
        self.out = solve()
        c2 = time.process_time_ns()
        t2 = time.perf_counter_ns()
        self.setups.append((t1 - t0) * 1e-9)
        self.solves.append((t2 - t1) * 1e-9)
        self.cpu.append((c2 - c1) * 1e-9)

    def result(self) -> dict:
        o = FAM.evaluate(self.ctx, self.out)
        met = o.metrics
        return {
            "instance": self.instance,
            "method": self.label,
            "backend": self.backend,
            "N": int(self.mp.get("gridpoints") or len(self.inst.grid)),
            "status": o.status,
            "success": o.success,
            "solved": bool(o.solved),
            "meets": bool(o.meets_task),
            "duration": met.get("duration_s", math.nan),
            "message": o.message,
            "setup_first_ms": 1e3 * self.setups[0],
            "setup_ms": 1e3 * statistics.median(self.setups),
            "solve_ms": 1e3 * statistics.median(self.solves),
            "solve_min_ms": 1e3 * min(self.solves),
            "cpu_ms": 1e3 * statistics.median(self.cpu),
            "own_ms": 1e3 * float(met.get("solver_time_s", math.nan)),
            "iterations": o.iterations,
            "metrics": met,
        }


def fmt(v, spec=".4g"):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return format(v, spec) if isinstance(v, (float, int)) and not isinstance(v, bool) else str(v)


def table(header: list[str], rows: list[list]) -> None:
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        print("| " + " | ".join(str(x) for x in r) + " |", flush=True)
    print()


# ---------------------------------------------------------------- speed (targets 1 and 2)

SPEED_METHODS = [
    ("toppra", "toppra:seidel"),
    ("drake_toppra", "drake"),
    ("convex", "direct:clarabel-socp"),
    ("convex(tuning=fast)", "direct:clarabel-socp"),
    ("convex(build=setup)", "direct:clarabel-socp"),
    ("convex(tuning=fast,build=setup)", "direct:clarabel-socp"),
    ("convex", "direct:ecos-socp"),
    ("convex", "casadi:ipopt"),
    ("collocation", "casadi:ipopt"),
    ("collocation(warm_start=path)", "casadi:ipopt"),
]


def speed_rows(
    instance: str, N: int, repeat: int, methods=SPEED_METHODS, colloc: bool = True
) -> list[dict]:
    cases = [
        Case(instance, m, be, gridpoints=N)
        for m, be in methods
        if colloc or not m.startswith("collocation")
    ]
    for c in cases:  # warm-up round: builds (and compiles) what is cached per instance
        c.run()
    for c in cases:
        c.setups, c.solves, c.cpu = c.setups[:1], [], []
    for _ in range(repeat):
        for c in cases:
            c.run()
    return [c.result() for c in cases]


def print_speed(res: list[dict], title: str) -> None:
    print(f"### {title}\n")
    ref = next(r for r in res if r["method"] == "toppra")
    rows = []
    for r in res:
        ratio = r["solve_ms"] / ref["solve_ms"] if ref["solve_ms"] else math.nan
        cratio = r["cpu_ms"] / ref["cpu_ms"] if ref["cpu_ms"] else math.nan
        dd = 100.0 * (r["duration"] / ref["duration"] - 1.0)
        rows.append(
            [
                r["method"],
                r["backend"],
                r["N"],
                r["status"],
                "yes" if r["solved"] else "no",
                fmt(r["duration"], ".6f"),
                fmt(dd, "+.5f"),
                fmt(r["setup_first_ms"], ".1f"),
                fmt(r["setup_ms"], ".1f"),
                fmt(r["solve_ms"], ".1f"),
                fmt(r["solve_min_ms"], ".1f"),
                fmt(r["own_ms"], ".1f"),
                fmt(ratio, ".2f"),
                fmt(r["cpu_ms"], ".1f"),
                fmt(cratio, ".2f"),
                fmt(r["iterations"], ".0f"),
            ]
        )
    table(
        [
            "method",
            "backend",
            "N",
            "status",
            "solved",
            "duration (s)",
            "Δ vs toppra (%)",
            "setup first (ms)",
            "setup (ms)",
            "solve median (ms)",
            "solve min (ms)",
            "own (ms)",
            "solve / toppra",
            "solve CPU (ms)",
            "CPU / toppra",
            "iter",
        ],
        rows,
    )


def speed(repeat: int) -> None:
    print("## Speed: toppra, convex (Clarabel, ECOS, Ipopt), collocation\n")
    for N in (200, 1000):
        print_speed(
            speed_rows("ur5_line", N, repeat),
            f"ur5_line (UR5 straight joint path, URDF velocity + torque limits), N = {N}",
        )
    for N in mt.GRID_SWEEP:
        colloc = N in (200, 1000)
        print_speed(
            speed_rows(
                "panda_spline", N, repeat if N <= 1000 else max(3, repeat // 2), colloc=colloc
            ),
            f"panda_spline at N = {N} (velocity + torque limits)",
        )


# ---------------------------------------------------------------- where the time goes


def profile(repeat: int) -> None:
    """Convex: the phases of setup and solve; collocation: Ipopt's own breakdown."""
    from problems.min_time import path_data as mc
    from problems.min_time import socp

    print("## Where the time goes\n")
    rows = []
    for name, N in (
        ("ur5_line", 200),
        ("ur5_line", 1000),
        ("panda_spline", 200),
        ("panda_spline", 1000),
    ):
        c = Case(name, "convex", "direct:clarabel-socp", gridpoints=N)
        inst, s = c.inst, np.linspace(0.0, 1.0, N)
        T = {
            k: []
            for k in (
                "coeffs",
                "rows",
                "prune",
                "assemble",
                "clarabel_call",
                "clarabel_own",
                "ecos_call",
                "ecos_own",
            )
        }
        for _ in range(repeat):
            inst.__dict__.pop("_coeff_cache", None)
            t0 = time.perf_counter_ns()
            co = mc.path_coefficients(inst, s)
            t1 = time.perf_counter_ns()
            rows_ = mc.second_order_rows(inst, co)
            B = mc.time_scale(rows_)
            t2 = time.perf_counter_ns()
            tp = socp.two_point_rows(rows_, s, B)
            t3 = time.perf_counter_ns()
            data = socp.assemble(tp, s, B)
            t4 = time.perf_counter_ns()
            r = socp.solve_clarabel(data, {})
            t5 = time.perf_counter_ns()
            e = socp.solve_ecos(data, {})
            t6 = time.perf_counter_ns()
            for k, v in (
                ("coeffs", t1 - t0),
                ("rows", t2 - t1),
                ("prune", t3 - t2),
                ("assemble", t4 - t3),
                ("clarabel_call", t5 - t4),
                ("ecos_call", t6 - t5),
            ):
                T[k].append(v * 1e-6)
            T["clarabel_own"].append(r.solver_time_s * 1e3)
            T["ecos_own"].append(e.solver_time_s * 1e3)
        full = socp.two_point_rows(rows_, s, B, prune=False)
        med = {k: statistics.median(v) for k, v in T.items()}
        rows.append(
            [name, N, f"{full.count + full.vel.size} → {tp.count + tp.vel.size}", data.n_cone]
            + [fmt(med[k], ".2f") for k in T]
        )
    print(
        "### convex: setup phases (coefficients, normalised rows, pruning, CSC) and the "
        "solver call (construction + solve) vs the solver's own time, ms (medians)\n"
    )
    table(
        [
            "instance",
            "N",
            "linear rows (all → kept)",
            "cones",
            "coeffs",
            "rows",
            "prune",
            "assemble",
            "clarabel call",
            "clarabel own",
            "ecos call",
            "ecos own",
        ],
        rows,
    )
    rows = []
    for name, N in (
        ("ur5_line", 1000),
        ("panda_spline", 200),
        ("panda_spline", 1000),
        ("panda_line_jerk", 1000),
    ):
        for m in ("collocation", "collocation(warm_start=path)", "collocation(codegen=false)"):
            c = Case(name, m, gridpoints=N)
            c.run()
            c.run()
            res = c.result()
            st = c.out.timings or {}
            fun = sum(v for k, v in st.items() if k.startswith("nlp_"))
            rows.append(
                [
                    name,
                    N,
                    m,
                    res["status"],
                    fmt(res["iterations"], ".0f"),
                    fmt(res["setup_first_ms"], ".0f"),
                    fmt(res["solve_ms"], ".0f"),
                    fmt(st.get("total", math.nan) * 1e3, ".0f"),
                    fmt(st.get("nlp_hess_l", math.nan) * 1e3, ".0f"),
                    fmt(st.get("nlp_jac_g", math.nan) * 1e3, ".0f"),
                    fmt(
                        (st.get("nlp_g", 0) + st.get("nlp_f", 0) + st.get("nlp_grad_f", 0)) * 1e3,
                        ".0f",
                    ),
                    fmt((st.get("total", math.nan) - fun) * 1e3, ".0f"),
                ]
            )
    print(
        "### collocation: first setup (NLP build, C generation and compilation unless "
        "cached) and Ipopt's own breakdown of one solve, ms\n"
    )
    table(
        [
            "instance",
            "N",
            "method",
            "status",
            "iter",
            "setup first",
            "solve",
            "ipopt total",
            "hess_l",
            "jac_g",
            "f, g, grad_f",
            "ipopt internal (linear algebra)",
        ],
        rows,
    )


# ---------------------------------------------------------------- correctness tables

ALL_METHODS = [
    ("toppra", None),
    ("toppra(normalise=false)", None),
    ("drake_toppra", None),
    ("convex", "direct:clarabel-socp"),
    ("convex", "direct:ecos-socp"),
    ("convex", "casadi:ipopt"),
    ("collocation", None),
    ("ruckig", None),
    ("poly345", None),
    ("cycloidal", None),
]
TIME_OPTIMAL = ("toppra", "drake_toppra", "convex", "collocation", "ruckig")


def judge(rows: list[dict], ref: float) -> tuple[int, int, int]:
    """(answers that pass the suite's checks but lie beyond 0.5 % of ref — time-optimal
    methods only, the baselines are not meant to be optimal —, 'infeasible' claims without
    the failed-claim label, answers that pass the checks)."""
    feas = [r for r in rows if r["status"] == "ok" and not _check_failed(r)]
    far = sum(
        1
        for r in feas
        if r["method"].startswith(TIME_OPTIMAL)
        and math.isfinite(ref)
        and abs(r["duration"] / ref - 1) > 5e-3
    )
    bad = sum(1 for r in rows if r["status"] == "infeasible")
    return far, bad, len(feas)


def _check_failed(r: dict) -> bool:
    """Did the suite's re-sampled checks fail (a limit excess, off the path, bad duration)?"""
    m = r["message"] or ""
    return any(k in m for k in ("_violation", "path_deviation", "endpoint_error", "duration "))


def _verdict(r: dict) -> str:
    if r["status"] != "ok":
        return r["status"]
    return ("solved" if r["solved"] else "✗solved") + (" task" if r["meets"] else "")


def robust() -> None:
    from problems.min_time.evaluate import best_verified

    print("## toppra's robustness problems (problem_suite_1.yaml) on planar3r, 1001 grid points\n")
    rows, far_t, bad_t = [], 0, 0
    for name in mt.ROBUSTNESS_INSTANCES:
        res = []
        for m, be in ALL_METHODS:
            c = Case(name, m, be)
            c.run()
            res.append(c.result())
        inst = Case(name, "poly345").inst
        ref, _ = best_verified(inst)
        for r in res:
            rows.append(
                [
                    name,
                    r["method"],
                    r["backend"],
                    _verdict(r),
                    fmt(r["duration"], ".7g"),
                    fmt(inst.known_optimum, ".7g"),
                    fmt(100 * (r["duration"] / ref - 1), "+.4f"),
                    fmt(r["solve_ms"], ".1f"),
                    r["message"][:90],
                ]
            )
        far, bad, _ = judge(res, ref)
        far_t, bad_t = far_t + far, bad_t + bad
    table(
        [
            "problem",
            "method",
            "backend",
            "verdict",
            "duration (s)",
            "known optimum (s)",
            "gap (%)",
            "solve (ms)",
            "message",
        ],
        rows,
    )
    print(
        f"answers of time-optimal methods that pass the suite's checks but lie beyond 0.5 % "
        f"of the optimum: {far_t}; 'infeasible' without the failed-claim label: {bad_t}\n"
    )


def scaled(scales: list[float]) -> None:
    from problems.min_time.evaluate import best_verified

    print(
        "## Every built-in instance scaled (path displacement and kinematic limits × "
        "scale; torque limits dropped: they do not scale)\n"
    )
    names = [i for i in mt.INSTANCES if "infeasible" not in i and i not in mt.JERK_INSTANCES]
    rows, far_t, bad_t, spread_t = [], 0, 0, 0.0
    far_rows = []
    for name in names:
        over = {"torque_scale": 0.0}
        per_method: dict[tuple, list] = {}
        ref = math.nan
        for sc in [1.0] + scales:
            res = []
            for m, be in ALL_METHODS:
                c = Case(name, m, be, scale=sc, **over)
                c.run()
                r = c.result()
                res.append(r)
                per_method.setdefault((m, be), []).append(r)
            if sc == 1.0:
                ref, _ = best_verified(c.inst)
            far, bad, _ = judge(res, ref)
            far_t, bad_t = far_t + far, bad_t + bad
            far_rows += [
                (name, sc, r["method"], r["backend"], 100 * (r["duration"] / ref - 1))
                for r in res
                if r["status"] == "ok"
                and not _check_failed(r)
                and r["method"].startswith(TIME_OPTIMAL)
                and abs(r["duration"] / ref - 1) > 5e-3
            ]
        for (m, be), rr in per_method.items():
            d = [r["duration"] for r in rr if r["status"] == "ok" and not _check_failed(r)]
            spread = (max(d) / min(d) - 1) if len(d) > 1 else math.nan
            if len(d) == len(rr) and math.isfinite(spread):
                spread_t = max(spread_t, spread)
            rows.append(
                [
                    name + " (kinematic)",
                    m,
                    be or "",
                    " / ".join(_verdict(r) for r in rr),
                    " / ".join(fmt(r["duration"], ".6g") for r in rr),
                    fmt(ref, ".6g"),
                    " / ".join(fmt(100 * (r["duration"] / ref - 1), "+.3f") for r in rr),
                    fmt(spread, ".1e"),
                ]
            )
    table(
        [
            "instance",
            "method",
            "backend",
            "verdict at 1 / " + " / ".join(map(str, scales)),
            "duration (s)",
            "best verified (s)",
            "gap (%)",
            "max/min − 1 over scales",
        ],
        rows,
    )
    print(
        f"answers of time-optimal methods that pass the checks but lie beyond 0.5 % of the "
        f"best verified duration (closed form, else the verified high-resolution toppra): "
        f"{far_t}; 'infeasible' without the failed-claim label: {bad_t}; largest spread of a "
        f"method's durations over the scales (rows feasible at every scale): {spread_t:.1e}\n"
    )
    if far_rows:
        print(
            "beyond 0.5 %: "
            + "; ".join(f"{n} ×{sc:g} {m} {b or ''} {g:+.3f} %" for n, sc, m, b, g in far_rows)
            + "\n"
        )


def jerk() -> None:
    from problems.min_time.reference import ruckig_line

    print(
        "## Jerk limits (re-sampled every 1 ms, T/1000 below 1 s; jerk = forward differences "
        "of the re-sampled q̈)\n"
    )
    rows = []
    for name in mt.JERK_INSTANCES:
        inst = Case(name, "poly345").inst
        ref = math.nan
        if inst.straight:
            dq = inst.waypoints[-1] - inst.waypoints[0]
            raw, dev = ruckig_line(dq, inst.qd_max, inst.qdd_max, inst.qddd_max, False)
            rows.append(
                [name, "ruckig, raw per-joint limits (not the path problem)", "", "", "",
                 fmt(raw, ".7f"), fmt(100 * (raw / inst.known_optimum - 1), "+.4f"),
                 "", "", "", fmt(dev, ".1e"), ""]
            )  # fmt: skip
        for m, be in (
            ("ruckig", None),
            ("collocation", None),
            ("collocation(warm_start=path)", None),
            ("poly345", None),
            ("cycloidal", None),
            ("toppra", None),
            ("drake_toppra", None),
            ("convex", "direct:clarabel-socp"),
        ):
            c = Case(name, m, be)
            c.run()
            r = c.result()
            met = r["metrics"]
            if m == "ruckig" and r["status"] == "ok":
                ref = r["duration"]
            rows.append(
                [
                    name,
                    r["method"],
                    r["status"],
                    _verdict(r),
                    fmt(inst.known_optimum, ".7f"),
                    fmt(r["duration"], ".7f"),
                    fmt(100 * (r["duration"] / ref - 1), "+.4f"),
                    fmt(met.get("jerk_violation"), ".1e"),
                    fmt(met.get("acc_violation"), ".1e"),
                    fmt(met.get("vel_violation"), ".1e"),
                    fmt(met.get("path_deviation"), ".1e"),
                    fmt(r["solve_ms"], ".0f") + " " + r["message"][:60],
                ]
            )
    table(
        [
            "instance",
            "method",
            "status",
            "verdict",
            "closed form (s)",
            "duration (s)",
            "vs ruckig (%)",
            "jerk viol.",
            "acc viol.",
            "vel viol.",
            "path dev. (rad)",
            "solve (ms) / message",
        ],
        rows,
    )


def drake(repeat: int) -> None:
    """Drake's TOPP-RA and toppra on every built-in instance both can run (round-robin)."""
    print("## Drake's TOPP-RA vs toppra on every built-in instance\n")
    rows, worst, n_both = [], 0.0, 0
    for name in mt.INSTANCES:
        cases = [
            Case(name, "toppra"),
            Case(name, "drake_toppra"),
            Case(name, "drake_toppra(discretisation=collocation)"),
        ]
        for c in cases:
            c.run()
        for c in cases:
            c.setups, c.solves, c.cpu = c.setups[:1], [], []
        for _ in range(repeat):
            for c in cases:
                c.run()
        t, d, dc = (c.result() for c in cases)
        both = t["status"] == "ok" and d["status"] == "ok"
        rel = 100 * (d["duration"] / t["duration"] - 1) if both else math.nan
        if both:
            n_both += 1
            worst = max(worst, abs(rel))
        relc = 100 * (dc["duration"] / t["duration"] - 1) if dc["status"] == "ok" else math.nan
        rows.append(
            [
                name,
                t["N"],
                _verdict(t),
                _verdict(d),
                fmt(t["duration"], ".7f"),
                fmt(d["duration"], ".7f"),
                fmt(rel, "+.5f"),
                fmt(t["setup_ms"], ".1f"),
                fmt(d["setup_first_ms"], ".1f"),
                fmt(d["setup_ms"], ".1f"),
                fmt(t["solve_ms"], ".1f"),
                fmt(d["solve_ms"], ".1f"),
                fmt(d["solve_ms"] / t["solve_ms"], ".2f") if both else "—",
                fmt(d["metrics"].get("torque_violation"), ".1e"),
                fmt(relc, "+.4f") + " " + _verdict(dc),
                (d["message"] or t["message"])[:70],
            ]
        )
    table(
        [
            "instance",
            "N",
            "toppra",
            "drake",
            "toppra T (s)",
            "drake T (s)",
            "drake vs toppra (%)",
            "toppra setup (ms)",
            "drake setup first (ms)",
            "drake setup (ms)",
            "toppra solve (ms)",
            "drake solve (ms)",
            "drake / toppra",
            "drake torque viol.",
            "drake collocation vs toppra (%)",
            "message",
        ],
        rows,
    )
    print(
        f"instances both ran: {n_both}; largest |Drake − toppra| / toppra: {worst:.4f} % "
        f"(target 0.1 %)\n"
    )


# ---------------------------------------------------------------- issue 7's tables


def target(repeat: int) -> None:
    c = Case("panda_spline", "toppra", "toppra:seidel", gridpoints=200)
    for _ in range(repeat):
        c.run()
    r = c.result()
    print("## toppra target: panda (7-DoF), velocity + torque limits, 200 grid points\n")
    print(
        f"repeats {repeat}: solve median {r['solve_ms']:.2f} ms (min {r['solve_min_ms']:.2f}); "
        f"setup median {r['setup_ms']:.2f} ms; duration {r['duration']:.6f} s, status "
        f"{r['status']}, success {r['success']}"
    )


def fit_convergence(N, T):
    """T(N) = T∞ + C N^(−p) by least squares (scipy curve_fit)."""
    from scipy.optimize import curve_fit

    N, T = np.asarray(N, float), np.asarray(T, float)
    f = lambda n, Tinf, C, p: Tinf + C * n ** (-p)
    try:
        (Tinf, C, p), _ = curve_fit(f, N, T, p0=(T[-1], (T[0] - T[-1]) * N[0], 1.0), maxfev=20000)
    except Exception:
        return math.nan, math.nan, math.nan
    return Tinf, C, p


def sweep(repeat: int, colloc_max: int) -> None:
    cases = [
        ("toppra", "toppra:seidel"),
        ("convex", "casadi:ipopt"),
        ("convex", "direct:clarabel-socp"),
        ("convex", "direct:ecos-socp"),
        ("collocation", "casadi:ipopt"),
        ("poly345", "numpy"),
        ("cycloidal", "numpy"),
    ]
    rows = []
    print("## grid sweep: panda_spline at N grid points (velocity + torque limits)\n")
    out = []
    for method, be in cases:
        for n in mt.GRID_SWEEP:
            if method == "collocation" and n > colloc_max:
                continue
            c = Case("panda_spline", method, be, gridpoints=n)
            for _ in range(1 if method == "collocation" and n > 200 else repeat):
                c.run()
            r = c.result()
            rows.append(r)
            out.append(
                [
                    method,
                    be,
                    n,
                    r["status"],
                    r["success"],
                    fmt(r["duration"], ".6f"),
                    fmt(r["metrics"].get("gap_vs_best_pct"), "+.4f"),
                    fmt(r["setup_ms"], ".1f"),
                    fmt(r["solve_ms"], ".1f"),
                ]
            )
    table(
        [
            "method",
            "backend",
            "N",
            "status",
            "success",
            "duration (s)",
            "gap vs ref (%)",
            "setup (ms)",
            "solve (ms)",
        ],
        out,
    )
    print("## convergence T(N) = T∞ + C N^(−p) (least squares over the sweep)\n")
    fits = []
    for method, be in cases:
        rr = [
            r for r in rows if r["method"] == method and r["backend"] == be and r["status"] == "ok"
        ]
        if len(rr) < 3:
            continue
        N = [r["N"] for r in rr]
        T = [r["duration"] for r in rr]
        Tinf, C, p = (
            fit_convergence(N, T)
            if method not in ("poly345", "cycloidal")
            else (T[-1], 0.0, math.nan)
        )
        k = np.polyfit(np.log(N), np.log([r["solve_ms"] for r in rr]), 1)[0]
        fits.append([method, be, fmt(Tinf, ".6f"), fmt(C, ".3g"), fmt(p, ".2f"), f"{k:.2f}"])
    table(["method", "backend", "T∞ (s)", "C", "p", "solve-time growth exponent"], fits)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for flag in (
        "issue15", "speed", "profile", "robust", "scaled", "jerk", "drake", "target", "sweep"
    ):  # fmt: skip
        ap.add_argument(f"--{flag}", action="store_true")
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--colloc-max", type=int, default=500)
    ap.add_argument("--scales", default="1e-3,1e-6")
    a = ap.parse_args()
    scales = [float(x) for x in a.scales.split(",") if x]
    if a.issue15:
        a.speed = a.profile = a.robust = a.scaled = a.jerk = a.drake = True
    if not any((a.speed, a.profile, a.robust, a.scaled, a.jerk, a.drake, a.target, a.sweep)):
        a.target = a.sweep = True
    t0 = time.perf_counter()
    if a.speed:
        speed(a.repeat or 7)
    if a.profile:
        profile(a.repeat or 5)
    if a.robust:
        robust()
    if a.jerk:
        jerk()
    if a.drake:
        drake(a.repeat or 7)
    if a.scaled:
        scaled(scales)
    if a.target:
        target(a.repeat or 50)
        print()
    if a.sweep:
        sweep(a.repeat or 3, a.colloc_max)
    print(f"(wall time of this run: {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
