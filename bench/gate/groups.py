"""Effects of whole groups of cases on a timing: a backend, a method, a family, a backend in one
family, an instance (docs/gate.md, "Groups first").

Each matched case's log ratio r_k (new over base) is modelled as

    r_k = d + Σ_f u_f,g_f(k) + e_k

with d the run drift, u the effect of each group the case belongs to (one per factor of
:data:`FACTORS`) and e_k the case's own residual. The effects are fixed, each measured beyond the drift and
the coarser factors: the model is fitted by backfitting (Hastie & Tibshirani's algorithm for
additive models), factor by factor from the coarsest, each group's effect the Huber
M-estimate of location (Huber's ψ, as statsmodels' ``HuberT``, the scale fixed at the run's
robust scale) of its cases' current residuals, until the effects stop moving. Coarser first means
that what a backend and the methods only it runs share is the backend's, what a backend
shows in every family is the backend's and not its backend × family groups'. Each row is
divided by its case's noise scale, so a µs solve that scatters by 20 % weighs less than a
steady one, and a single case that moved on its own barely moves its groups (Huber). A group with fewer than :data:`MIN_GROUP_CASES` cases is not fitted; groups
with the same cases are one (named by the coarser factor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: factors in order from the coarsest; a group whose cases equal an earlier one's is that one
FACTORS = ("family", "backend", "method", "backend × family", "instance")
MIN_GROUP_CASES = 5  # fewer cases: not fitted as a group (their cases stand alone)
HUBER_T = 1.345  # Huber's tuning constant: 95 % efficiency at the normal


@dataclass(frozen=True)
class Group:
    """A set of matched cases that share one level of a factor."""

    factor: str
    label: str  # "qpsolvers:daqp", "synthesis · qp_ls", ...
    key: tuple  # the five case-key columns, "*" where the group spans every value
    cases: tuple  # member case keys, sorted
    parents: tuple = ()  # labels of the constraint sets it belongs to ("" the whole run)

    @property
    def name(self) -> str:
        return f"{self.factor} {self.label}"


def _method_base(label: str) -> str:
    """A method label without its parameters: ``qp_ls(orientation=auto)`` → ``qp_ls`` (the
    same code, so the same group)."""
    return label.split("(", 1)[0]


def _level(factor: str, k: tuple) -> tuple[str, tuple, tuple]:
    """(label, wildcard key, constraint sets) of case ``k`` (family, instance, method,
    backend, settings) in ``factor``."""
    fam, inst, meth, be, _ = k
    if factor == "family":
        return fam, (fam, "*", "*", "*", "*"), ("",)
    if factor == "backend":
        return be, ("*", "*", "*", be, "*"), ("",)
    if factor == "method":
        m = _method_base(meth)
        return f"{fam} · {m}", (fam, "*", m, "*", "*"), (f"family {fam}",)
    if factor == "backend × family":
        return f"{be} × {fam}", (fam, "*", "*", be, "*"), (f"family {fam}", f"backend {be}")
    if factor == "instance":
        return f"{fam} · {inst}", (fam, inst, "*", "*", "*"), (f"family {fam}",)
    raise ValueError(f"unknown factor {factor!r}")


def case_groups(keys, min_cases: int = MIN_GROUP_CASES) -> list[Group]:
    """The groups of ``keys`` with at least ``min_cases`` cases, one per distinct set of
    cases (the coarsest factor names it), none spanning every case (that is the drift)."""
    keys = sorted(set(keys))
    every = tuple(keys)
    out, seen = [], set()
    for factor in FACTORS:
        members: dict = {}
        for k in keys:
            label, wkey, parents = _level(factor, k)
            members.setdefault((label, wkey, parents), []).append(k)
        for (label, wkey, parents), ks in sorted(members.items()):
            cases = tuple(ks)
            if len(cases) < min_cases or cases == every or cases in seen:
                continue
            seen.add(cases)
            out.append(Group(factor, label, wkey, cases, parents))
    return out


@dataclass
class GroupFit:
    """The fitted model: drift, each group's effect and standard error (log), each case's
    sum of group effects and residual."""

    drift: float
    effects: dict = field(default_factory=dict)  # Group -> (effect, standard error)
    fitted: dict = field(default_factory=dict)  # case key -> Σ of its groups' effects
    residual: dict = field(default_factory=dict)  # case key -> r − d − fitted
    scale: float = 1.0  # robust scale of the standardised residuals (≈ 1 when s is right)
    passes: int = 0
    df: float = math.inf  # residual degrees of freedom (cases − fitted effects)


def _centring(groups: list[Group]) -> list[tuple[np.ndarray, int | None]]:
    """The sibling sets that are centred: (indices of ≥ 3 groups of one factor with the
    same first constraint set, index of the parent group or None for the drift)."""
    by_label = {g.name: j for j, g in enumerate(groups)}
    sets: dict = {}
    for j, g in enumerate(groups):
        sets.setdefault((g.factor, g.parents[0] if g.parents else ""), []).append(j)
    out = []
    for (_, parent), js in sets.items():
        if len(js) >= 3:
            out.append((np.array(js, int), by_label.get(parent) if parent else None))
    return out


def _centre(u: np.ndarray, n: np.ndarray) -> float:
    """Huber mean of sibling effects ``u`` weighted by their case counts ``n`` (their scale
    the small-sample MAD; their mean when they agree to 1e-12)."""
    from .robust import mad_sigma

    s = mad_sigma(u)
    if not (math.isfinite(s) and s > 1e-12):
        return float(np.average(u, weights=n))
    mu, _ = huber_location(u, 1.0 / np.sqrt(n / n.mean()), s, float(np.median(u)))
    return mu


def _psi(z: np.ndarray) -> np.ndarray:
    """Huber's ψ: z clipped at ±:data:`HUBER_T` (statsmodels' ``HuberT().psi``)."""
    return np.clip(z, -HUBER_T, HUBER_T)


def huber_location(x, s, scale: float, start: float | None = None) -> tuple[float, float]:
    """(μ, standard error): Huber's M-estimate of the location of ``x`` with per-point scales
    ``s`` and the common ``scale`` fixed (IRLS with Huber's weights ψ(z)/z, as statsmodels'
    ``RLM(..., M=HuberT()).fit(update_scale=False)``; tests/test_noise.py checks it against
    that); the standard error from the M-estimator's sandwich, scale·√Σ(ψ/s)² / Σ(ψ'/s²).
    Written out rather than called: statsmodels' robust package takes seconds to import, and
    a fit calls this some thousand times."""
    x, s = np.asarray(x, float), np.asarray(s, float)
    mu = float(np.median(x)) if start is None else float(start)
    c = max(scale, 1e-12)
    for _ in range(100):
        z = (x - mu) / (c * s)
        az = np.maximum(np.abs(z), 1e-12)
        w = np.where(az <= HUBER_T, 1.0, HUBER_T / az) / s**2
        new = float(np.sum(w * x) / np.sum(w))
        done = abs(new - mu) < 1e-10 * max(1.0, abs(mu))
        mu = new
        if done:
            break
    z = (x - mu) / (c * s)
    num = np.sum((_psi(z) / s) ** 2)
    den = np.sum((np.abs(z) <= HUBER_T) / s**2)
    se = c * math.sqrt(num) / den if den > 0 else math.inf
    return mu, float(se)


def _robust_scale(z) -> float:
    from .robust import robust_sigma

    v = robust_sigma(z)
    return v if math.isfinite(v) and v > 0 else 1.0


def fit(
    r: dict, s: dict | None = None, groups: list[Group] | None = None, drift: float | None = None
) -> GroupFit:
    """Fit the model of the module docstring to ``r`` {case: log ratio}, each row divided by
    ``s`` {case: noise scale} (1 where missing); ``groups``: :func:`case_groups` by default;
    ``drift``: fixed instead of fitted. Fewer than 3 cases: the drift alone (their median)."""
    keys = sorted(k for k, v in r.items() if math.isfinite(v))
    if not keys:
        return GroupFit(0.0 if drift is None else drift)
    y = np.array([r[k] for k in keys])
    sk = np.array([max((s or {}).get(k, 1.0), 1e-6) for k in keys])
    if len(keys) < 3:
        d = float(np.median(y)) if drift is None else drift
        return GroupFit(d, residual={k: float(v - d) for k, v in zip(keys, y)})
    groups = case_groups(keys) if groups is None else groups
    idx = {k: i for i, k in enumerate(keys)}
    members = [np.array([idx[k] for k in g.cases if k in idx], int) for g in groups]
    u = np.zeros(len(groups))
    centring = _centring(groups)
    sizes = np.array([len(m) for m in members], float)
    d = float(np.median(y)) if drift is None else drift
    scale = _robust_scale((y - d) / sk)
    passes = 0
    for passes in range(1, 51):
        total = np.zeros(len(keys))
        for j, m in enumerate(members):
            total[m] += u[j]
        if drift is None:
            d, _ = huber_location(y - total, sk, scale, d)
        old = u.copy()
        for j, m in enumerate(members):  # in FACTORS order: the coarsest first
            total[m] -= u[j]
            u[j], _ = huber_location(y[m] - d - total[m], sk[m], scale, u[j])
            total[m] += u[j]
        # each set of sibling groups centred on their Huber mean (weighted by their cases),
        # which goes to their parent (the drift, the family): one slow backend among many
        # leaves the others and the drift where they were (Huber), and the centre of many
        # groups that drift a little is as steady as their mean (a median moves by their
        # spread over √n: a false "× 0.8" of one backend on noise of the measured size)
        for js, parent in centring:
            c = _centre(u[js], sizes[js])
            u[js] -= c
            if parent is None:
                if drift is None:
                    d += c
            else:
                u[parent] += c
        total = np.zeros(len(keys))
        for j, m in enumerate(members):
            total[m] += u[j]
        scale = _robust_scale((y - d - total) / sk)
        if np.max(np.abs(u - old), initial=0.0) < 1e-6:
            break
    total = np.zeros(len(keys))
    for j, m in enumerate(members):
        total[m] += u[j]
    out = GroupFit(d, scale=scale, passes=passes)
    # standard errors as statsmodels' RLM gives them (its "H1" covariance): the sandwich
    # factor κ = mean ψ² / (mean ψ')² over every case's standardised residual, so a group's
    # error is scale·√(κ / Σ 1/s²) over its cases, on the fit's residual degrees of freedom
    z = (y - d - total) / (scale * sk)
    dpsi = float(np.mean(np.abs(z) <= HUBER_T))
    kappa = float(np.mean(_psi(z) ** 2)) / max(dpsi, 1e-6) ** 2
    n_par = 1 + len(groups)
    kappa *= 1.0 + n_par * (1.0 - dpsi) / max(len(keys) * dpsi, 1e-6)  # Huber's small-n term
    out.df = float(max(len(keys) - n_par, 1))
    for j, (g, m) in enumerate(zip(groups, members)):
        se = scale * math.sqrt(kappa / float(np.sum(1.0 / sk[m] ** 2)))
        out.effects[g] = (float(u[j]), se)
    for k, i in idx.items():
        out.fitted[k] = float(total[i])
        out.residual[k] = float(y[i] - d - total[i])
    return out
