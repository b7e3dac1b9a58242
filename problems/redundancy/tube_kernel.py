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
from problems.redundancy.explore import Explorer, ExploreSettings, explore_settings

#: bump when the generated source's meaning changes (it is also in the hash via the source)
VERSION = 6


def casadi_source(function, name: str) -> str:
    """casadi's C code of ``function`` (or a list of functions; doubles, 64-bit integers, no
    header, no main), to which a caller appends its own C around the generated entries
    ``function.name()``."""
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
    for f in function if isinstance(function, (list, tuple)) else [function]:
        cg.add(f)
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


def probe_function(robot, rows: tuple[int, ...], name: str = "tb_rdp"):
    """casadi Function ``(q, P) -> (e, JrT, g, w)`` of the explorer's probe (explore.py): the
    step kinematics at an arbitrary q without drift and ∇²w."""
    import casadi as ca

    n = robot.n
    q = ca.SX.sym("q", n)
    P = ca.SX.sym("P", 12)
    k = sx_step_kinematics(robot, rows, q, ca.SX.zeros(n), P, False)
    outs = [ca.densify(o) for o in (k.e, k.Jr.T, k.grad, k.w)]
    return ca.Function(name, [q, P], outs, ["q", "P"], ["e", "JrT", "g", "w"], {"cse": True})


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
static void tb_ex_setup(const double* d, void** p);
static void tb_ex_build(int k);
static void tb_ex_advance(int k, const double* v);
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
  tb_ex_setup(d + 5, p + 25);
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
  tb_ex_build(k);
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
  tb_ex_advance(k, tb_qdp);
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


_EXPLORER = r"""
/* ---- trajbench: the self-motion explorer and the transit of qp_tube (problems/redundancy/explore.py
   is its reference in Python and its documentation) ---- */
static const casadi_real* px_arg[{psz_arg}];
static casadi_real* px_res[{psz_res} + 4];
static casadi_int px_iw[{psz_iw} + 1];
static casadi_real px_wk[{psz_w} + 1];
static double px_e[TB_R], px_A[TB_R * TB_N], px_g[TB_N], px_w[1], px_L[TB_R * TB_R];
static double ex_on, ex_P, ex_delta, ex_lmax, ex_wfloor, ex_climbmax, ex_tau, ex_gmin, ex_kt;
static double ex_etol, ex_T;
static const double *ex_scale, *ex_lo, *ex_hi, *ex_eref;
static double* ex_stats;
enum {{ EX_IDLE, EX_CLIMB_ARM, EX_SWEEP_P, EX_SWEEP_M, EX_CLIMB_BEST }};
static int ex_phase, ex_cycle, ex_nclimb, ex_cnt, ex_asc;
static double ex_q[TB_N], ex_z[TB_N], ex_q0[TB_N], ex_dir0[TB_N], ex_u[TB_N];
static double ex_s, ex_wstart, ex_wprev, ex_wref, ex_wlast, ex_sumw, ex_tauacc, ex_wcand;
static double sw_w, sw_s, sw_tau, sw_valley, sw_q[TB_N];
static double cy_w, cy_s, cy_tau, cy_valley, cy_q[TB_N], cy_dir[TB_N];
static int tr_on;
static double tr_z[TB_N], tr_sgoal, tr_s, tr_w0, tr_end;
static double tb_La[TB_R * TB_R];

/* L Lᵀ = A Aᵀ (A r×n row-major, L lower row-major); 0 when not positive definite */
static int tb_chol(const double* A, double* L) {{
  int i, j, m;
  for (i = 0; i < TB_R; ++i) for (j = 0; j <= i; ++j) {{
    double s = 0.0;
    for (m = 0; m < TB_N; ++m) s += A[i * TB_N + m] * A[j * TB_N + m];
    for (m = 0; m < j; ++m) s -= L[i * TB_R + m] * L[j * TB_R + m];
    if (i == j) {{
      if (!(s > 0.0)) return 0;
      L[i * TB_R + i] = sqrt(s);
    }} else L[i * TB_R + j] = s / L[j * TB_R + j];
  }}
  return 1;
}}
/* d = Aᵀ (A Aᵀ)⁻¹ b (b r) */
static void tb_pinv(const double* A, const double* L, const double* b, double* d) {{
  double y[TB_R];
  int i, m;
  for (i = 0; i < TB_R; ++i) {{
    double s = b[i];
    for (m = 0; m < i; ++m) s -= L[i * TB_R + m] * y[m];
    y[i] = s / L[i * TB_R + i];
  }}
  for (i = TB_R - 1; i >= 0; --i) {{
    double s = y[i];
    for (m = i + 1; m < TB_R; ++m) s -= L[m * TB_R + i] * y[m];
    y[i] = s / L[i * TB_R + i];
  }}
  for (m = 0; m < TB_N; ++m) {{
    double s = 0.0;
    for (i = 0; i < TB_R; ++i) s += A[i * TB_N + m] * y[i];
    d[m] = s;
  }}
}}
/* z = u − Aᵀ (A Aᵀ)⁻¹ A u: u's part in the null space of A */
static void tb_null(const double* A, const double* L, const double* u, double* z) {{
  double b[TB_R], d[TB_N];
  int i, m;
  for (i = 0; i < TB_R; ++i) {{
    double s = 0.0;
    for (m = 0; m < TB_N; ++m) s += A[i * TB_N + m] * u[m];
    b[i] = s;
  }}
  tb_pinv(A, L, b, d);
  for (m = 0; m < TB_N; ++m) z[m] = u[m] - d[m];
}}
/* the explorer's step length of v: max_i |v_i| / scale_i */
static double tb_snorm(const double* v) {{
  double s = 0.0;
  int i;
  for (i = 0; i < TB_N; ++i) {{ double a = fabs(v[i]) / ex_scale[i]; if (a > s) s = a; }}
  return s;
}}
/* q may move along z: inside the limits, and no joint in the margin zone moving outwards */
static int tb_free(const double* q, const double* z) {{
  int i;
  for (i = 0; i < TB_N; ++i) {{
    if (q[i] < tb_qmin[i] || q[i] > tb_qmax[i]) return 0;
    if ((q[i] < ex_lo[i] && z[i] < 0.0) || (q[i] > ex_hi[i] && z[i] > 0.0)) return 0;
  }}
  return 1;
}}
/* d: explore, probes, delta, lmax, wfloor, climb_max, tau, gain_min, kt, etol, T;
   p: scale, lo, hi (the margin box), eref (per task row: the error a sample may keep), stats */
static void tb_ex_setup(const double* d, void** p) {{
  ex_on = d[0]; ex_P = d[1]; ex_delta = d[2]; ex_lmax = d[3]; ex_wfloor = d[4];
  ex_climbmax = d[5]; ex_tau = d[6]; ex_gmin = d[7]; ex_kt = d[8]; ex_etol = d[9]; ex_T = d[10];
  ex_scale = p[0]; ex_lo = p[1]; ex_hi = p[2]; ex_eref = p[3]; ex_stats = p[4];
  ex_phase = EX_IDLE; ex_cycle = 0; tr_on = 0;
}}
/* the probe's kinematics at q, target of step k + 1; 0 when J_r loses rank */
static int tb_probe_eval(const double* q, int k) {{
  px_arg[0] = q; px_arg[1] = tb_targets + (long long)(k + 1) * 12;
  px_res[0] = px_e; px_res[1] = px_A; px_res[2] = px_g; px_res[3] = px_w;
  {pname}(px_arg, px_res, px_iw, px_wk, 0);
  ex_stats[2] += 1.0;
  return tb_chol(px_A, px_L);
}}
static void tb_sweep_start(int k, double sigma) {{
  int i;
  if (sigma > 0.0) {{  /* the cycle's direction: a column of the null projector at q0 */
    double best = 0.0, u[TB_N], z[TB_N];
    int j, tries;
    if (!tb_probe_eval(ex_q0, k)) {{ ex_phase = EX_IDLE; return; }}
    for (tries = 0; tries < TB_N; ++tries) {{
      j = (ex_cycle + tries) % TB_N;
      for (i = 0; i < TB_N; ++i) u[i] = i == j ? 1.0 : 0.0;
      tb_null(px_A, px_L, u, z);
      best = tb_snorm(z);
      if (best > 1e-3) break;
    }}
    if (!(best > 1e-3)) {{ ex_phase = EX_IDLE; return; }}
    for (i = 0; i < TB_N; ++i) ex_u[i] = z[i] / best;
  }}
  for (i = 0; i < TB_N; ++i) {{ ex_q[i] = ex_q0[i]; ex_z[i] = sigma * ex_u[i]; ex_dir0[i] = ex_z[i]; }}
  ex_s = 0.0; ex_cnt = 0; ex_asc = 1; ex_sumw = 0.0; ex_tauacc = 0.0; sw_w = -1.0;
  ex_phase = sigma > 0.0 ? EX_SWEEP_P : EX_SWEEP_M;
}}
static void tb_decide(int k) {{
  double wgoal = ex_wcand > cy_w ? ex_wcand : cy_w;
  double tau = ex_tau * cy_tau, trem = (ex_T - 1.0 - k) * tb_dt;
  double way = tau < trem ? tau : trem, there = trem > tau ? trem - tau : 0.0;
  double gain = (cy_valley - ex_wref) * way + (wgoal - ex_wref) * there;
  int i;
  if (gain > ex_gmin * ex_wref * trem && wgoal > ex_wref * (1.0 + ex_gmin) && !tr_on) {{
    tr_on = 1;
    for (i = 0; i < TB_N; ++i) tr_z[i] = cy_dir[i];
    tr_sgoal = cy_s; tr_s = 0.0; tr_w0 = tb_wv[0];
    tr_end = k + 2.0 * tau / tb_dt + 10.0;
    ex_stats[0] += 1.0;
  }}
}}
static void tb_ex_sample(int k) {{
  double z[TB_N], d[TB_N], nz, w;
  int i;
  if (ex_phase == EX_IDLE) {{  /* a new cycle from the arm's next configuration */
    for (i = 0; i < TB_N; ++i) ex_q0[i] = ex_q[i] = tb_Q[(long long)(k + 1) * TB_N + i];
    ex_phase = EX_CLIMB_ARM; ex_wprev = -1.0; ex_nclimb = 0; cy_w = -1.0; ex_cycle += 1;
    ex_stats[1] += 1.0;
  }}
  if (!tb_probe_eval(ex_q, k)) {{ ex_phase = EX_IDLE; return; }}
  w = px_w[0];
  if (ex_phase == EX_CLIMB_ARM || ex_phase == EX_CLIMB_BEST) {{
    double gp[TB_N];
    for (i = 0; i < TB_N; ++i) {{  /* a joint at a limit that the gradient pushes out is held */
      int held = (ex_q[i] <= tb_qmin[i] && px_g[i] < 0.0) || (ex_q[i] >= tb_qmax[i] && px_g[i] > 0.0);
      gp[i] = held ? 0.0 : px_g[i];
    }}
    tb_null(px_A, px_L, gp, z);
    nz = tb_snorm(z);
    if (w <= ex_wprev * (1.0 + 1e-9) || !(nz > 1e-12) || ex_nclimb >= ex_climbmax) {{
      double wmax = w > ex_wprev ? w : ex_wprev;
      if (ex_phase == EX_CLIMB_ARM) {{ ex_wref = wmax; tb_sweep_start(k, 1.0); }}
      else {{ ex_wcand = wmax; tb_decide(k); ex_phase = EX_IDLE; }}
      return;
    }}
    ex_wprev = w; ex_nclimb += 1;
    tb_pinv(px_A, px_L, px_e, d);
    for (i = 0; i < TB_N; ++i) {{
      double v = ex_q[i] + ex_delta * z[i] / nz + d[i];
      ex_q[i] = v < tb_qmin[i] ? tb_qmin[i] : v > tb_qmax[i] ? tb_qmax[i] : v;
    }}
    return;
  }}
  /* a sweep along the self-motion */
  tb_null(px_A, px_L, ex_z, z);
  nz = tb_snorm(z);
  if (ex_cnt == 0) ex_wstart = w;
  {{
    double emax = 0.0;
    int ok;
    for (i = 0; i < TB_R; ++i) if (fabs(px_e[i]) / ex_eref[i] > emax) emax = fabs(px_e[i]) / ex_eref[i];
    int fr = tb_free(ex_q, z);
    ok = fr && nz > 1e-12 && emax < ex_etol && w > ex_wfloor * ex_wstart;
    if (!ok) ex_stats[3 + (!fr ? 0 : !(nz > 1e-12) ? 1 : !(emax < ex_etol) ? 2 : 3)] += 1.0;
    else if (!(ex_s < ex_lmax)) ex_stats[7] += 1.0;
    if (ok) {{
      if (ex_asc && ex_cnt > 0 && w < ex_wlast) ex_asc = 0;
      if (!ex_asc && w > sw_w) {{
        sw_w = w; sw_s = ex_s; sw_tau = ex_tauacc; sw_valley = ex_sumw / ex_cnt;
        for (i = 0; i < TB_N; ++i) sw_q[i] = ex_q[i];
      }}
      ex_sumw += w; ex_cnt += 1; ex_wlast = w;
    }}
    if (ok && ex_s < ex_lmax) {{
      double step_t = 0.0;
      tb_pinv(px_A, px_L, px_e, d);
      for (i = 0; i < TB_N; ++i) {{
        double st = ex_delta * z[i] / nz, t;
        ex_z[i] = z[i] / nz;
        t = fabs(st) / tb_qdmax[i];
        if (t > step_t) step_t = t;
        ex_q[i] += st + d[i];
      }}
      ex_tauacc += step_t; ex_s += ex_delta;
      return;
    }}
  }}
  if (sw_w > cy_w) {{  /* the sweep's best point after its first local maximum */
    cy_w = sw_w; cy_s = sw_s; cy_tau = sw_tau; cy_valley = sw_valley;
    for (i = 0; i < TB_N; ++i) {{ cy_q[i] = sw_q[i]; cy_dir[i] = ex_dir0[i]; }}
  }}
  if (ex_phase == EX_SWEEP_P) tb_sweep_start(k, -1.0);
  else if (cy_w > ex_wref * (1.0 + ex_gmin)) {{
    for (i = 0; i < TB_N; ++i) ex_q[i] = cy_q[i];
    ex_phase = EX_CLIMB_BEST; ex_wprev = -1.0; ex_nclimb = 0;
  }} else ex_phase = EX_IDLE;
}}
/* in build(k): the transit replaces the linear term by a pull along its direction */
static void tb_ex_build(int k) {{
  double z[TB_N], nz;
  const double* q = tb_Q + (long long)k * TB_N;
  int i;
  if (!tr_on) return;
  if (!tb_chol(tb_A, tb_La)) {{ tr_on = 0; return; }}
  tb_null(tb_A, tb_La, tr_z, z);
  nz = tb_snorm(z);
  if (!(nz > 1e-12) || k > tr_end || tr_s >= tr_sgoal || !tb_free(q, z) || tb_wv[0] < ex_wfloor * tr_w0) {{
    tr_on = 0;
    return;
  }}
  for (i = 0; i < TB_N; ++i) {{ tr_z[i] = z[i] / nz; tb_f[i] = -ex_kt * tr_z[i]; }}
}}
/* in advance(k): the transit's progress, then the explorer's samples of this step */
static void tb_ex_advance(int k, const double* v) {{
  int j;
  if (!(ex_on > 0.0) || k + 1 >= (int)ex_T) return;
  if (tr_on) tr_s += tb_snorm(v) * tb_dt;
  for (j = 0; j < (int)ex_P; ++j) tb_ex_sample(k);
}}
CASADI_SYMBOL_EXPORT void tb_rd_transit_abort(void) {{ tr_on = 0; }}
CASADI_SYMBOL_EXPORT int tb_rd_transit_on(void) {{ return tr_on; }}
"""


def generate_source(robot, rows: tuple[int, ...], hessian: bool) -> str:
    """The whole C file: casadi's generated kernel and probe + our step wrapper + the
    explorer."""
    f = kernel_function(robot, rows, hessian)
    pf = probe_function(robot, rows)
    src = casadi_source([f, pf], "tb_rdk")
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
    src += _EXPLORER.format(
        pname=pf.name(),
        psz_arg=pf.sz_arg(),
        psz_res=pf.sz_res(),
        psz_iw=pf.sz_iw(),
        psz_w=pf.sz_w(),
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
        self,
        inst,
        eps: np.ndarray,
        k_w: float,
        beta: float,
        drift: bool,
        horizon: float = 0.0,
        explore: ExploreSettings | None = None,
    ) -> None:
        t0 = perf_counter_ns()
        self.hessian = horizon > 0.0
        self.lib = _load(inst.robot, tuple(inst.rows), self.hessian)
        self.codegen_s = (perf_counter_ns() - t0) * 1e-9
        self.buf = _Buffers(inst, eps, self.hessian)
        self.explore = explore_settings(inst, 0.0) if explore is None else explore
        ex = self.explore
        self._d = np.array(
            [inst.dt, beta, k_w, 1.0 if drift else 0.0, horizon, *ex.constants()], float
        )
        self._ex = [np.ascontiguousarray(a, float) for a in (ex.scale, ex.lo, ex.hi, ex.eref)]
        #: transits, cycles, probe evaluations, sweeps ended by: the margin box, a vanishing
        #: direction, the task error, the w floor, the length
        self.stats = np.zeros(8)
        self.build = self.lib.tb_rd_build
        self._advance = self.lib.tb_rd_advance
        self.bind()

    def bind(self) -> None:
        """Point the C state at this kernel's buffers and records (the library is shared per
        process; its look-ahead warm start is reset)."""
        b = self.buf
        self.stats[:] = 0.0
        self._p = (ctypes.c_void_p * 30)(*[
            x.ctypes.data if x is not None else None
            for x in (b.targets, b.qmin, b.qmax, b.qdmax, b.eps, b.Q, b.qdp, b.f, b.A, b.bu,
                      b.bl, b.e, b.g, b.w, b.a, b.kin_ns, b.build_ns, b.Hw, b.Hq, b.rec_f,
                      b.rec_A, b.rec_bu, b.rec_bl, b.rec_H, b.rec_x, *self._ex, self.stats)
        ])  # fmt: skip
        self.lib.tb_rd_setup(self._d.ctypes.data, self._p)

    def advance(self, k: int, x: np.ndarray) -> None:
        self._advance(k, x.ctypes.data)

    def transit_abort(self) -> bool:
        """End a transit (the step QP with its pull is infeasible): True when one was on."""
        on = bool(self.lib.tb_rd_transit_on())
        self.lib.tb_rd_transit_abort()
        return on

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
        self,
        inst,
        eps: np.ndarray,
        k_w: float,
        beta: float,
        drift: bool,
        horizon: float = 0.0,
        explore: ExploreSettings | None = None,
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
        self.explore = explore_settings(inst, 0.0) if explore is None else explore
        self.explorer = Explorer(self.explore, inst, self.buf.qdmax, self._probe)
        self.stats = self.explorer.stats
        self._pd = self.model.createData()

    def bind(self) -> None:
        """A run's start: the explorer's state reset (as the compiled kernel's setup does)."""
        self.explorer.reset()

    def _probe(self, q: np.ndarray, k: int):
        """The explorer's probe: (e, J_r, ∇w, w) at q against the target of step k + 1, or
        None where J_r loses rank."""
        pin, m, d = self.pin, self.model, self._pd
        pin.computeJointJacobians(m, d, q)
        M = pin.updateFramePlacement(m, d, self.fid)
        J = pin.getFrameJacobian(m, d, self.fid, pin.LOCAL_WORLD_ALIGNED)
        P = self.buf.targets[k + 1]
        Rd = np.asarray(P[3:], float).reshape(3, 3)
        e6 = np.r_[np.asarray(P[:3]) - M.translation, orientation_error(Rd, M.rotation)]
        w, g = self.mg(J)
        if not w > 0.0:
            return None
        return e6[self.rows], J[self.rows].copy(), g, w

    def transit_abort(self) -> bool:
        return self.explorer.abort()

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
        self.explorer.build(k, q, b.A, float(b.w[0]), b.f)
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
        self.explorer.advance(k, v, b.Q[k + 1], float(b.w[0]))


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
        lib.tb_rd_transit_abort.argtypes = []
        lib.tb_rd_transit_abort.restype = None
        lib.tb_rd_transit_on.argtypes = []
        lib.tb_rd_transit_on.restype = ci
        _LIBS[key] = lib
    return _LIBS[key]


def make_kernel(
    inst,
    eps,
    k_w: float,
    beta: float,
    drift: bool,
    horizon: float = 0.0,
    kind: str = "auto",
    explore: ExploreSettings | None = None,
):
    """A :class:`CKernel` (``kind`` codegen, or auto when a C compiler works) or a
    :class:`PyKernel` (pinocchio, or auto without a compiler)."""
    if kind == "auto":
        kind = "codegen" if ccode.probe()[0] else "pinocchio"
    if kind == "codegen":
        ok, _, why = ccode.probe()
        if not ok:
            raise ValueError(f"qp_tube: kernel=codegen is not available here: {why}")
        return CKernel(inst, eps, k_w, beta, drift, horizon, explore)
    return PyKernel(inst, eps, k_w, beta, drift, horizon, explore)
