"""Family ``redundancy``: a redundant arm (task dimension r < n) tracks an end-effector path and
spends its spare freedom on manipulability w = sqrt(det(J Jᵀ)) (seed 2.4, eqs 2.64–2.76).

Methods: ``pinv`` (minimum norm, 2.71, with closed-loop error feedback), ``gradient_projection``
(2.75 with the analytic ∇w), ``qp`` (one QP per step with joint velocity bounds and position
limits as velocity dampers, warm-started; slack variant for infeasible steps), ``nlp_path`` (one
casadi NLP over a subsampled path, the non-greedy reference) and the peer ``pink``.

Every step-wise method integrates q_{k+1} = q_k + Δt q̇_k on the path's own time grid; the suite
re-measures tracking error, manipulability and both limits from the returned q trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from time import perf_counter_ns
from typing import Any

import numpy as np

from bench.registry import Family, Method, Outcome, Param
from bench.settings import SETTINGS_TOL
from problems import paths
from problems.redundancy_kin import (
    DamperBounds,
    Kin,
    ManipGrad,
    gradient_projection_velocity,
    manipulability,
    task_error,
    task_rows,
)

SLACK_BOUND = 1e6  # finite stand-in for an unbounded slack (some QP solvers want finite bounds)

# ============================================================================ instance


PARAMS = (
    Param("robot", "str", "panda", "robot model (problems.robots); must be redundant for the task"),
    Param(
        "task",
        "str",
        "position",
        "tracked task: position (r = 3, planar: x, y) or pose (r = 6, planar: x, y, φ)",
        choices=("position", "pose"),
    ),
    Param(
        "path",
        "str",
        "line",
        "end-effector path shape, starting at fk(q0)",
        choices=("line", "circle"),
    ),
    Param("displacement", "list[float]", [0.3, 0.0, 0.0], "line: end point minus start point (m)"),
    Param("radius", "float", 0.15, "circle: radius (m)", min=1e-4),
    Param("normal", "list[float]", [0.0, 0.0, 1.0], "circle: plane normal"),
    Param("turns", "float", 1.0, "circle: number of turns", min=0.01),
    Param("duration", "float", 5.0, "path duration (s)", min=0.01),
    Param("dt", "float", 0.005, "control period (s)", min=1e-4, max=0.1),
    Param("law", "str", "345", "timing law along the path (seed 5.2)", choices=("345", "constant")),
    Param("q0", "list[float]", None, "start configuration (default: the robot's q_nominal)"),
    Param("K", "float", 10.0, "closed-loop error gain (1/s), v = ẋd + K e", min=0.0),
    Param("k_w", "float", 1.0, "manipulability gain of gradient_projection and qp", min=0.0),
    Param(
        "qd_scale",
        "float",
        1.0,
        "fraction of the robot's joint velocity limits to enforce",
        min=1e-3,
        max=1.0,
    ),
    Param("tol_pos", "float", 1e-3, "success: max position tracking error (m)", min=0.0),
    Param("tol_rot", "float", 1e-3, "success: max orientation tracking error (rad)", min=0.0),
)


def validate(p: dict) -> None:
    from problems.robots import list_robots, load_robot

    if p["robot"] not in list_robots():
        raise ValueError(f"unknown robot '{p['robot']}'; accepted: {', '.join(list_robots())}")
    r = load_robot(p["robot"])
    rows = task_rows(p["task"], r.planar)
    if len(rows) >= r.n:
        raise ValueError(
            f"task '{p['task']}' (r = {len(rows)}) leaves robot {p['robot']} "
            f"(n = {r.n}) no redundancy; choose a smaller task or another robot"
        )
    if any(t != "R" for t in r.joint_types):
        raise ValueError(
            f"robot {p['robot']} has non-revolute joints; the analytic ∇w here "
            "assumes revolute joints"
        )
    if p["q0"] is not None and (len(p["q0"]) != r.n or not r.within_limits(p["q0"])):
        raise ValueError(f"q0 must have {r.n} values within the joint limits of {p['robot']}")
    if len(p["displacement"]) != 3 or len(p["normal"]) != 3:
        raise ValueError("displacement and normal must have 3 values each")
    if p["path"] == "circle" and np.linalg.norm(p["normal"]) == 0.0:
        raise ValueError("normal must be a non-zero vector")
    if p["K"] * p["dt"] >= 1.0:
        raise ValueError(f"K·dt = {p['K'] * p['dt']:g} must be < 1 for a stable error loop")
    if round(p["duration"] / p["dt"]) < 2:
        raise ValueError("duration/dt must give at least 2 steps")


@dataclass
class Instance:
    params: dict
    robot: Any
    rows: tuple[int, ...]
    path: paths.SampledPath
    q0: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    v_des: np.ndarray  # (T, r) desired task velocity (feed-forward)
    pinv_ref: dict = field(default_factory=dict)  # the pinv run: q and w_mean (the baseline)

    @property
    def dt(self) -> float:
        return float(self.params["dt"])

    @property
    def orient(self) -> bool:
        return any(r >= 3 for r in self.rows)


def build(p: dict) -> Instance:
    from problems.robots import load_robot

    r = load_robot(p["robot"])
    rows = task_rows(p["task"], r.planar)
    q0 = r.q_nominal.copy() if p["q0"] is None else np.asarray(p["q0"], float)
    T0 = r.fk(q0)
    p0, R0 = T0[:3, 3], T0[:3, :3]
    if p["path"] == "line":
        sp = paths.line(
            p0, p0 + np.asarray(p["displacement"]), p["duration"], p["dt"], R0=R0, law=p["law"]
        )
    else:
        sp = paths.circle(
            np.zeros(3),
            p["radius"],
            p["normal"],
            p["duration"],
            p["dt"],
            turns=p["turns"],
            R0=R0,
            law=p["law"],
        )
        sp.p += p0 - sp.p[0]
    v6 = np.hstack((sp.v, sp.w))
    inst = Instance(
        p,
        r,
        rows,
        sp,
        q0,
        r.q_min.copy(),
        r.q_max.copy(),
        r.qd_max * p["qd_scale"],
        v_des=np.ascontiguousarray(v6[:, list(rows)]),
    )
    out = run_steps(inst, "pinv")
    inst.pinv_ref = {"q": out.q, "w_mean": float(np.mean(_measure_w(inst, out.q)))}
    return inst


# ============================================================================ methods


@dataclass
class RunOutput:
    """What every method's ``solve`` returns: the joint trajectory on its time grid."""

    t: np.ndarray
    q: np.ndarray  # (T, n) states
    step_ns: np.ndarray | None = None  # (T-1,) per control step
    qp_solver_s: float = math.nan
    qp_call_s: float = math.nan
    iterations: float | None = None
    slack_steps: int = 0
    failed_at: int | None = None
    fail_msg: str = ""
    solver_status: str = ""
    objective: float | None = None
    note: str = ""


def run_steps(inst: Instance, law: str, k_w: float | None = None, qp_step=None) -> RunOutput:
    """The step-wise control loop shared by pinv, gradient_projection and qp."""
    sp, rows, dt = inst.path, inst.rows, inst.dt
    n, T = inst.robot.n, sp.steps
    kin = Kin(inst.robot.model)
    K = float(inst.params["K"])
    kw = float(inst.params["k_w"] if k_w is None else k_w)
    mg = ManipGrad(n, rows) if law != "pinv" else None
    sl = slice(0, len(rows)) if rows == tuple(range(len(rows))) else list(rows)
    pos_rows = [i for i in rows if i < 3]
    orient = inst.orient
    xd = np.ascontiguousarray(sp.p[:, pos_rows])
    vd = inst.v_des
    Rd = sp.R
    Q = np.empty((T, n))
    ns = np.empty(T - 1, dtype=np.int64)
    q = inst.q0.copy()
    Q[0] = q
    if law == "qp":
        qp_step.reset()
    clock = perf_counter_ns
    for k in range(T - 1):
        t0 = clock()
        M, J = kin(q)
        Jr = J[sl]
        if orient:
            e = task_error(M, sp.p[k], Rd[k], rows)
        else:
            e = xd[k] - M.translation[pos_rows]
        v = vd[k] + K * e
        if law == "pinv":
            qd = Jr.T @ np.linalg.solve(Jr @ Jr.T, v)  # 2.71
        elif law == "gradient_projection":
            _, g = mg(J)
            qd = gradient_projection_velocity(Jr, v, kw * g)  # 2.75
        else:
            _, g = mg(J)
            qd = qp_step(q, Jr, v, g)
            if qd is None:
                ns[k] = clock() - t0
                return qp_step.output(sp.t[: k + 1], Q[: k + 1], ns[:k], failed_at=k)
        q = q + dt * qd
        ns[k] = clock() - t0
        Q[k + 1] = q
    if law == "qp":
        return qp_step.output(sp.t, Q, ns)
    return RunOutput(sp.t, Q, ns)


class QPStep:
    """One QP per step (lean: buffers preallocated, one backend object, warm start):

        min ½‖q̇‖² − k_w ∇wᵀq̇  s.t.  J q̇ = v,  max(−q̇max, damper⁻) ≤ q̇ ≤ min(q̇max, damper⁺)

    and, when that is infeasible (or always, with ``slack="always"``), the slack variant
    x = [q̇; δ], cost ½‖q̇‖² + ½ λ‖δ‖² − k_w ∇wᵀq̇, J q̇ + δ = v."""

    def __init__(self, inst: Instance, backend: str, settings: str, time_limit, mp: dict):
        from bench.backends import make_qp
        from bench.backends.qp import QP

        self.QP = QP
        self.solver = make_qp(backend, settings, time_limit)
        n, r = inst.robot.n, len(inst.rows)
        self.n, self.r = n, r
        self.kw = float(inst.params["k_w"])
        self.q_min, self.q_max, self.qd_max = inst.q_min, inst.q_max, inst.qd_max
        self.bounds = DamperBounds(
            inst.q_min, inst.q_max, inst.qd_max, mp["eta"], mp["rho_i"], mp["rho_s"]
        )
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

    def __call__(self, q, Jr, v, g):
        lb, ub = self.bounds(q)
        c = -self.kw * g
        if self.mode != "always":
            qp = self.QP(self.P, c, A=Jr, b=v, lb=lb, ub=ub)
            res = self.solver.solve(qp, initvals=self.x_prev, residuals=False)
            self._account(res)
            if not res.found and self.x_prev is not None and res.status.startswith("exception"):
                # the backend rejects our warm start (direct:proxqp does, and warm-starts
                # itself from its previous result): solve cold and stop passing one
                self.warm = False
                res = self.solver.solve(qp, initvals=None, residuals=False)
                self._account(res)
            if res.found:
                self.x_prev = res.x if self.warm else None
                return res.x
            if self.mode == "never":
                return None
        n = self.n
        self.As[:, :n] = Jr
        self.qs[:n] = c
        self.lbs[:n] = lb
        self.ubs[:n] = ub
        qp = self.QP(self.Ps, self.qs, A=self.As, b=v, lb=self.lbs, ub=self.ubs)
        res = self.solver.solve(qp, initvals=self.xs_prev, residuals=False)
        self._account(res)
        if not res.found and self.xs_prev is not None and res.status.startswith("exception"):
            self.warm = False
            res = self.solver.solve(qp, initvals=None, residuals=False)
            self._account(res)
        if not res.found:
            return None
        self.slack_steps += 1
        self.xs_prev = res.x if self.warm else None
        return res.x[:n]

    def _account(self, res) -> None:
        self.t_solver += res.solve_time_s
        self.t_call += res.call_time_s
        self.iters += res.iterations or 0
        self.last_status = res.status

    def output(self, t, Q, ns, failed_at=None) -> RunOutput:
        return RunOutput(
            t,
            Q.copy(),
            ns.copy(),
            self.t_solver,
            self.t_call,
            self.iters,
            self.slack_steps,
            failed_at,
            f"QP failed at step {failed_at} ({self.last_status})" if failed_at is not None else "",
            self.last_status,
        )


QP_PARAMS = (
    Param(
        "slack",
        "str",
        "auto",
        "auto: slack QP only when the hard QP fails; always; never",
        choices=("auto", "always", "never"),
    ),
    Param("slack_weight", "float", 1e4, "λ, weight of ½‖δ‖² in the slack variant", min=1e-6),
    Param("eta", "float", 1.0, "velocity-damper gain η (rad/s)", min=1e-6),
    Param("rho_i", "float", 0.9, "damper influence distance ρi (rad)", min=1e-6),
    Param("rho_s", "float", 0.05, "damper stopping distance ρs (rad)", min=0.0),
)


def _prep_pinv(ctx):
    inst = ctx.instance
    return lambda: run_steps(inst, "pinv")


def _prep_gp(ctx):
    inst = ctx.instance
    return lambda: run_steps(inst, "gradient_projection")


def _prep_qp(ctx):
    mp = ctx.method_params
    if not mp["rho_s"] < mp["rho_i"]:
        raise ValueError("qp: rho_s must be smaller than rho_i")
    inst = ctx.instance
    step = QPStep(inst, ctx.backend, ctx.settings, ctx.time_limit, mp)
    return lambda: run_steps(inst, "qp", qp_step=step)


def _prep_nlp(ctx):
    from problems.redundancy_nlp import prepare_nlp

    return prepare_nlp(ctx)


def _prep_pink(ctx):
    from problems.redundancy_pink import prepare_pink

    return prepare_pink(ctx)


NLP_PARAMS = (
    Param(
        "knots",
        "int",
        60,
        "path knots of the NLP (subsampled from the control grid)",
        min=3,
        max=100,
    ),
    Param(
        "objective",
        "str",
        "sum_w",
        "maximise Σ w(q_k) or Σ log w(q_k)",
        choices=("sum_w", "sum_log_w"),
    ),
)
PINK_PARAMS = (
    Param(
        "secondary",
        "str",
        "manipulability",
        "pink's second task: its ManipulabilityTask or a PostureTask towards q0",
        choices=("manipulability", "posture"),
    ),
    Param(
        "cost", "float", 1e-3, "weight of the secondary task (the frame task has cost 1)", min=0.0
    ),
    Param("rate", "float", 0.1, "ManipulabilityTask manipulability_rate", min=0.0),
)

METHODS = {
    "pinv": Method(
        "pinv",
        _prep_pinv,
        ("numpy",),
        "numpy",
        "minimum-norm q̇ = J⁺(ẋd + K e) (seed 2.71), no limits",
    ),
    "gradient_projection": Method(
        "gradient_projection",
        _prep_gp,
        ("numpy",),
        "numpy",
        "q̇ = J⁺v + k_w (1 − J⁺J) ∇w (seed 2.75 for the criterion −w), analytic ∇w, no limits",
    ),
    "qp": Method(
        "qp",
        _prep_qp,
        ("qp",),
        "direct:daqp",
        "per-step QP: min ½‖q̇‖² − k_w∇wᵀq̇, J q̇ = v, velocity bounds + position "
        "dampers (Haviland & Corke 2020), slack variant, warm start",
        params=QP_PARAMS,
    ),
    "nlp_path": Method(
        "nlp_path",
        _prep_nlp,
        ("casadi:ipopt", "casadi:sqpmethod"),
        "casadi:ipopt",
        "one NLP over ≤ 100 knots of the path: max Σ w (or Σ log w) s.t. "
        "fk(q_k) = x_d(t_k), position limits, |q_{k+1} − q_k| ≤ q̇max Δt",
        params=NLP_PARAMS,
    ),
    "pink": Method(
        "pink",
        _prep_pink,
        ("qpsolvers:daqp", "qpsolvers:quadprog", "qpsolvers:proxqp", "qpsolvers:osqp"),
        "qpsolvers:daqp",
        "pink.solve_ik: FrameTask + ManipulabilityTask (or PostureTask), "
        "ConfigurationLimit + VelocityLimit",
        params=PINK_PARAMS,
        peer=True,
        requires=("pink",),
    ),
}

# ============================================================================ evaluation

METRICS = (
    "steps",
    "track_err_max",
    "track_err_rms",
    "w_min",
    "w_mean",
    "w_gain_vs_pinv_pct",
    "qd_max_ratio",
    "pos_limit_violation",
    "vel_limit_violation",
    "step_time_median_s",
    "step_time_p95_s",
    "step_time_max_s",
    "qp_solver_time_s",
    "qp_call_time_s",
)


def _measure_w(inst: Instance, Q: np.ndarray) -> np.ndarray:
    r = inst.robot
    return np.array([r.manipulability(q, inst.rows) for q in Q])


def measure(inst: Instance, out: RunOutput) -> dict[str, np.ndarray]:
    """Independent re-measurement from the q trajectory (robot engine, not the solver's)."""
    r = inst.robot
    Q, t = out.q, out.t
    idx = np.searchsorted(inst.path.t, t - 1e-12)  # time -> path sample (knots or steps)
    e_pos = np.empty(len(Q))
    e_rot = np.zeros(len(Q))
    w = np.empty(len(Q))
    pos_rows = [i for i in inst.rows if i < 3]
    X = np.empty((len(Q), 3))
    for k, q in enumerate(Q):
        Tk, J = r.fk_jacobian(q)
        X[k] = Tk[:3, 3]
        j = idx[k]
        e_pos[k] = np.linalg.norm((inst.path.p[j] - Tk[:3, 3])[pos_rows])
        if inst.orient:
            eo = paths.orientation_error(inst.path.R[j], Tk[:3, :3])
            e_rot[k] = np.linalg.norm(eo) if len(inst.rows) == 6 else abs(eo[2])
        w[k] = manipulability(J, inst.rows)
    dts = np.diff(t)
    qd = np.diff(Q, axis=0) / dts[:, None] if len(Q) > 1 else np.zeros((0, r.n))
    pos_v = np.maximum(np.maximum(Q - inst.q_max, inst.q_min - Q), 0.0).max(initial=0.0)
    vel_v = np.maximum(np.abs(qd) - inst.qd_max, 0.0).max(initial=0.0)
    return {
        "e_pos": e_pos,
        "e_rot": e_rot,
        "w": w,
        "qd": qd,
        "x": X,
        "pos_viol": float(pos_v),
        "vel_viol": float(vel_v),
    }


def evaluate(ctx, out: RunOutput) -> Outcome:
    inst: Instance = ctx.instance
    p = inst.params
    m = measure(inst, out)
    tol_lim = SETTINGS_TOL.get(ctx.settings, 1e-6)
    ns = out.step_ns
    st = (np.asarray(ns, float) * 1e-9) if ns is not None and len(ns) else None
    qd_ratio = np.abs(m["qd"]) / inst.qd_max
    metrics = {
        "steps": len(out.q) - 1,
        "track_err_max": float(m["e_pos"].max()),
        "track_err_rms": float(np.sqrt(np.mean(m["e_pos"] ** 2))),
        "w_min": float(m["w"].min()),
        "w_mean": float(m["w"].mean()),
        "w_gain_vs_pinv_pct": 100.0 * (float(m["w"].mean()) / inst.pinv_ref["w_mean"] - 1.0),
        "qd_max_ratio": float(qd_ratio.max(initial=0.0)),
        "pos_limit_violation": m["pos_viol"],
        "vel_limit_violation": m["vel_viol"],
        "step_time_median_s": float(np.median(st)) if st is not None else math.nan,
        "step_time_p95_s": float(np.percentile(st, 95)) if st is not None else math.nan,
        "step_time_max_s": float(st.max()) if st is not None else math.nan,
        "qp_solver_time_s": out.qp_solver_s,
        "qp_call_time_s": out.qp_call_s,
    }
    rot_max = float(m["e_rot"].max())
    checks = []
    if metrics["track_err_max"] > p["tol_pos"]:
        checks.append(f"position error {metrics['track_err_max']:.3g} m > {p['tol_pos']:g}")
    if inst.orient and rot_max > p["tol_rot"]:
        checks.append(f"orientation error {rot_max:.3g} rad > {p['tol_rot']:g}")
    if m["pos_viol"] > tol_lim:
        checks.append(f"position limit exceeded by {m['pos_viol']:.3g} rad")
    if m["vel_viol"] > tol_lim:
        checks.append(f"velocity limit exceeded by {m['vel_viol']:.3g} rad/s")
    status = "failed" if out.failed_at is not None else "ok"
    msg = "; ".join(([out.fail_msg] if out.fail_msg else []) + checks)
    extra = []
    if inst.orient:
        extra.append(f"orientation error max {rot_max:.3g} rad")
    if out.slack_steps:
        extra.append(f"{out.slack_steps} slack steps")
    if out.note:
        extra.append(out.note)
    if extra:
        msg = "; ".join(x for x in [msg] + extra if x)
    success = status == "ok" and not checks
    return Outcome(
        status=status,
        success=success,
        solver_status=out.solver_status,
        iterations=out.iterations,
        objective=out.objective,
        message=msg,
        metrics=metrics,
        series=_series(inst, out, m, qd_ratio),
    )


def _stride(T: int, cap: int) -> np.ndarray:
    return np.unique(np.linspace(0, T - 1, min(T, cap)).round().astype(int))


def _series(inst: Instance, out: RunOutput, m: dict, qd_ratio: np.ndarray) -> dict:
    T = len(out.q)
    ix = _stride(T, 2000)
    qdr = np.vstack((qd_ratio, np.zeros((1, inst.robot.n))))  # at rest after the last step
    err = np.column_stack((m["e_pos"], m["e_rot"])) if inst.orient else m["e_pos"]
    sk = _stride(T, 200)
    pd = inst.path.p[_stride(inst.path.steps, 2000)]
    return {
        "t": out.t[ix],
        "ts/q": out.q[ix],
        "ts/qd_ratio": qdr[ix],
        "ts/w": m["w"][ix],
        "ts/track_err": err[ix],
        "path3d/desired": pd,
        "path3d/actual": m["x"][ix],
        "skeleton3d": np.array([inst.robot.link_positions(out.q[k]) for k in sk]),
    }


# ============================================================================ instances, suites

# Start configurations and paths picked (seeded search, scripts/bench_redundancy.py --help) so
# that the minimum-norm baseline stays at, or drifts to, low manipulability or a joint limit.
INSTANCES = {
    # pinv runs into the joint-3 limit (−2.8 rad) on the second turn; the others do not
    "planar3r_circle": {
        "robot": "planar3r",
        "task": "position",
        "path": "circle",
        "radius": 0.5,
        "turns": 2.0,
        "q0": [0.2, 0.3, 2.4],
        "duration": 8.0,
        "dt": 0.005,
        "K": 40.0,
        "k_w": 2.0,
    },
    "planar3r_line": {
        "robot": "planar3r",
        "task": "position",
        "path": "line",
        "q0": [0.2, 2.2, 0.4],
        "displacement": [0.8, 0.6, 0.0],
        "duration": 5.0,
        "dt": 0.01,
        "k_w": 2.0,
    },
    # pinv keeps the poor start posture (w ≈ 0.085) all along
    "panda_line": {
        "robot": "panda",
        "task": "position",
        "path": "line",
        "q0": [0.764, -0.274, -1.48, -1.105, 0.103, 1.367, -0.057],
        "displacement": [-0.023, 0.139, 0.265],
        "duration": 5.0,
        "dt": 0.005,
        "k_w": 10.0,
    },
    # gradient projection pushes joint 6 past its limit; the QP's damper holds it
    "panda_limits": {
        "robot": "panda",
        "task": "position",
        "path": "line",
        "q0": [-0.387, -0.744, -1.66, -1.402, -0.817, 2.321, -1.219],
        "displacement": [0.15, 0.072, -0.25],
        "duration": 5.0,
        "dt": 0.002,
        "k_w": 20.0,
    },
    "panda_pose_line": {
        "robot": "panda",
        "task": "pose",
        "path": "line",
        "q0": [-1.304, -0.256, -2.004, -2.07, -0.32, 0.828, 0.54],
        "displacement": [0.007, -0.292, 0.068],
        "duration": 6.0,
        "dt": 0.005,
        "k_w": 10.0,
    },
    "iiwa14_line": {
        "robot": "iiwa14",
        "task": "position",
        "path": "line",
        "q0": [-0.99, -0.591, 1.305, -1.197, 0.416, 0.67, -1.335],
        "displacement": [0.234, 0.085, -0.167],
        "duration": 5.0,
        "dt": 0.001,
        "k_w": 10.0,
    },
    "iiwa14_pose_line": {
        "robot": "iiwa14",
        "task": "pose",
        "path": "line",
        "q0": [-1.328, 0.724, 1.048, 0.196, 1.749, -0.863, 1.5],
        "displacement": [0.084, 0.136, -0.254],
        "duration": 5.0,
        "dt": 0.005,
        "k_w": 10.0,
    },
}
# the same at a 10 ms period (the small panda case of the every-backend sweeps)
INSTANCES["panda_line_coarse"] = {**INSTANCES["panda_line"], "dt": 0.01}

_QUICK_QP = ["direct:daqp", "qpsolvers:proxqp", "casadi:qpoases"]

#: fast QP backends for the per-instance sweep; every backend runs on the two small instances
_FAST_QP = [
    "direct:daqp",
    "qpsolvers:daqp",
    "direct:quadprog",
    "direct:piqp",
    "casadi:daqp",
    "casadi:qpoases",
]
_SMALL = ["planar3r_line", "panda_line_coarse"]

SUITES = {
    "quick": [
        {
            "instances": ["planar3r_line", "panda_line_coarse"],
            "methods": ["pinv", "gradient_projection"],
        },
        {
            "instances": ["planar3r_line", "panda_line_coarse"],
            "methods": ["qp"],
            "backends": _QUICK_QP,
        },
        {
            "instances": ["planar3r_line"],
            "methods": ["nlp_path(knots=30)"],
            "backends": ["casadi:ipopt"],
        },
        {"instances": ["panda_line_coarse"], "methods": ["pink"], "backends": ["qpsolvers:daqp"]},
    ],
    "nightly": [
        {"instances": list(INSTANCES), "methods": ["pinv", "gradient_projection"], "repeat": 5},
        {"instances": list(INSTANCES), "methods": ["qp"], "backends": _FAST_QP, "repeat": 5},
        {"instances": _SMALL, "methods": ["qp"], "repeat": 5},  # every available QP backend
        {
            "instances": list(INSTANCES),
            "methods": ["pink", "pink(secondary=posture)"],
            "backends": ["qpsolvers:daqp"],
            "repeat": 5,
        },
        {"instances": _SMALL, "methods": ["pink"], "repeat": 5},  # pink's four solvers
        {
            "instances": ["planar3r_line", "planar3r_circle", "panda_line", "panda_limits"],
            "methods": ["nlp_path"],
            "backends": ["casadi:ipopt"],
            "repeat": 5,
        },
        {
            "instances": ["planar3r_line", "planar3r_circle"],
            "methods": ["nlp_path"],
            "backends": ["casadi:sqpmethod"],
            "repeat": 5,
        },  # sqpmethod fails on the panda NLPs
    ],
}

FAMILY = Family(
    name="redundancy",
    doc=__doc__.splitlines()[0],
    params=PARAMS,
    build=build,
    methods=METHODS,
    evaluate=evaluate,
    metrics=METRICS,
    instances=INSTANCES,
    suites=SUITES,
    validate=validate,
)
