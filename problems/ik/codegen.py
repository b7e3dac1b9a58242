"""Compiled backend ``casadi:codegen`` of the ``ik_targets`` method ``lm``: the SAME
Levenberg–Marquardt algorithm as the numpy path (problems/ik/targets/newton.py), as C.

* One LM step is a casadi SX function built from the robot's symbolic kinematics
  (``robot.casadi_fk()``, ``robot.casadi_jacobian()``, common subexpressions eliminated):
  ``step(q, P, c) -> (q_next, flags)`` with the target ``P = [p_d; R_d row-major]`` and
  ``c = [a, b, tol_pos², tol_rot², combined]`` (combined ≠ 0: the stop test
  ``‖e‖² < min(tol_pos², tol_rot²)`` instead of per component).  Pose error ``e = [p_d − p; log3(R_d Rᵀ)]`` with
  ``log3`` written branch for branch as pinocchio's (renormalisation, Taylor expansion near 0,
  the θ ≈ π branch), planar arms on rows (x, y, ω_z); damping ``λ = a·E + b`` with
  ``E = ½ eᵀe`` (Chan: a = k, b = 0; Wampler: a = 0, b = k; Sugihara: a = 1, b = k);
  ``δ = Jᵀ (J Jᵀ + λ1)⁻¹ e`` by an unrolled Cholesky factorisation (as LAPACK ``dposv`` in
  the numpy path).  ``flags = [converged(q), Cholesky succeeded and λ > 0]``.
* ~40 lines of our own C around it: the attempt loop (tolerance checked before each step,
  at most ``max_iter`` steps, a non-finite iterate gives up and returns the start, as in
  ``iterative_attempt``) and the target loop (initial guess, then the restarts; a converged
  answer is wrapped by 2π into the limits, else rejected, as in ``run_targets``; no restart
  starts once the target's time budget is spent, ``CLOCK_MONOTONIC``).  When the
  Cholesky factorisation fails the numpy path would take a least-squares step; the C code
  then hands the whole target back to the numpy path (same iterates up to there), so the
  algorithm is identical in every case.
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
VERSION = 2
_EPS = float(np.finfo(float).eps)
_PREC2 = _EPS ** (1.0 / 3.0)  # pinocchio TaylorSeriesExpansion<double>::precision<2>()

_LIBS: dict[str, "CompiledLM"] = {}


# ============================================================================ compiler

#: the compiler, its probe and the cache are the engine's (problems/codegen.py), shared with
#: the min_time collocation
compiler, cache_dir, probe = _cg.compiler, _cg.cache_dir, _cg.probe


# ============================================================================ symbolic step


def step_function(robot, planar: bool, name: str = "tb_lmstep"):
    """casadi SX Function ``(q, P, c) -> (q_next, flags)`` of one LM step (module doc)."""
    import casadi as ca

    n = robot.n
    q = ca.SX.sym("q", n)
    P = ca.SX.sym("P", 12)
    c = ca.SX.sym("c", 5)
    T = robot.casadi_fk()(q)
    J = robot.casadi_jacobian()(q)
    Rd = ca.reshape(P[3:], 3, 3).T  # row-major
    ep = P[:3] - T[:3, 3]
    eo = sx_log3(Rd @ T[:3, :3].T)
    e = ca.vertcat(ep, eo)
    if planar:
        rows = [0, 1, 5]
        ee, JJ = e[rows], J[rows, :]
        per = ca.logic_and(ee[0] * ee[0] + ee[1] * ee[1] <= c[2], ee[2] * ee[2] <= c[3])
    else:
        ee, JJ = e, J
        per = ca.logic_and(ca.dot(ep, ep) <= c[2], ca.dot(eo, eo) <= c[3])
    conv = ca.if_else(c[4] != 0.0, ca.dot(ee, ee) < ca.fmin(c[2], c[3]), per)
    m = ee.shape[0]
    E = 0.5 * ca.dot(ee, ee)
    lam = c[0] * E + c[1]
    M = JJ @ JJ.T + lam * ca.SX.eye(m)
    # Cholesky M = L Lᵀ, then L y = e, Lᵀ x = y
    L = [[None] * m for _ in range(m)]
    ok = lam > 0.0
    for j in range(m):
        s = M[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        ok = ca.logic_and(ok, s > 0.0)
        L[j][j] = ca.sqrt(s)
        for i in range(j + 1, m):
            t = M[i, j]
            for k in range(j):
                t = t - L[i][k] * L[j][k]
            L[i][j] = t / L[j][j]
    y = [None] * m
    for i in range(m):
        t = ee[i]
        for k in range(i):
            t = t - L[i][k] * y[k]
        y[i] = t / L[i][i]
    x = [None] * m
    for i in reversed(range(m)):
        t = y[i]
        for k in range(i + 1, m):
            t = t - L[k][i] * x[k]
        x[i] = t / L[i][i]
    d = JJ.T @ ca.vertcat(*x)
    flags = ca.vertcat(ca.if_else(conv, 1.0, 0.0), ca.if_else(ok, 1.0, 0.0))
    return ca.Function(
        name, [q, P, c], [q + d, flags], ["q", "P", "c"], ["q_next", "flags"], {"cse": True}
    )


_WRAPPER = r"""
/* ---- trajbench: attempt and target loops around the casadi LM step (ik_codegen.py) ---- */
#include <math.h>
#include <time.h>
#define TB_N {n}
static long long tb_now_ns(void) {{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}}
static int tb_step(const double* q, const double* P, const double* c, double* qn, double* fl) {{
  const casadi_real* arg[{sz_arg}]; casadi_real* res[{sz_res}];
  casadi_int iw[{sz_iw} + 1]; casadi_real w[{sz_w} + 1];
  arg[0] = q; arg[1] = P; arg[2] = c; res[0] = qn; res[1] = fl;
  return {name}(arg, res, iw, w, 0);
}}
static void tb_pose(const double* T, double* P) {{
  int i, j;
  for (i = 0; i < 3; ++i) P[i] = T[4 * i + 3];
  for (i = 0; i < 3; ++i) for (j = 0; j < 3; ++j) P[3 + 3 * i + j] = T[4 * i + j];
}}
/* 1 converged, 0 not (q_out: last iterate, or the start after a non-finite step),
   2 Cholesky failed: the numpy path would take a least-squares step here. */
static int tb_attempt_p(const double* P, const double* qs, const double* c, int max_iter,
                        double* q_out, int* its) {{
  double q[TB_N], qn[TB_N], fl[2];
  int it, i;
  for (i = 0; i < TB_N; ++i) q[i] = qs[i];
  for (it = 0; it <= max_iter; ++it) {{
    tb_step(q, P, c, qn, fl);
    if (fl[0] != 0.0) {{ for (i = 0; i < TB_N; ++i) q_out[i] = q[i]; *its = it; return 1; }}
    if (it == max_iter) break;
    if (fl[1] == 0.0) {{ for (i = 0; i < TB_N; ++i) q_out[i] = q[i]; *its = it; return 2; }}
    for (i = 0; i < TB_N; ++i) if (!isfinite(qn[i])) break;
    if (i < TB_N) {{ for (i = 0; i < TB_N; ++i) q_out[i] = qs[i]; *its = it + 1; return 0; }}
    for (i = 0; i < TB_N; ++i) q[i] = qn[i];
  }}
  for (i = 0; i < TB_N; ++i) q_out[i] = q[i];
  *its = max_iter;
  return 0;
}}
CASADI_SYMBOL_EXPORT int tb_attempt(const double* T, const double* qs, const double* c,
                                    int max_iter, double* q_out, int* its) {{
  double P[12];
  tb_pose(T, P);
  return tb_attempt_p(P, qs, c, max_iter, q_out, its);
}}
/* info = [iterations summed, restarts used, converged inside the limits]; returns 2 when a
   Cholesky factorisation failed (the caller solves this target with the numpy path).
   No restart starts once budget_ns (> 0) have passed since the call began. */
CASADI_SYMBOL_EXPORT int tb_target(const double* T, const double* q0, const double* qr, int R,
                                   const double* c, int max_iter, const double* qmin,
                                   const double* qmax, const double* rev, double* q_out,
                                   int* info, long long budget_ns) {{
  const double two_pi = 6.283185307179586;
  const long long deadline = budget_ns > 0 ? tb_now_ns() + budget_ns : 0;
  double P[12], q[TB_N];
  int a = 0, ok = 0, its = 0, k, st, i;
  tb_pose(T, P);
  for (;;) {{
    st = tb_attempt_p(P, a == 0 ? q0 : qr + (a - 1) * TB_N, c, max_iter, q, &k);
    if (st == 2) return 2;
    its += k;
    if (st == 1) {{
      int inside = 1;
      for (i = 0; i < TB_N; ++i) {{
        if (rev[i] != 0.0 && (q[i] < qmin[i] || q[i] > qmax[i])) {{
          double m = ceil((qmin[i] - q[i]) / two_pi), cc = q[i] + m * two_pi;
          if (cc <= qmax[i]) q[i] = cc;
        }}
        if (!(q[i] >= qmin[i] && q[i] <= qmax[i])) inside = 0;
      }}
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

    f = step_function(robot, planar)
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
    (casadi: symbolic step, CSE, C source) and ``compile_time_s`` (the C compiler, ~0 when
    the .so was in the cache: ``cached``) are what getting this library cost, in seconds."""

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
        vp, ci = ctypes.c_void_p, ctypes.c_int
        self._attempt = lib.tb_attempt
        self._attempt.argtypes = [vp, vp, vp, ci, vp, vp]
        self._attempt.restype = ci
        self._target = lib.tb_target
        self._target.argtypes = [vp, vp, vp, ci, vp, ci, vp, vp, vp, vp, vp, ctypes.c_longlong]
        self._target.restype = ci
        self.lib = lib

    def attempt(self, Td, q_start, c, max_iter):
        """(q, status, iterations): status 1 converged, 0 not, 2 Cholesky failed."""
        T = np.ascontiguousarray(Td, float)
        qs = np.ascontiguousarray(q_start, float)
        cc = np.zeros(5)
        cc[: len(c)] = c  # [a, b, tol_p², tol_r²(, combined = 0)]
        q = np.empty(self.n)
        its = np.zeros(1, np.intc)
        st = self._attempt(
            T.ctypes.data,
            qs.ctypes.data,
            cc.ctypes.data,
            int(max_iter),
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
