"""Step kernel of the ``redundancy`` method ``qp_tube``: everything one velocity-level step
needs at q_k, and the QP data it feeds, in one compiled C call (seed 2.4, 2.58, 2.76).

At q = q_k, with the previous step's velocity q̇_p and the target x_d(t_{k+1}) = (p_d, R_d),
the kinematics of problems/kinematics.py (``sx_step_kinematics``): e = [p_d − p; log3(R_d Rᵀ)]
on the task rows (dead-beat error to the next sample), J_r (2.58), w (2.76) by the Cholesky
product, ∇w (and with a look-ahead ∇²w) by casadi AD, and the drift a = (∂(J q̇_p)/∂q) q̇_p.

From those, the QP of one step in daqp's form (min ½xᵀH x + fᵀx, bl ≤ [x; A x] ≤ bu):
H = I + k_w h (−∇²w)₊ (the positive part by a warm-started cyclic Jacobi eigen-decomposition;
H = I without look-ahead), f = −k_w ∇w, A = J_r, box lb/ub = max/min(∓q̇max, β (q_min/max −
q)/Δt) (one step covers at most the fraction β of the distance to a position limit, so no
limit is ever passed), rows v ∓ ε/Δt with v = e/Δt − ½Δt a and ε the tube half-widths
(ε = 0: equality).  ``advance`` clips the solver's x into the box (a solver's tolerance never
leaks into a limit) and integrates q_{k+1} = q_k + Δt x.

Two implementations of the same kernel: :class:`CKernel` (casadi SX → C plus ~130 lines of
our own C, compiled once per machine into the cache of problems/codegen.py and called by ctypes
on preallocated arrays) and :class:`PyKernel` (pinocchio + numpy, the reference and the path
without a C compiler).
"""

from __future__ import annotations

import ctypes
from time import perf_counter_ns

import numpy as np

from problems import codegen as ccode
from problems.kinematics import (
    ManipulabilityGradient,
    orientation_error,
    sx_manipulability,
    sx_step_kinematics,
)

#: bump when the generated source's meaning changes (it is also in the hash via the source)
VERSION = 2


def casadi_source(function, name: str) -> str:
    """casadi's C code of ``function`` (doubles, 64-bit integers, no header, no main), to which
    a caller appends its own C around the generated entry ``function.name()``."""
    import casadi as ca

    cg = ca.CodeGenerator(
        name,
        {
            "with_header": False,
            "main": False,
            "mex": False,
            "casadi_real": "double",
            "casadi_int": "long long int",
        },
    )
    cg.add(function)
    return cg.dump()


def kernel_function(robot, rows: tuple[int, ...], hessian: bool, name: str = "tb_rdk"):
    """casadi Function ``(q, qdp, P) -> (e, JrT, g, w, a[, Hw])`` of the module doc; ``P`` =
    [p_d; R_d row-major] (12), ``JrT`` is n×r column-major, i.e. J_r row-major in memory;
    ``Hw`` = ∇²w (n×n, forward-over-reverse AD) when ``hessian``."""
    import casadi as ca

    n = robot.n
    q = ca.SX.sym("q", n)
    qdp = ca.SX.sym("qdp", n)
    P = ca.SX.sym("P", 12)
    k = sx_step_kinematics(robot, rows, q, qdp, P, hessian)
    outs, names = [k.e, k.Jr.T, k.grad, k.w, k.drift], ["e", "JrT", "g", "w", "a"]
    if hessian:
        outs.append(k.hess)
        names.append("Hw")
    outs = [ca.densify(o) for o in outs]  # the C code writes nonzeros only: make all dense
    return ca.Function(name, [q, qdp, P], outs, ["q", "qdp", "P"], names, {"cse": True})


_WRAPPER = r"""
/* ---- trajbench: one redundancy step around the casadi kernel (problems/redundancy/tube_kernel.py) ---- */
#include <math.h>
#include <string.h>
#include <time.h>
#define TB_N {n}
#define TB_R {r}
#define TB_HESS {hess}
static const casadi_real* tb_arg[{sz_arg}];
static casadi_real* tb_res[{sz_res} + 6];
static casadi_int tb_iw[{sz_iw} + 1];
static casadi_real tb_w[{sz_w} + 1];
static const double *tb_targets, *tb_qmin, *tb_qmax, *tb_qdmax, *tb_eps;
static double *tb_Q, *tb_qdp, *tb_f, *tb_A, *tb_bu, *tb_bl, *tb_e, *tb_g, *tb_wv, *tb_a;
static double *tb_Hw, *tb_Hq;
static long long *tb_kin_ns, *tb_build_ns;
static double *tb_rec_f, *tb_rec_A, *tb_rec_bu, *tb_rec_bl, *tb_rec_H, *tb_rec_x;
static double tb_dt, tb_beta, tb_kw, tb_drift, tb_h;
static long long tb_now(void) {{
  struct timespec s; clock_gettime(CLOCK_MONOTONIC, &s);
  return (long long)s.tv_sec * 1000000000LL + s.tv_nsec;
}}
/* cyclic Jacobi: A (n×n symmetric, row-major, destroyed) = V diag(d) Vᵀ, V's columns the
   eigenvectors; sweeps until the off-diagonal mass is below 1e-22 of the total */
static void tb_jacobi(double* A, double* V, double* d) {{
  const int n = TB_N;
  int p, q, k, sweep;
  for (p = 0; p < n; ++p) for (q = 0; q < n; ++q) V[p * n + q] = p == q ? 1.0 : 0.0;
  for (sweep = 0; sweep < 50; ++sweep) {{
    double off = 0.0, tot = 0.0;
    for (p = 0; p < n; ++p) for (q = 0; q < n; ++q) {{
      double x = A[p * n + q] * A[p * n + q];
      tot += x;
      if (p != q) off += x;
    }}
    if (off <= 1e-22 * tot || tot == 0.0) break;
    for (p = 0; p < n - 1; ++p) for (q = p + 1; q < n; ++q) {{
      double apq = A[p * n + q], th, t, c, sn;
      if (apq == 0.0) continue;
      th = (A[q * n + q] - A[p * n + p]) / (2.0 * apq);
      t = (th >= 0.0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1.0));
      c = 1.0 / sqrt(t * t + 1.0);
      sn = t * c;
      for (k = 0; k < n; ++k) {{  /* A <- A P (columns p, q) */
        double akp = A[k * n + p], akq = A[k * n + q];
        A[k * n + p] = c * akp - sn * akq;
        A[k * n + q] = sn * akp + c * akq;
      }}
      for (k = 0; k < n; ++k) {{  /* A <- Pᵀ A (rows p, q) */
        double apk = A[p * n + k], aqk = A[q * n + k];
        A[p * n + k] = c * apk - sn * aqk;
        A[q * n + k] = sn * apk + c * aqk;
      }}
      A[p * n + q] = A[q * n + p] = 0.0;
      for (k = 0; k < n; ++k) {{  /* V <- V P */
        double vkp = V[k * n + p], vkq = V[k * n + q];
        V[k * n + p] = c * vkp - sn * vkq;
        V[k * n + q] = sn * vkp + c * vkq;
      }}
    }}
  }}
  for (p = 0; p < n; ++p) d[p] = A[p * n + p];
}}
/* Hq = I + k_w h (−∇²w)₊: the concave part of w's quadratic model over the look-ahead h.
   Warm start: −∇²w is first expressed in the previous step's eigenvectors (nearly diagonal
   there, so one or two sweeps finish it). */
static double tb_Vp[TB_N * TB_N];
static int tb_have_Vp = 0;
static void tb_hessian_term(void) {{
  const int n = TB_N;
  double M[TB_N * TB_N], T[TB_N * TB_N], W[TB_N * TB_N], d[TB_N];
  int i, j, m;
  if (tb_have_Vp) {{
    for (i = 0; i < n; ++i) for (j = 0; j < n; ++j) {{  /* T = (−Hw) Vp */
      double s = 0.0;
      for (m = 0; m < n; ++m) s -= tb_Hw[i * n + m] * tb_Vp[m * n + j];
      T[i * n + j] = s;
    }}
    for (i = 0; i < n; ++i) for (j = i; j < n; ++j) {{  /* M = Vpᵀ T */
      double s = 0.0;
      for (m = 0; m < n; ++m) s += tb_Vp[m * n + i] * T[m * n + j];
      M[i * n + j] = M[j * n + i] = s;
    }}
  }} else {{
    for (i = 0; i < n * n; ++i) M[i] = -tb_Hw[i];
    for (i = 0; i < n; ++i) for (j = 0; j < n; ++j) tb_Vp[i * n + j] = i == j ? 1.0 : 0.0;
    tb_have_Vp = 1;
  }}
  tb_jacobi(M, W, d);
  for (i = 0; i < n; ++i) for (j = 0; j < n; ++j) {{  /* eigenvectors of −Hw: Vp W */
    double s = 0.0;
    for (m = 0; m < n; ++m) s += tb_Vp[i * n + m] * W[m * n + j];
    T[i * n + j] = s;
  }}
  for (i = 0; i < n * n; ++i) tb_Vp[i] = T[i];
  for (i = 0; i < n; ++i) for (j = 0; j <= i; ++j) {{
    double s = 0.0;
    for (m = 0; m < n; ++m) if (d[m] > 0.0) s += tb_Vp[i * n + m] * d[m] * tb_Vp[j * n + m];
    s *= tb_kw * tb_h;
    if (i == j) s += 1.0;
    tb_Hq[i * n + j] = tb_Hq[j * n + i] = s;
  }}
}}
/* d: dt, beta, k_w, drift (0/1), h; p: targets, qmin, qmax, qdmax, eps, Q, qdp, f, A, bu,
   bl, e, g, w, a, kin_ns, build_ns, Hw, Hq, then the per-step records of the QP data and of
   the solver's x (what the suite computes the residuals from): f, A, bu, bl, H (NULL: not
   recorded, H = I), x */
CASADI_SYMBOL_EXPORT void tb_rd_setup(const double* d, void** p) {{
  tb_dt = d[0]; tb_beta = d[1]; tb_kw = d[2]; tb_drift = d[3]; tb_h = d[4];
  tb_targets = p[0]; tb_qmin = p[1]; tb_qmax = p[2]; tb_qdmax = p[3]; tb_eps = p[4];
  tb_Q = p[5]; tb_qdp = p[6]; tb_f = p[7]; tb_A = p[8]; tb_bu = p[9]; tb_bl = p[10];
  tb_e = p[11]; tb_g = p[12]; tb_wv = p[13]; tb_a = p[14];
  tb_kin_ns = p[15]; tb_build_ns = p[16]; tb_Hw = p[17]; tb_Hq = p[18];
  tb_rec_f = p[19]; tb_rec_A = p[20]; tb_rec_bu = p[21]; tb_rec_bl = p[22]; tb_rec_H = p[23];
  tb_rec_x = p[24];
  tb_have_Vp = 0;
}}
static int tb_kernel(const double* q, const double* qdp, const double* P) {{
  tb_arg[0] = q; tb_arg[1] = qdp; tb_arg[2] = P;
  tb_res[0] = tb_e; tb_res[1] = tb_A; tb_res[2] = tb_g; tb_res[3] = tb_wv; tb_res[4] = tb_a;
  tb_res[5] = tb_Hw;
  return {name}(tb_arg, tb_res, tb_iw, tb_w, 0);
}}
/* kinematics at q_k (target: sample k + 1), then the QP data; returns casadi's flag */
CASADI_SYMBOL_EXPORT int tb_rd_build(int k) {{
  const double* q = tb_Q + (long long)k * TB_N;
  long long t0 = tb_now(), t1, t2;
  int i, st;
  st = tb_kernel(q, tb_qdp, tb_targets + (long long)(k + 1) * 12);
  t1 = tb_now();
  for (i = 0; i < TB_N; ++i) {{
    double up = tb_beta * (tb_qmax[i] - q[i]) / tb_dt, lo = tb_beta * (tb_qmin[i] - q[i]) / tb_dt;
    tb_f[i] = -tb_kw * tb_g[i];
    tb_bu[i] = up < tb_qdmax[i] ? up : tb_qdmax[i];
    tb_bl[i] = lo > -tb_qdmax[i] ? lo : -tb_qdmax[i];
  }}
  for (i = 0; i < TB_R; ++i) {{
    double v = tb_e[i] / tb_dt - tb_drift * 0.5 * tb_dt * tb_a[i];
    tb_bu[TB_N + i] = v + tb_eps[i] / tb_dt;
    tb_bl[TB_N + i] = v - tb_eps[i] / tb_dt;
  }}
  if (TB_HESS && tb_h > 0.0) tb_hessian_term();
  t2 = tb_now();
  tb_kin_ns[k] = t1 - t0;
  tb_build_ns[k] = t2 - t1;
  memcpy(tb_rec_f + (long long)k * TB_N, tb_f, TB_N * sizeof(double));
  memcpy(tb_rec_A + (long long)k * TB_R * TB_N, tb_A, TB_R * TB_N * sizeof(double));
  memcpy(tb_rec_bu + (long long)k * (TB_N + TB_R), tb_bu, (TB_N + TB_R) * sizeof(double));
  memcpy(tb_rec_bl + (long long)k * (TB_N + TB_R), tb_bl, (TB_N + TB_R) * sizeof(double));
  if (tb_rec_H) memcpy(tb_rec_H + (long long)k * TB_N * TB_N, tb_Hq, TB_N * TB_N * sizeof(double));
  return st;
}}
/* x clipped into the box, q_{{k+1}} = q_k + dt x, the velocity kept for the next drift */
CASADI_SYMBOL_EXPORT void tb_rd_advance(int k, const double* x) {{
  const double* q = tb_Q + (long long)k * TB_N;
  double* qn = tb_Q + (long long)(k + 1) * TB_N;
  int i;
  memcpy(tb_rec_x + (long long)k * TB_N, x, TB_N * sizeof(double));
  for (i = 0; i < TB_N; ++i) {{
    double v = x[i];
    if (v > tb_bu[i]) v = tb_bu[i];
    if (v < tb_bl[i]) v = tb_bl[i];
    tb_qdp[i] = v;
    qn[i] = q[i] + tb_dt * v;
  }}
}}
/* the kernel alone (for tests): outputs into e, A, g, w, a (and Hw) */
CASADI_SYMBOL_EXPORT int tb_rd_kernel(const double* q, const double* qdp, const double* P) {{
  return tb_kernel(q, qdp, P);
}}
/* the look-ahead term alone (for tests): Hq from Hw */
CASADI_SYMBOL_EXPORT void tb_rd_hessian_term(void) {{ if (TB_HESS) tb_hessian_term(); }}
/* the eigen-decomposition alone (for tests) */
CASADI_SYMBOL_EXPORT void tb_rd_jacobi(double* A, double* V, double* d) {{ tb_jacobi(A, V, d); }}
"""


def generate_source(robot, rows: tuple[int, ...], hessian: bool) -> str:
    """The whole C file: casadi's generated kernel + our step wrapper."""
    f = kernel_function(robot, rows, hessian)
    src = casadi_source(f, "tb_rdk")
    src += _WRAPPER.format(
        n=robot.n,
        r=len(rows),
        hess=int(hessian),
        name=f.name(),
        sz_arg=f.sz_arg(),
        sz_res=f.sz_res(),
        sz_iw=f.sz_iw(),
        sz_w=f.sz_w(),
    )
    head = f"/* trajbench redundancy tube_kernel v{VERSION}, robot {robot.name}, rows {rows}, "
    return head + f"hessian {hessian} */\n" + src


class _Buffers:
    """The arrays one run's step loop reads and writes (shared by both kernels)."""

    def __init__(self, inst, eps: np.ndarray, record_hessian: bool) -> None:
        n, r, T = inst.robot.n, len(inst.rows), inst.path.steps
        self.n, self.r, self.T = n, r, T
        sp = inst.path
        self.targets = np.ascontiguousarray(np.hstack((sp.p, sp.R.reshape(T, 9))))
        self.qmin = np.ascontiguousarray(inst.q_min, float)
        self.qmax = np.ascontiguousarray(inst.q_max, float)
        self.qdmax = np.ascontiguousarray(inst.qd_max, float)
        self.eps = np.ascontiguousarray(eps, float)
        self.Q = np.zeros((T, n))
        self.qdp = np.zeros(n)
        self.f = np.zeros(n)
        self.A = np.zeros((r, n))
        self.bu = np.zeros(n + r)
        self.bl = np.zeros(n + r)
        self.e = np.zeros(r)
        self.g = np.zeros(n)
        self.w = np.zeros(1)
        self.a = np.zeros(r)
        self.Hw = np.zeros((n, n))
        self.Hq = np.eye(n)  # the QP's Hessian: I, or I + k_w h (−∇²w)₊ with a look-ahead
        self.kin_ns = np.zeros(max(T - 1, 1), dtype=np.int64)
        self.build_ns = np.zeros(max(T - 1, 1), dtype=np.int64)
        self.record_hessian = record_hessian
        self.new_records()

    def new_records(self) -> None:
        """Fresh per-step records of the QP data and of the solver's x (what the suite
        computes each step's residuals from), so that an earlier run's output keeps its own."""
        n, r, S = self.n, self.r, max(self.T - 1, 1)
        self.rec_f = np.empty((S, n))
        self.rec_A = np.empty((S, r, n))
        self.rec_bu = np.empty((S, n + r))
        self.rec_bl = np.empty((S, n + r))
        self.rec_H = np.empty((S, n, n)) if self.record_hessian else None
        self.rec_x = np.empty((S, n))

    def reset(self, q0: np.ndarray) -> None:
        """The start of a run: q_0, no previous velocity, fresh records."""
        self.Q[0] = q0
        self.qdp[:] = 0.0
        self.new_records()


class CKernel:
    """The compiled kernel (module doc) bound to one run's buffers; ``codegen_s`` is the
    time spent generating, compiling (or finding in the cache) and loading the C code."""

    kind = "codegen"

    def __init__(
        self, inst, eps: np.ndarray, k_w: float, beta: float, drift: bool, horizon: float = 0.0
    ) -> None:
        t0 = perf_counter_ns()
        self.hessian = horizon > 0.0
        self.lib = _load(inst.robot, tuple(inst.rows), self.hessian)
        self.codegen_s = (perf_counter_ns() - t0) * 1e-9
        self.buf = _Buffers(inst, eps, self.hessian)
        self._d = np.array([inst.dt, beta, k_w, 1.0 if drift else 0.0, horizon])
        self.build = self.lib.tb_rd_build
        self._advance = self.lib.tb_rd_advance
        self.bind()

    def bind(self) -> None:
        """Point the C state at this kernel's buffers and records (the library is shared per
        process; its look-ahead warm start is reset)."""
        b = self.buf
        self._p = (ctypes.c_void_p * 25)(*[
            x.ctypes.data if x is not None else None
            for x in (b.targets, b.qmin, b.qmax, b.qdmax, b.eps, b.Q, b.qdp, b.f, b.A, b.bu,
                      b.bl, b.e, b.g, b.w, b.a, b.kin_ns, b.build_ns, b.Hw, b.Hq, b.rec_f,
                      b.rec_A, b.rec_bu, b.rec_bl, b.rec_H, b.rec_x)
        ])  # fmt: skip
        self.lib.tb_rd_setup(self._d.ctypes.data, self._p)

    def advance(self, k: int, x: np.ndarray) -> None:
        self._advance(k, x.ctypes.data)

    def kernel(self, q, qdp, P) -> int:
        """The kinematics alone at (q, q̇_p, target P): results in buf.e, A, g, w, a (Hw)."""
        q, qdp, P = (np.ascontiguousarray(v, float) for v in (q, qdp, P))
        return self.lib.tb_rd_kernel(q.ctypes.data, qdp.ctypes.data, P.ctypes.data)

    def hessian_term(self) -> None:
        """buf.Hq from buf.Hw (the look-ahead term alone)."""
        self.lib.tb_rd_hessian_term()

    def jacobi(self, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eigenvalues, eigenvectors as columns) of a symmetric n×n matrix by the C code."""
        n = self.buf.n
        M = np.array(A, float, order="C")
        V = np.zeros((n, n))
        d = np.zeros(n)
        self.lib.tb_rd_jacobi(M.ctypes.data, V.ctypes.data, d.ctypes.data)
        return d, V


class PyKernel:
    """The same kernel with pinocchio and numpy (reference, and the path without a C
    compiler): ∇w from :class:`problems.kinematics.ManipulabilityGradient`, the drift from
    pinocchio's classical acceleration at q̈ = 0, ∇²w from casadi's interpreter."""

    kind = "pinocchio"

    def __init__(
        self, inst, eps: np.ndarray, k_w: float, beta: float, drift: bool, horizon: float = 0.0
    ) -> None:
        import pinocchio as pin

        self.codegen_s = 0.0
        self.horizon = horizon
        self._hess = None
        if horizon > 0.0:  # ∇²w by casadi's interpreter (no compiler needed)
            import casadi as ca

            qs = ca.SX.sym("q", inst.robot.n)
            Jr = inst.robot.casadi_jacobian()(qs)[list(inst.rows), :]
            self._hess = ca.Function("hw", [qs], [ca.hessian(sx_manipulability(Jr), qs)[0]])
        self.pin = pin
        self.buf = _Buffers(inst, eps, horizon > 0.0)
        self.model = inst.robot.model
        self.data = self.model.createData()
        self.fid = self.model.getFrameId("tool")
        self.rows = list(inst.rows)
        self.mg = ManipulabilityGradient(inst.robot.n, tuple(inst.rows))
        self.dt, self.beta, self.kw, self.drift = inst.dt, beta, k_w, drift
        self._zero = np.zeros(inst.robot.n)

    def bind(self) -> None:
        pass

    def kernel(self, q, qdp, P) -> int:
        pin, m, d, b = self.pin, self.model, self.data, self.buf
        pin.forwardKinematics(m, d, q, qdp, self._zero)
        pin.computeJointJacobians(m, d, q)
        M = pin.updateFramePlacement(m, d, self.fid)
        J = pin.getFrameJacobian(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED)
        Rd = np.asarray(P[3:], float).reshape(3, 3)
        e6 = np.r_[np.asarray(P[:3]) - M.translation, orientation_error(Rd, M.rotation)]
        w, g = self.mg(J)
        b.e[:] = e6[self.rows]
        b.A[:] = J[self.rows]
        b.g[:] = g
        b.w[0] = w
        b.a[:] = np.r_[acc.linear, acc.angular][self.rows]
        if self._hess is not None:
            b.Hw[:] = np.asarray(self._hess(q))
        return 0

    def hessian_term(self) -> None:
        b = self.buf
        lam, V = np.linalg.eigh(-b.Hw)
        b.Hq[:] = np.eye(b.n) + self.kw * self.horizon * (V * np.maximum(lam, 0.0)) @ V.T

    def build(self, k: int) -> int:
        b = self.buf
        t0 = perf_counter_ns()
        q = b.Q[k]
        self.kernel(q, b.qdp, b.targets[k + 1])
        t1 = perf_counter_ns()
        n, dt = b.n, self.dt
        np.multiply(b.g, -self.kw, out=b.f)
        b.bu[:n] = np.minimum(b.qdmax, self.beta * (b.qmax - q) / dt)
        b.bl[:n] = np.maximum(-b.qdmax, self.beta * (b.qmin - q) / dt)
        v = b.e / dt - (0.5 * dt * b.a if self.drift else 0.0)
        b.bu[n:] = v + b.eps / dt
        b.bl[n:] = v - b.eps / dt
        if self._hess is not None:
            self.hessian_term()
        b.kin_ns[k] = t1 - t0
        b.build_ns[k] = perf_counter_ns() - t1
        b.rec_f[k], b.rec_A[k], b.rec_bu[k], b.rec_bl[k] = b.f, b.A, b.bu, b.bl
        if b.rec_H is not None:
            b.rec_H[k] = b.Hq
        return 0

    def advance(self, k: int, x: np.ndarray) -> None:
        b = self.buf
        b.rec_x[k] = x[: b.n]
        v = np.clip(x[: b.n], b.bl[: b.n], b.bu[: b.n])
        b.qdp[:] = v
        b.Q[k + 1] = b.Q[k] + self.dt * v


_LIBS: dict[tuple, ctypes.CDLL] = {}


def _load(robot, rows: tuple[int, ...], hessian: bool) -> ctypes.CDLL:
    """The compiled kernel of (robot, rows, with ∇²w or not): generated, compiled or found in
    the cache once per process (the C state is per library: one run binds it at a time)."""
    key = (robot.name, id(robot.model), rows, hessian)
    if key not in _LIBS:
        so = ccode.compile_library(generate_source(robot, rows, hessian))
        lib = ctypes.CDLL(str(so))
        vp, ci = ctypes.c_void_p, ctypes.c_int
        lib.tb_rd_setup.argtypes = [vp, ctypes.POINTER(vp)]
        lib.tb_rd_setup.restype = None
        lib.tb_rd_build.argtypes = [ci]
        lib.tb_rd_build.restype = ci
        lib.tb_rd_advance.argtypes = [ci, vp]
        lib.tb_rd_advance.restype = None
        lib.tb_rd_kernel.argtypes = [vp, vp, vp]
        lib.tb_rd_kernel.restype = ci
        lib.tb_rd_hessian_term.argtypes = []
        lib.tb_rd_hessian_term.restype = None
        lib.tb_rd_jacobi.argtypes = [vp, vp, vp]
        lib.tb_rd_jacobi.restype = None
        _LIBS[key] = lib
    return _LIBS[key]


def make_kernel(
    inst, eps, k_w: float, beta: float, drift: bool, horizon: float = 0.0, kind: str = "auto"
):
    """A :class:`CKernel` (``kind`` codegen, or auto when a C compiler works) or a
    :class:`PyKernel` (pinocchio, or auto without a compiler)."""
    if kind == "auto":
        kind = "codegen" if ccode.probe()[0] else "pinocchio"
    if kind == "codegen":
        ok, _, why = ccode.probe()
        if not ok:
            raise ValueError(f"qp_tube: kernel=codegen is not available here: {why}")
        return CKernel(inst, eps, k_w, beta, drift, horizon)
    return PyKernel(inst, eps, k_w, beta, drift, horizon)
