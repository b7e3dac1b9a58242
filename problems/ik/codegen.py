"""Compiled backend ``casadi:codegen`` of the ``ik_targets`` method ``lm``: the SAME
Levenberg–Marquardt algorithm as the numpy path (problems/ik/targets/lm.py, its module doc
says the algorithm step by step), as C.

* The kinematics of one iterate is a casadi SX function built from the robot's symbolic
  kinematics (``robot.casadi_fk()``, ``robot.casadi_jacobian()``, common subexpressions
  eliminated): ``kin(q, P) -> (e, J)`` with the target ``P = [p_d; R_d row-major]``, the pose
  error ``e = [p_d − p; log3(R_d Rᵀ)]`` (``log3`` written branch for branch as pinocchio's:
  renormalisation, Taylor expansion near 0, the θ ≈ π branch) and the Jacobian's rows, planar
  arms on rows (x, y, ω_z).
* ~150 lines of our own C around it, each line the numpy path's: the stop test, the
  scale-free error and Jacobian (position rows ÷ L, prismatic columns × L), the damping
  ``λ = a·E + b``, the step by the smaller Cholesky system (m×m when n ≥ m), the one-pass active
  set on the joint limits with the 2π wrap, the stall test, the deadline (no iteration starts
  after it; ``CLOCK_MONOTONIC``, the clock of ``perf_counter_ns``, so the caller passes the
  target's deadline), and the target loop (initial guess, then the restarts; a converged answer
  wrapped by 2π into the limits, else rejected, as in ``solve_target``).  When a Cholesky
  factorisation fails the numpy path would take a least-squares step; the C code then hands
  the whole target back to the numpy path (same iterates up to there), so the algorithm is
  identical in every case.
  ``c = [a, b, tol_p², tol_o², combined, L, stall, active]`` (lm.py ``LmConfig.vector``).
* The C file is compiled once per machine ``-O2 -shared -fPIC`` into the suite's codegen
  cache (the engine's compiler, probe and cache, problems/codegen.py; ``TRAJBENCH_NO_CODEGEN=1``
  makes the backend unavailable), loaded with ctypes and called once per target with
  preallocated arrays (no casadi call in the timed solve).
"""

from __future__ import annotations

import ctypes
import time
from pathlib import Path

import numpy as np

from problems import codegen as _cg
from problems.kinematics import sx_log3  # pinocchio's log3 as casadi SX (one copy)

BACKEND = "casadi:codegen"
CFLAGS = ("-O2", "-shared", "-fPIC")
#: bump when the generated source's meaning changes (it is also in the hash via the source)
VERSION = 3
_EPS = float(np.finfo(float).eps)
_PREC2 = _EPS ** (1.0 / 3.0)  # pinocchio TaylorSeriesExpansion<double>::precision<2>()

_LIBS: dict[str, CompiledLM] = {}


# ============================================================================ compiler

#: the compiler, its probe and the cache are the engine's (problems/codegen.py), shared with
#: the min_time collocation
compiler, cache_dir, probe = _cg.compiler, _cg.cache_dir, _cg.probe


# ============================================================================ symbolic step


def kin_function(robot, planar: bool, name: str = "tb_kinematics"):
    """casadi SX Function ``(q, P) -> (e, J)``: the pose error and the Jacobian's task rows
    (module doc)."""
    import casadi as ca

    n = robot.n
    q = ca.SX.sym("q", n)
    P = ca.SX.sym("P", 12)
    T = robot.casadi_fk()(q)
    J = robot.casadi_jacobian()(q)
    Rd = ca.reshape(P[3:], 3, 3).T  # row-major
    e = ca.vertcat(P[:3] - T[:3, 3], sx_log3(Rd @ T[:3, :3].T))
    if planar:
        rows = [0, 1, 5]
        e, J = e[rows], J[rows, :]
    return ca.Function(name, [q, P], [e, J], ["q", "P"], ["e", "J"], {"cse": True})


_WRAPPER = r"""
/* ---- trajbench: the LM attempt and target loops around casadi's kinematics (ik/codegen.py),
   line for line the numpy path of problems/ik/targets/lm.py ---- */
#include <math.h>
#include <time.h>
#define TB_N {n}
#define TB_M {m}
#define TB_NP {npos}
#define TB_HIST 64
#define TB_J(J, i, j) (J)[(i) + TB_M * (j)] /* casadi's dense output: column-major */
static long long tb_now_ns(void) {{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}}
static int tb_kin(const double* q, const double* P, double* e, double* J) {{
  const casadi_real* arg[{sz_arg}]; casadi_real* res[{sz_res}];
  casadi_int iw[{sz_iw} + 1]; casadi_real w[{sz_w} + 1];
  arg[0] = q; arg[1] = P; res[0] = e; res[1] = J;
  return {name}(arg, res, iw, w, 0);
}}
static void tb_pose(const double* T, double* P) {{
  int i, j;
  for (i = 0; i < 3; ++i) P[i] = T[4 * i + 3];
  for (i = 0; i < 3; ++i) for (j = 0; j < 3; ++j) P[3 + 3 * i + j] = T[4 * i + j];
}}
/* Solve A x = b (s×s, symmetric positive definite, row-major) by Cholesky A = L Lᵀ in place;
   0 when A is not positive definite. */
static int tb_chol_solve(double* A, double* b, int s) {{
  int i, j, k;
  double t;
  for (j = 0; j < s; ++j) {{
    t = A[j * s + j];
    for (k = 0; k < j; ++k) t -= A[j * s + k] * A[j * s + k];
    if (!(t > 0.0)) return 0;
    A[j * s + j] = sqrt(t);
    for (i = j + 1; i < s; ++i) {{
      t = A[i * s + j];
      for (k = 0; k < j; ++k) t -= A[i * s + k] * A[j * s + k];
      A[i * s + j] = t / A[j * s + j];
    }}
  }}
  for (i = 0; i < s; ++i) {{
    t = b[i];
    for (k = 0; k < i; ++k) t -= A[i * s + k] * b[k];
    b[i] = t / A[i * s + i];
  }}
  for (i = s - 1; i >= 0; --i) {{
    t = b[i];
    for (k = i + 1; k < s; ++k) t -= A[k * s + i] * b[k];
    b[i] = t / A[i * s + i];
  }}
  return 1;
}}
/* u = (JᵀJ + λ1)⁻¹ Jᵀ r with J's columns scaled by keep (0 or 1), by the smaller system:
   Jᵀ (J Jᵀ + λ1)⁻¹ r when n ≥ m (lm.py lm_solve); 0 when the factorisation fails. */
static int tb_solve(const double* J, const double* r, double lam, const double* keep,
                    double* u) {{
  int i, j, k;
  double t;
#if TB_N >= TB_M
  double A[TB_M * TB_M], x[TB_M];
  for (i = 0; i < TB_M; ++i) {{
    for (j = 0; j <= i; ++j) {{
      t = 0.0;
      for (k = 0; k < TB_N; ++k) t += keep[k] * TB_J(J, i, k) * TB_J(J, j, k);
      A[i * TB_M + j] = A[j * TB_M + i] = t;
    }}
    A[i * TB_M + i] += lam;
    x[i] = r[i];
  }}
  if (!tb_chol_solve(A, x, TB_M)) return 0;
  for (k = 0; k < TB_N; ++k) {{
    t = 0.0;
    for (i = 0; i < TB_M; ++i) t += TB_J(J, i, k) * x[i];
    u[k] = keep[k] * t;
  }}
#else
  double A[TB_N * TB_N];
  for (i = 0; i < TB_N; ++i) {{
    for (j = 0; j <= i; ++j) {{
      t = 0.0;
      for (k = 0; k < TB_M; ++k) t += TB_J(J, k, i) * TB_J(J, k, j);
      A[i * TB_N + j] = A[j * TB_N + i] = keep[i] * keep[j] * t;
    }}
    A[i * TB_N + i] += lam;
    t = 0.0;
    for (k = 0; k < TB_M; ++k) t += TB_J(J, k, i) * r[k];
    u[i] = keep[i] * t;
  }}
  if (!tb_chol_solve(A, u, TB_N)) return 0;
#endif
  return 1;
}}
static void tb_wrap(double* q, const double* qmin, const double* qmax, const double* rev) {{
  const double two_pi = 6.283185307179586;
  int i;
  for (i = 0; i < TB_N; ++i)
    if (rev[i] != 0.0 && (q[i] < qmin[i] || q[i] > qmax[i])) {{
      double k = ceil((qmin[i] - q[i]) / two_pi), cc = q[i] + k * two_pi;
      if (cc <= qmax[i]) q[i] = cc;
    }}
}}
/* One attempt: 1 converged, 0 not (q_out: last iterate, or the start after a non-finite
   step), 2 a Cholesky factorisation failed (the numpy path would take a least-squares step). */
static int tb_attempt_p(const double* P, const double* qs, const double* c, int max_iter,
                        const double* qmin, const double* qmax, const double* rev,
                        long long deadline, double* q_out, int* its) {{
  const double a = c[0], b = c[1], tp2 = c[2], tr2 = c[3], L = c[5];
  const double tmin2 = tp2 < tr2 ? tp2 : tr2;
  const int combined = c[4] != 0.0, stall = (int)c[6], active = c[7] != 0.0;
  double q[TB_N], qn[TB_N], d[TB_N], u[TB_N], s[TB_N], keep[TB_N], ones[TB_N], fixed[TB_N];
  double e[TB_M], w[TB_M], ew[TB_M], r[TB_M], J[TB_M * TB_N], Jw[TB_M * TB_N], hist[TB_HIST];
  double E, lam, t;
  int it, i, j, out, conv;
  for (i = 0; i < TB_M; ++i) w[i] = i < TB_NP ? 1.0 / L : 1.0;
  for (j = 0; j < TB_N; ++j) {{ s[j] = rev[j] != 0.0 ? 1.0 : L; ones[j] = 1.0; q[j] = qs[j]; }}
  for (it = 0; it <= max_iter; ++it) {{
    tb_kin(q, P, e, J);
    if (combined) {{
      t = 0.0;
      for (i = 0; i < TB_M; ++i) t += e[i] * e[i];
      conv = t < tmin2;
    }} else {{
      double sp = 0.0, so = 0.0;
      for (i = 0; i < TB_M; ++i) {{ if (i < TB_NP) sp += e[i] * e[i]; else so += e[i] * e[i]; }}
      conv = sp <= tp2 && so <= tr2;
    }}
    if (conv) {{ for (j = 0; j < TB_N; ++j) q_out[j] = q[j]; *its = it; return 1; }}
    if (it == max_iter || (deadline && tb_now_ns() >= deadline)) {{
      for (j = 0; j < TB_N; ++j) q_out[j] = q[j];
      *its = it;
      return 0;
    }}
    E = 0.0;
    for (i = 0; i < TB_M; ++i) {{
      ew[i] = e[i] * w[i];
      E += ew[i] * ew[i];
      for (j = 0; j < TB_N; ++j) TB_J(Jw, i, j) = TB_J(J, i, j) * w[i] * s[j];
    }}
    E *= 0.5;
    if (stall) {{
      if (it >= stall && E > 0.5 * hist[it % stall]) {{
        for (j = 0; j < TB_N; ++j) q_out[j] = q[j];
        *its = it;
        return 0;
      }}
      hist[it % stall] = E;
    }}
    lam = a * E + b;
    if (!tb_solve(Jw, ew, lam, ones, u)) {{ for (j = 0; j < TB_N; ++j) q_out[j] = q[j]; *its = it; return 2; }}
    for (j = 0; j < TB_N; ++j) d[j] = s[j] * u[j];
    if (active) {{
      for (j = 0; j < TB_N; ++j) qn[j] = q[j] + d[j];
      tb_wrap(qn, qmin, qmax, rev);
      out = 0;
      for (j = 0; j < TB_N; ++j) {{
        int o = qn[j] < qmin[j] || qn[j] > qmax[j];
        keep[j] = o ? 0.0 : 1.0;
        fixed[j] = o ? fmin(fmax(q[j] + d[j], qmin[j]), qmax[j]) - q[j] : 0.0;
        out |= o;
      }}
      if (out) {{
        for (i = 0; i < TB_M; ++i) {{
          t = 0.0;
          for (j = 0; j < TB_N; ++j) t += TB_J(Jw, i, j) * (fixed[j] / s[j]);
          r[i] = ew[i] - t;
        }}
        if (!tb_solve(Jw, r, lam, keep, u)) {{ for (j = 0; j < TB_N; ++j) q_out[j] = q[j]; *its = it; return 2; }}
        for (j = 0; j < TB_N; ++j) qn[j] = q[j] + (keep[j] != 0.0 ? s[j] * u[j] : fixed[j]);
        tb_wrap(qn, qmin, qmax, rev);
      }}
      for (j = 0; j < TB_N; ++j) qn[j] = fmin(fmax(qn[j], qmin[j]), qmax[j]);
    }} else {{
      for (j = 0; j < TB_N; ++j) qn[j] = q[j] + d[j];
    }}
    for (j = 0; j < TB_N; ++j) if (!isfinite(qn[j])) break;
    if (j < TB_N) {{ for (j = 0; j < TB_N; ++j) q_out[j] = qs[j]; *its = it + 1; return 0; }}
    for (j = 0; j < TB_N; ++j) q[j] = qn[j];
  }}
  for (j = 0; j < TB_N; ++j) q_out[j] = q[j]; /* not reached: the loop returns at max_iter */
  *its = max_iter;
  return 0;
}}
/* deadline_ns: > 0 an absolute CLOCK_MONOTONIC time; < 0 minus a budget from now; 0 none. */
static long long tb_deadline(long long deadline_ns) {{
  return deadline_ns < 0 ? tb_now_ns() - deadline_ns : deadline_ns;
}}
CASADI_SYMBOL_EXPORT int tb_attempt(const double* T, const double* qs, const double* c,
                                    int max_iter, const double* qmin, const double* qmax,
                                    const double* rev, long long deadline_ns, double* q_out,
                                    int* its) {{
  double P[12];
  tb_pose(T, P);
  return tb_attempt_p(P, qs, c, max_iter, qmin, qmax, rev, tb_deadline(deadline_ns), q_out,
                      its);
}}
/* info = [iterations summed, restarts used, converged inside the limits]; returns 2 when a
   Cholesky factorisation failed (the caller solves this target with the numpy path).
   No restart, and no iteration, starts once the deadline has passed. */
CASADI_SYMBOL_EXPORT int tb_target(const double* T, const double* q0, const double* qr, int R,
                                   const double* c, int max_iter, const double* qmin,
                                   const double* qmax, const double* rev, double* q_out,
                                   int* info, long long deadline_ns) {{
  const long long deadline = tb_deadline(deadline_ns);
  double P[12], q[TB_N];
  int a = 0, ok = 0, its = 0, k, st, i;
  tb_pose(T, P);
  for (;;) {{
    st = tb_attempt_p(P, a == 0 ? q0 : qr + (a - 1) * TB_N, c, max_iter, qmin, qmax, rev,
                      deadline, q, &k);
    if (st == 2) return 2;
    its += k;
    if (st == 1) {{
      int inside = 1;
      tb_wrap(q, qmin, qmax, rev);
      for (i = 0; i < TB_N; ++i)
        if (!(q[i] >= qmin[i] && q[i] <= qmax[i])) inside = 0;
      if (inside) {{ ok = 1; break; }}
    }}
    if (a >= R || (deadline && tb_now_ns() >= deadline)) break;
    ++a;
  }}
  for (i = 0; i < TB_N; ++i) q_out[i] = q[i];
  info[0] = its; info[1] = a; info[2] = ok;
  return 0;
}}
"""


def generate_source(robot, planar: bool) -> str:
    """The whole C file: casadi's generated step function + our loops."""
    import casadi as ca

    f = kin_function(robot, planar)
    cg = ca.CodeGenerator(
        "tb_lm",
        {
            "with_header": False,
            "main": False,
            "mex": False,
            "casadi_real": "double",
            "casadi_int": "long long int",
        },
    )
    cg.add(f)
    src = cg.dump()
    src += _WRAPPER.format(
        n=robot.n,
        m=3 if planar else 6,
        npos=2 if planar else 3,
        name=f.name(),
        sz_arg=f.sz_arg(),
        sz_res=f.sz_res(),
        sz_iw=f.sz_iw(),
        sz_w=f.sz_w(),
    )
    return f"/* trajbench ik_codegen v{VERSION}, robot {robot.name} */\n" + src


def compile_library(src: str) -> Path:
    """Path of the compiled .so for this source (compiled now unless already cached)."""
    return _cg.compile_library(src, CFLAGS)


class CompiledLM:
    """ctypes handle on one robot's compiled LM (attempt and target entries).  ``gen_time_s``
    (casadi: symbolic kinematics, CSE, C source) and ``compile_time_s`` (the C compiler, ~0
    when the .so was in the cache: ``cached``) are what getting this library cost, in seconds.
    ``same_clock``: ``perf_counter_ns`` reads CLOCK_MONOTONIC, the C loop's clock, so a
    caller's absolute deadline means the same instant there."""

    def __init__(self, robot, planar: bool):
        self.robot, self.planar, self.n = robot, planar, robot.n
        t0 = time.perf_counter()
        src = generate_source(robot, planar)
        t1 = time.perf_counter()
        d = _cg.cache_dir()
        before = set(d.glob("*.so")) if d.is_dir() else set()
        self.path = compile_library(src)
        self.cached = self.path in before
        lib = ctypes.CDLL(str(self.path))
        self.gen_time_s, self.compile_time_s = t1 - t0, time.perf_counter() - t1
        vp, ci, ll = ctypes.c_void_p, ctypes.c_int, ctypes.c_longlong
        self._attempt = lib.tb_attempt
        self._attempt.argtypes = [vp, vp, vp, ci, vp, vp, vp, ll, vp, vp]
        self._attempt.restype = ci
        self._target = lib.tb_target
        self._target.argtypes = [vp, vp, vp, ci, vp, ci, vp, vp, vp, vp, vp, ll]
        self._target.restype = ci
        self.lib = lib
        impl = time.get_clock_info("perf_counter").implementation
        self.same_clock = impl == "clock_gettime(CLOCK_MONOTONIC)"

    def attempt(self, Td, q_start, c, max_iter, revolute, deadline_ns: int = 0):
        """(q, status, iterations) of one attempt with ``c`` = lm.py ``LmConfig.vector``:
        status 1 converged, 0 not, 2 a Cholesky factorisation failed."""
        r = self.robot
        T = np.ascontiguousarray(Td, float)
        qs = np.ascontiguousarray(q_start, float)
        cc = np.ascontiguousarray(c, float)
        lo = np.ascontiguousarray(r.q_min, float)
        hi = np.ascontiguousarray(r.q_max, float)
        rev = np.ascontiguousarray(revolute, float)
        q = np.empty(self.n)
        its = np.zeros(1, np.intc)
        st = self._attempt(
            T.ctypes.data,
            qs.ctypes.data,
            cc.ctypes.data,
            int(max_iter),
            lo.ctypes.data,
            hi.ctypes.data,
            rev.ctypes.data,
            int(deadline_ns),
            q.ctypes.data,
            its.ctypes.data,
        )
        return q, int(st), int(its[0])


def load(robot, planar: bool) -> CompiledLM:
    """The compiled LM of ``robot`` (generated, compiled or loaded from the cache once per
    process)."""
    key = f"{robot.name}:{planar}:{id(robot.model)}"
    if key not in _LIBS:
        _LIBS[key] = CompiledLM(robot, planar)
    return _LIBS[key]
