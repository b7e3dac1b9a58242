"""toppra 0.6.10 behind one module: the only place in the suite that touches toppra's API.

Offers toppra's solver wrappers as backends ``toppra:<wrapper>`` (:func:`backend_probes`,
declared by the min_time family); the min_time
family builds a :class:`ToppraProblem` in ``prepare`` (constraint evaluation on the grid
happens there, inside toppra's solver-wrapper constructor) and calls :meth:`ToppraProblem.solve`
(reachability passes + ParametrizeConstAccel) in ``solve``.
"""

from __future__ import annotations

import importlib.util
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

PINNED = "0.6.10"
WRAPPERS = ("seidel", "qpoases", "hotqpoases", "ecos")


def _toppra_version() -> str:
    try:
        from importlib.metadata import version

        return version("toppra")
    except Exception:  # pragma: no cover - metadata missing
        return ""


def _ships(prefix: str) -> bool:
    """Does the installed toppra distribution hold a file starting with ``prefix``?"""
    try:
        from importlib.metadata import files

        return any(str(f).startswith(prefix) for f in files("toppra") or ())
    except Exception:  # metadata missing: let the import-based probe decide
        return False


def _probe(wrapper: str) -> Callable[[], tuple[bool, str, str]]:
    def probe() -> tuple[bool, str, str]:
        if importlib.util.find_spec("toppra") is None:
            return False, "", "toppra is not installed"
        ver = f"toppra {_toppra_version()}"
        if wrapper in ("qpoases", "hotqpoases") and importlib.util.find_spec("qpoases") is None:
            return False, ver, "needs the qpOASES Python bindings (module 'qpoases'), not installed"
        if wrapper == "seidel" and _ships("toppra/solverwrapper/cy_seidel_solverwrapper"):
            return True, ver, ""  # compiled into the wheel: no need to import toppra (0.6 s)
        if wrapper == "ecos" and _toppra_version() == PINNED:
            return (
                False,
                ver,
                (
                    "toppra 0.6.10 disables its ECOS wrapper (available_solvers "
                    "hard-codes IMPORT_ECOS = False: 'ecos solver is currently "
                    "failing')"
                ),
            )
        from toppra.solverwrapper import available_solvers

        if not dict(available_solvers(output_msg=False)).get(wrapper, False):
            why = (
                "toppra 0.6.10 disables its ECOS wrapper (available_solvers hard-codes "
                "IMPORT_ECOS = False: 'ecos solver is currently failing')"
                if wrapper == "ecos"
                else f"toppra reports wrapper {wrapper!r} unavailable"
            )
            return False, ver, why
        return True, ver, ""

    return probe


def backend_probes() -> list[tuple[str, Callable[[], tuple[bool, str, str]]]]:
    """``(backend name, probe)`` of every wrapper, ``toppra:<wrapper>``."""
    return [(f"toppra:{w}", _probe(w)) for w in WRAPPERS]


def wrapper_of(backend: str) -> str:
    name = backend.split(":", 1)[1] if ":" in backend else backend
    if name not in WRAPPERS:
        raise ValueError(
            f"unknown toppra backend {backend!r}; accepted: "
            + ", ".join(f"toppra:{w}" for w in WRAPPERS)
        )
    return name


def _path_class():
    from toppra.interpolator import AbstractGeometricPath

    class CallablePath(AbstractGeometricPath):
        """A geometric path q(s), s ∈ [0, 1], given as ``f(s_array, order) -> (len, dof)``."""

        def __init__(self, f, dof: int, waypoints: np.ndarray) -> None:
            super().__init__()
            self._f = f
            self._dof = dof
            self._wp = waypoints

        def __call__(self, path_positions, order: int = 0):
            scalar = np.isscalar(path_positions)
            out = self._f(np.atleast_1d(np.asarray(path_positions, dtype=float)), order)
            return out[0] if scalar else out

        @property
        def dof(self) -> int:
            return self._dof

        @property
        def path_interval(self):
            return np.array([0.0, 1.0])

        @property
        def waypoints(self):
            return self._wp

    return CallablePath


@dataclass
class ToppraResult:
    ok: bool
    return_code: str
    gridpoints: np.ndarray
    sd: np.ndarray | None  # path velocities at the grid points
    trajectory: Any  # toppra ParametrizeConstAccel (q(t), order 0/1/2) or None
    controllable_empty: bool  # True when toppra found the controllable sets empty

    @property
    def duration(self) -> float:
        return float(self.trajectory.duration) if self.trajectory is not None else float("nan")

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tr = self.trajectory
        return tr(t, 0), tr(t, 1), tr(t, 2)


class ToppraProblem:
    """TOPP-RA with joint velocity, acceleration and torque constraints, Interpolation
    discretisation, output through ParametrizeConstAccel (follows the path exactly)."""

    def __init__(
        self,
        path_fn,
        dof: int,
        waypoints,
        gridpoints,
        *,
        qd_max=None,
        qdd_max=None,
        tau_max=None,
        inv_dyn=None,
        backend: str = "toppra:seidel",
        output_path=None,
        output_waypoints=None,
        time_unit: float = 1.0,
        discretisation: str = "interpolation",
    ) -> None:
        """``path_fn`` and the limits are what toppra sees; when they are a normalised copy
        of the problem (joints rescaled, time in units of ``time_unit`` s), the result is
        scaled back (ṡ = ṡ_toppra / time_unit) and parametrised on ``output_path``.
        ``discretisation``: 'interpolation' (toppra's default for the suite: both ends of
        every interval) or 'collocation' (the constraints at the grid points only)."""
        import toppra as ta
        import toppra.algorithm as algo
        from toppra import constraint

        logging.getLogger("toppra").setLevel(logging.ERROR)
        if discretisation not in ("interpolation", "collocation"):
            raise ValueError(
                f"unknown discretisation {discretisation!r}; accepted: interpolation, collocation"
            )
        interp = (
            constraint.DiscretizationType.Interpolation
            if discretisation == "interpolation"
            else constraint.DiscretizationType.Collocation
        )
        self.path = _path_class()(path_fn, dof, np.asarray(waypoints, float))
        self.out_path = (
            self.path
            if output_path is None
            else _path_class()(output_path, dof, np.asarray(output_waypoints, float))
        )
        self.time_unit = float(time_unit)
        cons = []
        if qd_max is not None:
            v = np.asarray(qd_max, float)
            cons.append(constraint.JointVelocityConstraint(np.vstack([-v, v]).T))
        if qdd_max is not None:
            a = np.asarray(qdd_max, float)
            cons.append(constraint.JointAccelerationConstraint(np.vstack([-a, a]).T, interp))
        if tau_max is not None:
            tm = np.asarray(tau_max, float)
            cons.append(
                constraint.JointTorqueConstraint(
                    inv_dyn, np.vstack([-tm, tm]).T, np.zeros(dof), interp
                )
            )
        if not cons:
            raise ValueError("toppra needs at least one constraint")
        self.gridpoints = np.asarray(gridpoints, float)
        self._ta = ta
        self.alg = algo.TOPPRA(
            cons,
            self.path,
            gridpoints=self.gridpoints,
            solver_wrapper=wrapper_of(backend),
            parametrizer="ParametrizeConstAccel",
        )

    def solve(self) -> ToppraResult:
        from toppra.algorithm import ParameterizationReturnCode as RC

        _, sd, _ = self.alg.compute_parameterization(0.0, 0.0)
        code = self.alg.problem_data.return_code
        if code != RC.Ok or sd is None or not np.all(np.isfinite(sd)):
            return ToppraResult(
                False,
                f"{code.name}: {code.value}",
                self.gridpoints,
                sd,
                None,
                code == RC.FailUncontrollable,
            )
        sd = np.asarray(sd) / self.time_unit
        traj = self._ta.ParametrizeConstAccel(self.out_path, self.gridpoints, sd)
        return ToppraResult(True, code.name, self.gridpoints, sd, traj, False)

    def feasible_sets(self) -> np.ndarray:
        """(N, 2) bounds on ṡ² (1/s²) at each grid point from the constraints alone (the
        maximum-velocity curve is the square root of the upper bound)."""
        return np.asarray(self.alg.compute_feasible_sets(), float) / self.time_unit**2
