"""The self-motion explorer of ``qp_tube``: a per-step look beyond the local maximum of w.

A per-step gradient method climbs w along the self-motion (the task's null space) to the
nearest local maximum and stays on that ridge: a start that is a local maximum of w along the
self-motion — a symmetric default start is one — or a ridge lower than another one further
along the self-motion is a trap that no gain escapes (issue 24). The explorer looks along the
self-motion of the arm's current task point a few probe samples per control step (the
samples of one step are part of that step's time) and, when a better ridge pays for the way
there, sends the arm across.

One *cycle* of the explorer, from the arm's configuration q_a at the cycle's start:

1. **climb**: projected gradient ascent of w along the self-motion from q_a (steps of length
   δ, each followed by a Newton correction onto the task point, joints held at a limit the
   gradient pushes through) until w stops growing: w_ref, the ridge the arm reaches by
   itself;
2. **sweep ±**: from q_a along ±u, u a column of the null projector 1 − J⁺J at q_a (joint
   j = cycle mod n, the next one where it vanishes), following the self-motion with steps δ
   (the direction re-projected at every sample, so the sweep follows the curve, not the
   tangent), until a joint inside MARGIN of a limit moves further towards it, w falls below WFLOOR × its
   start, the task error of a sample exceeds ETOL (a share of the reach, or of a radian), or
   the sweep's length
   reaches LMAX. Each sweep keeps its best sample *after* its first local maximum (what the
   climb cannot reach) with its distance s, the time τ the slowest joint needs to get there
   at its speed limit, and the mean w of the samples before it (the valley);
3. **climb from the best** of both sweeps, when it beats w_ref by GAIN_MIN: w_cand, the
   ridge there;
4. **decide**: go when the gain G = (w_valley − w_ref) min(τ', T_rem) + (w_goal − w_ref)
   (T_rem − τ')₊ exceeds GAIN_MIN × w_ref T_rem and w_goal > (1 + GAIN_MIN) w_ref, with w_goal = max(w_cand, best sample), τ' = TAU × τ
   and T_rem the path's remaining time: the w gained (or lost) on the way and over the rest
   of the path against staying on the arm's own ridge.

A *transit* replaces the step QP's linear term −k_w∇w by −k_t ẑ, ẑ the sweep's direction
re-projected into the null space at every step (so the arm follows the self-motion the sweep
took), k_t = KT × max_i(q̇max_i / scale_i): the QP's bounds saturate it, the tracking tube and
the limits stay hard. It ends when the arm has covered the sweep's distance to the best
sample, after 2τ' + 10 steps, when a joint inside the margin moves towards its limit, when w falls below WFLOOR ×
its value at the transit's start, or when the step QP is infeasible (the step is then solved
again as a climb); the climb then takes the arm up the new ridge.

Lengths are measured joint by joint relative to the joint's range: ‖v‖ = max_i |v_i| /
scale_i, scale_i = min(range_i, 2π) / 2π (1 for a joint that turns fully; a prismatic torso
of 0.35 m moves 0.35/2π m per unit): the explorer's constants are shares of the joint ranges,
the same on every robot. PROBES samples per step are derived from the share of the path's
duration a cycle may take (``explore``), so a coarse control period does more samples per
step.

The compiled kernel (tube_kernel.py) runs this in C inside the step; :class:`Explorer` is the
same algorithm in numpy for the pinocchio kernel (the reference: both give the same
trajectory).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: step of the climbs and sweeps (share of a full turn of each joint's scale)
DELTA = 0.15
#: longest sweep (the same measure): a full turn of the joint that moves most
LMAX = 2 * math.pi
#: sweeps and transits stay inside the joint ranges shrunk by this share at both ends
MARGIN = 0.02
#: a sweep or transit stops where w falls below this share of its start
WFLOOR = 0.5
#: climb steps at most
CLIMB_MAX = 20
#: the transit time is taken as TAU × the slowest joint's time at its speed limit
TAU = 1.2
#: a better ridge counts when it beats the arm's by this share
GAIN_MIN = 0.02
#: the transit's pull, in units of the largest joint speed limit per scale
KT = 10.0
#: a sweep sample has lost the self-motion when a task row's error exceeds this share of
#: the robot's reach (position rows) or of a radian (orientation rows)
ETOL = 0.05


def cycle_samples() -> int:
    """The largest number of probe samples of one cycle (two climbs, two sweeps)."""
    return 2 * CLIMB_MAX + 2 * (int(LMAX / DELTA) + 2)


@dataclass(frozen=True)
class ExploreSettings:
    """The explorer of one run (module doc): on or off, samples per step, the constants and
    the instance's joint scales and margin box."""

    on: bool
    probes: int
    scale: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    eref: np.ndarray
    kt: float
    steps: int

    def constants(self) -> list[float]:
        """The setup numbers of the compiled explorer (tube_kernel.py, tb_ex_setup)."""
        return [
            1.0 if self.on else 0.0,
            float(self.probes),
            DELTA,
            LMAX,
            WFLOOR,
            float(CLIMB_MAX),
            TAU,
            GAIN_MIN,
            self.kt,
            ETOL,
            float(self.steps),
        ]


def explore_settings(inst, share: float) -> ExploreSettings:
    """The explorer of an instance: a cycle takes at most ``share`` of the path's duration
    (0: off), so PROBES = ⌈cycle_samples / (share × steps)⌉ samples per step."""
    steps = inst.path.steps
    span = np.asarray(inst.q_max - inst.q_min, float)
    scale = np.minimum(span, 2 * math.pi) / (2 * math.pi)
    probes = 0 if not share > 0.0 else max(1, math.ceil(cycle_samples() / (share * steps)))
    reach = inst.robot.reach
    return ExploreSettings(
        on=share > 0.0,
        probes=probes,
        scale=scale,
        lo=inst.q_min + MARGIN * span,
        hi=inst.q_max - MARGIN * span,
        eref=np.array([reach if i < 3 else 1.0 for i in inst.rows]),
        kt=KT * float(np.max(inst.qd_max / scale)),
        steps=steps,
    )


# ------------------------------------------------------------------ the reference in numpy

IDLE, CLIMB_ARM, SWEEP_P, SWEEP_M, CLIMB_BEST = range(5)


def _pinv(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Aᵀ (A Aᵀ)⁻¹ b."""
    return A.T @ np.linalg.solve(A @ A.T, b)


def _null(A: np.ndarray, u: np.ndarray) -> np.ndarray:
    """u − Aᵀ (A Aᵀ)⁻¹ A u: u's part in the null space of A."""
    return u - _pinv(A, A @ u)


class Explorer:
    """The explorer and the transit of the module doc in numpy, step for step the compiled
    code's (tube_kernel.py): ``probe(q, k) -> (e, J_r, ∇w, w)`` or None where J_r loses
    rank; ``arm`` the run's buffers (Q, targets, the arm's J_r and w of the current build)."""

    def __init__(self, settings: ExploreSettings, inst, qd_max: np.ndarray, probe) -> None:
        self.s, self.probe = settings, probe
        self.n = inst.robot.n
        self.q_min, self.q_max, self.qd = inst.q_min, inst.q_max, np.asarray(qd_max, float)
        self.dt = inst.dt
        self.stats = np.zeros(8)
        self.reset()

    def reset(self) -> None:
        self.phase, self.cycle, self.transit = IDLE, 0, False
        self.stats[:] = 0.0

    def _norm(self, v: np.ndarray) -> float:
        return float(np.max(np.abs(v) / self.s.scale))

    def _free(self, q: np.ndarray, z: np.ndarray) -> bool:
        """q may move along z: inside the limits, no joint in the margin zone moving out."""
        if np.any(q < self.q_min) or np.any(q > self.q_max):
            return False
        return not bool(np.any((q < self.s.lo) & (z < 0.0)) or np.any((q > self.s.hi) & (z > 0.0)))

    def _eval(self, q: np.ndarray, k: int):
        self.stats[2] += 1
        return self.probe(q, k)

    # ---------------------------------------------------------------- transit (build, advance)
    def build(self, k: int, q: np.ndarray, A: np.ndarray, w: float, f: np.ndarray) -> None:
        """In the step's build: replace f by the transit's pull, or end the transit."""
        if not self.transit:
            return
        z = _null(A, self.tr_z)
        nz = self._norm(z)
        if (
            not nz > 1e-12
            or k > self.tr_end
            or self.tr_s >= self.tr_sgoal
            or not self._free(q, z)
            or w < WFLOOR * self.tr_w0
        ):
            self.transit = False
            return
        self.tr_z = z / nz
        f[:] = -self.s.kt * self.tr_z

    def advance(self, k: int, v: np.ndarray, q_next: np.ndarray, w_arm: float) -> None:
        """After the step's integration: the transit's progress, then this step's samples."""
        if not self.s.on or k + 1 >= self.s.steps:
            return
        if self.transit:
            self.tr_s += self._norm(v) * self.dt
        for _ in range(self.s.probes):
            self._sample(k, q_next, w_arm)

    def abort(self) -> bool:
        on, self.transit = self.transit, False
        return on

    # ---------------------------------------------------------------- the cycle
    def _sweep_start(self, k: int, sigma: float) -> None:
        if sigma > 0.0:
            ev = self._eval(self.q0, k)
            if ev is None:
                self.phase = IDLE
                return
            A = ev[1]
            best, z = 0.0, None
            for tries in range(self.n):
                j = (self.cycle + tries) % self.n
                z = _null(A, np.eye(self.n)[j])
                best = self._norm(z)
                if best > 1e-3:
                    break
            if not best > 1e-3:
                self.phase = IDLE
                return
            self.u = z / best
        self.q = self.q0.copy()
        self.z = sigma * self.u
        self.dir0 = self.z.copy()
        self.sl, self.cnt, self.asc, self.sumw, self.tauacc, self.sw_w = (
            0.0,
            0,
            True,
            0.0,
            0.0,
            -1.0,
        )
        self.phase = SWEEP_P if sigma > 0.0 else SWEEP_M

    def _decide(self, k: int, w_arm: float) -> None:
        wgoal = max(self.wcand, self.cy[0])
        tau = TAU * self.cy[2]
        trem = (self.s.steps - 1.0 - k) * self.dt
        way, there = min(tau, trem), max(trem - tau, 0.0)
        gain = (self.cy[3] - self.wref) * way + (wgoal - self.wref) * there
        if (
            gain > GAIN_MIN * self.wref * trem
            and wgoal > self.wref * (1.0 + GAIN_MIN)
            and not self.transit
        ):
            self.transit = True
            self.tr_z, self.tr_sgoal, self.tr_s = self.cy[5].copy(), self.cy[1], 0.0
            self.tr_w0, self.tr_end = w_arm, k + 2.0 * tau / self.dt + 10.0
            self.stats[0] += 1

    def _sample(self, k: int, q_next: np.ndarray, w_arm: float) -> None:
        if self.phase == IDLE:
            self.q0, self.q = q_next.copy(), q_next.copy()
            self.phase, self.wprev, self.nclimb = CLIMB_ARM, -1.0, 0
            self.cy = (-1.0, 0.0, 0.0, 0.0, None, None)  # w, s, τ, valley, q, direction
            self.cycle += 1
            self.stats[1] += 1
        ev = self._eval(self.q, k)
        if ev is None:
            self.phase = IDLE
            return
        e, A, g, w = ev
        if self.phase in (CLIMB_ARM, CLIMB_BEST):
            held = ((self.q <= self.q_min) & (g < 0.0)) | ((self.q >= self.q_max) & (g > 0.0))
            z = _null(A, np.where(held, 0.0, g))
            nz = self._norm(z)
            if w <= self.wprev * (1.0 + 1e-9) or not nz > 1e-12 or self.nclimb >= CLIMB_MAX:
                wmax = max(w, self.wprev)
                if self.phase == CLIMB_ARM:
                    self.wref = wmax
                    self._sweep_start(k, 1.0)
                else:
                    self.wcand = wmax
                    self._decide(k, w_arm)
                    self.phase = IDLE
                return
            self.wprev, self.nclimb = w, self.nclimb + 1
            self.q = np.clip(self.q + DELTA * z / nz + _pinv(A, e), self.q_min, self.q_max)
            return
        z = _null(A, self.z)
        nz = self._norm(z)
        if self.cnt == 0:
            self.wstart = w
        emax = float(np.max(np.abs(e) / self.s.eref))
        free = self._free(self.q, z)
        ok = free and nz > 1e-12 and emax < ETOL and w > WFLOOR * self.wstart
        if not ok:
            why = 0 if not free else 1 if not nz > 1e-12 else 2 if not emax < ETOL else 3
            self.stats[3 + why] += 1
        elif not self.sl < LMAX:
            self.stats[7] += 1
        if ok:
            if self.asc and self.cnt > 0 and w < self.wlast:
                self.asc = False
            if not self.asc and w > self.sw_w:
                self.sw = (w, self.sl, self.tauacc, self.sumw / self.cnt, self.q.copy())
                self.sw_w = w
            self.sumw += w
            self.cnt += 1
            self.wlast = w
        if ok and self.sl < LMAX:
            step = DELTA * z / nz
            self.z = z / nz
            self.tauacc += float(np.max(np.abs(step) / self.qd))
            self.q = self.q + step + _pinv(A, e)
            self.sl += DELTA
            return
        if self.sw_w > self.cy[0]:
            self.cy = (*self.sw, self.dir0.copy())
        if self.phase == SWEEP_P:
            self._sweep_start(k, -1.0)
        elif self.cy[0] > self.wref * (1.0 + GAIN_MIN):
            self.q = self.cy[4].copy()
            self.phase, self.wprev, self.nclimb = CLIMB_BEST, -1.0, 0
        else:
            self.phase = IDLE
