"""Peer method ``drake_toppra`` of the ``min_time`` family: Drake's TOPP-RA
(``pydrake.multibody.optimization.Toppra``, drake 1.51.1, in the ``peers`` extra), called the
way its users call it, on a MultibodyPlant of the same robot:

* URDF robots (``Robot.urdf``: the catalog's Panda and UR5, every robot named by its
  example-robot-data name, a user's URDF): the same URDF file parsed by Drake's ``Parser`` with
  the suite's base and tool links (:func:`urdf_for_drake` says what is stripped: geometry,
  ``<safety_controller>``; the joints the suite holds still — a gripper's, a head's — made fixed
  where the suite holds them), its root welded so that Drake's world is the suite's base frame,
  gravity the suite's. Drake's Parser replaces an inertia that fails its physical-validity test
  by a placeholder (as for any of its users); where that changes the chain's dynamics the
  result's message says by how much;
* DH robots (planar2r, planar3r, puma560, …): a plant built in code from the robot's DH table
  (one rigid body per row, a fixed offset frame with the joint placement, a revolute or
  prismatic joint about z, the row's inertial moved into the joint frame, gravity from the
  table). Drake's URDF parser replaces inertias that fail the triangle inequality (puma560's
  published links 1 and 3) with placeholders, so a URDF written from the table would change
  the dynamics; the spatial inertias here are given with ``skip_validity_check``.

The path is the suite's natural spline given to Drake exactly, as the cubic Hermite
PiecewisePolynomial with the spline's values and slopes at its knots. Limits: the instance's
velocity (``AddJointVelocityLimit``), acceleration and torque (``AddJointAccelerationLimit``,
``AddJointTorqueLimit`` with the ``discretisation`` parameter), on ``gridpoints`` uniform grid
points (0 = the instance's).

Timed region: ``SolvePathParameterization()`` (Drake's backward and forward passes of small
LPs on Clp) and nothing else. Setup: the plant (parsed / built and finalised once per robot per
process, the first time ~150 ms), the Hermite path, the ``Toppra`` object and the limit calls
(where Drake evaluates the constraint coefficients on the grid — as toppra does in its setup).
A robot with neither a URDF nor a DH table cannot be run (status skipped, with the reason).
"""

from __future__ import annotations

import contextlib
import logging
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable

import numpy as np

from bench.registry import Choice, Ctx, IntRange, Param
from problems.min_time.instance import MinTimeInstance, MinTimeOutput, cannot_honour, on_path
from problems.robots.urdf import UrdfSource, rpy_of

PINNED = "1.51.1"
DISCRETISATIONS = ("interpolation", "collocation")
PARAMS = (
    Param(
        "discretisation",
        "str",
        "interpolation",
        "Drake's ToppraDiscretization of the acceleration and torque limits: 'interpolation' "
        "(both ends of every interval, toppra's and the suite's) or 'collocation' (the grid "
        "points only)",
        choices=DISCRETISATIONS,
        space=Choice(*DISCRETISATIONS),
    ),
    Param(
        "gridpoints",
        "int",
        0,
        "number of uniform grid points (0 = the path-domain methods' default, 1000)",
        min=0,
        max=100000,
        space=IntRange(100, 4000, log=True),
    ),
)


def probe() -> tuple[bool, str, str]:
    """(available, version, reason) of the ``drake`` backend (pydrake importable, not imported)."""
    import importlib.util
    from importlib.metadata import PackageNotFoundError, version

    if importlib.util.find_spec("pydrake") is None:
        return False, "", "drake is not installed (pip install -e '.[peers]')"
    try:
        return True, f"drake {version('drake')}", ""
    except PackageNotFoundError:
        return True, "drake", ""


def robot_urdf(robot) -> UrdfSource | None:
    """The URDF a robot's model was read from, with the suite's base and tool links and the
    joints it holds (None for a DH robot, or a plugin robot that names no URDF)."""
    return getattr(robot, "urdf", None)


def _floats(text: str | None) -> np.ndarray:
    return np.array([float(v) for v in (text or "0 0 0").split()], float)


def _origin(el) -> np.ndarray:
    """4×4 of a joint's ``<origin xyz rpy>`` (URDF: R = Rz(y) Ry(p) Rx(r))."""
    import pinocchio as pin

    o = el.find("origin")
    T = np.eye(4)
    if o is not None:
        T[:3, :3] = pin.rpy.rpyToMatrix(*_floats(o.get("rpy")))
        T[:3, 3] = _floats(o.get("xyz"))
    return T


def _set_origin(el, T: np.ndarray) -> None:
    o = el.find("origin")
    if o is None:
        o = ET.SubElement(el, "origin")
    o.set("xyz", " ".join(repr(float(v)) for v in T[:3, 3]))
    o.set("rpy", " ".join(repr(float(v)) for v in rpy_of(T[:3, :3])))


def _held_motion(kind: str, axis: np.ndarray, x: float) -> np.ndarray:
    """The joint's own motion at position x (a turn about / a slide along its axis)."""
    import pinocchio as pin

    T = np.eye(4)
    a = axis / np.linalg.norm(axis)
    if kind == "prismatic":
        T[:3, 3] = a * x
    else:
        T[:3, :3] = pin.exp3(a * x)
    return T


def urdf_for_drake(text: str, src: UrdfSource) -> tuple[str, str, np.ndarray]:
    """The URDF text Drake's Parser reads for a robot loaded from ``src``, its root link and
    the root's pose in Drake's world (= the suite's base frame, 4×4).

    ``<visual>``/``<collision>`` are stripped (their ``package://`` meshes would need a package
    map), and ``<safety_controller>`` (Drake warns on each); every joint the suite holds still
    (``src.locked``, off the chain: a gripper's, a head's) is made fixed at the position the
    suite holds it at (its motion folded into its ``<origin>``); a ``<transmission>`` of such a
    joint or of a joint the file does not have (talos_left_arm's of arm_left_1_joint) removed;
    a root link named ``world`` (Drake's own world) is renamed ``urdf_world`` when the base is
    not the root. Everything else, inertias and joint frames included, is the file's."""
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", text, flags=re.DOTALL)
    root = ET.fromstring(text)
    held = dict(zip(src.locked, src.held))
    for j in root.findall("joint"):
        for e in j.findall("safety_controller"):
            j.remove(e)
        name = j.get("name")
        if name in held and j.get("type") in ("revolute", "continuous", "prismatic"):
            if held[name]:
                ax = j.find("axis")
                axis = _floats(ax.get("xyz") if ax is not None else "1 0 0")
                _set_origin(j, _origin(j) @ _held_motion(j.get("type"), axis, held[name]))
            j.set("type", "fixed")
            for tag in ("limit", "mimic", "dynamics", "axis", "calibration"):
                for e in j.findall(tag):
                    j.remove(e)
    joints = {j.get("name") for j in root.findall("joint")}
    for t in root.findall("transmission"):  # of a held joint, or of none (talos_left_arm's)
        if any(jt.get("name") in held or jt.get("name") not in joints for jt in t.iter("joint")):
            root.remove(t)
    up = {j.find("child").get("link"): j for j in root.findall("joint")}
    top = next(ln.get("name") for ln in root.findall("link") if ln.get("name") not in up)
    X_rb = np.eye(4)  # the base's pose in the root's frame: the fixed joints root → base
    link = src.base
    while link != top:
        X_rb = _origin(up[link]) @ X_rb
        link = up[link].find("parent").get("link")
    if top == "world" and src.base != top:
        for e in root.iter():
            if e.tag == "link" and e.get("name") == "world":
                e.set("name", "urdf_world")
            if e.tag in ("parent", "child") and e.get("link") == "world":
                e.set("link", "urdf_world")
        top = "urdf_world"
    return ET.tostring(root, encoding="unicode"), top, np.linalg.inv(X_rb)


def _plant_from_urdf(robot, src: UrdfSource):
    """The plant of the robot's own URDF (:func:`urdf_for_drake`), its root welded so that
    Drake's world is the suite's base frame, gravity the suite's (expressed in that frame)."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    with open(src.path) as f:
        text, top, X_wr = urdf_for_drake(f.read(), src)
    plant = MultibodyPlant(time_step=0.0)
    with _drake_warnings() as said:
        Parser(plant).AddModelsFromString(text, "urdf")
    replaced = sum("CouldBePhysicallyValid" in w for w in said)
    if top != "world":
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(top), RigidTransform(X_wr))
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(robot.model.gravity.linear, float))
    plant.Finalize()
    return plant, list(robot.joint_names), replaced


@contextlib.contextmanager
def _drake_warnings():
    """The warnings Drake logs meanwhile (a list filled on exit), not printed."""
    said: list[str] = []

    class _Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            said.append(record.getMessage())

    log = logging.getLogger("drake")
    level, propagate, h = log.level, log.propagate, _Keep()
    log.addHandler(h)
    log.setLevel(logging.WARNING)
    log.propagate = False
    try:
        yield said
    finally:
        log.removeHandler(h)
        log.setLevel(level)
        log.propagate = propagate


def _plant_from_dh(robot, min_mass: float = 1e-9):
    """A plant built from the robot's DH table (problems/robots/dh.py's conventions: joint i
    at prev_tail · Tz(d) Rz(θ), the row's inertial, given in DH frame i, moved into joint
    frame i by Tx(a) Rx(α)); a massless row gets ``min_mass`` (Drake needs m > 0)."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import (
        FixedOffsetFrame,
        PrismaticJoint,
        RevoluteJoint,
        RotationalInertia,
        SpatialInertia,
        UnitInertia,
    )

    t = robot.dh
    plant = MultibodyPlant(time_step=0.0)
    parent = plant.world_frame()
    prev_tail = np.asarray(t.base, float)
    names = []
    for i, row in enumerate(t.rows, start=1):
        ct, st = math.cos(row.theta), math.sin(row.theta)
        head = np.eye(4)
        head[:3, :3] = [[ct, -st, 0.0], [st, ct, 0.0], [0.0, 0.0, 1.0]]
        head[2, 3] = row.d
        ca, sa = math.cos(row.alpha), math.sin(row.alpha)
        tail = np.eye(4)
        tail[:3, :3] = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]
        tail[0, 3] = row.a
        m = max(float(row.m), min_mass)
        R, p = tail[:3, :3], tail[:3, 3]
        c = R @ np.asarray(row.r, float) + p
        ixx, iyy, izz, ixy, iyz, ixz = (float(v) for v in row.I)
        Ic = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
        Io = (Ic + m * (c @ c * np.eye(3) - np.outer(c, c))) / m  # about the joint origin
        G = UnitInertia(
            RotationalInertia(Io[0, 0], Io[1, 1], Io[2, 2], Io[0, 1], Io[0, 2], Io[1, 2])
        )
        body = plant.AddRigidBody(f"link{i}", SpatialInertia(m, c, G, skip_validity_check=True))
        F = plant.AddFrame(
            FixedOffsetFrame(f"joint{i}_frame", parent, RigidTransform(prev_tail @ head))
        )
        J = RevoluteJoint if row.joint == "R" else PrismaticJoint
        plant.AddJoint(J(f"joint{i}", F, body.body_frame(), [0.0, 0.0, 1.0]))
        names.append(f"joint{i}")
        parent = body.body_frame()
        prev_tail = tail
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(t.gravity, float))
    plant.Finalize()
    return plant, names


class DrakePlant:
    """A robot's MultibodyPlant and the map between the suite's joint order and Drake's
    position order (``perm[j]`` = Drake's index of the suite's joint j)."""

    def __init__(self, robot) -> None:
        self.notes: list[str] = []  # where Drake's model differs from the suite's
        src = robot_urdf(robot)
        if src is not None:
            self.plant, names, replaced = _plant_from_urdf(robot, src)
            held = f"; held fixed: {', '.join(src.locked)}" if src.locked else ""
            self.source = f"URDF {src.path}, {src.base} → {src.tool} (geometry stripped{held})"
        elif getattr(robot, "dh", None) is not None:
            self.plant, names = _plant_from_dh(robot)
            self.source = "plant built from the DH table"
        else:
            raise ValueError(f"robot {robot.name}: neither a URDF file nor a DH table")
        if self.plant.num_positions() != robot.n:
            raise ValueError(
                f"robot {robot.name}: Drake's plant has {self.plant.num_positions()} positions, "
                f"the suite's model {robot.n}"
            )
        self.perm = np.array([self.plant.GetJointByName(nm).position_start() for nm in names])
        if src is not None and replaced and robot.has_dynamics:
            # Drake's Parser swaps an inertia that fails its physical-validity test (the
            # triangle inequality) for a placeholder, as for any of its users: say so where
            # it changes the chain's dynamics, by how much
            rng = np.random.default_rng(0)
            err = 0.0
            for _ in range(5):
                q, v, a = robot.random_q(rng), rng.normal(size=robot.n), rng.normal(size=robot.n)
                ref = robot.rnea(q, v, a)
                got = self.inverse_dynamics(q, v, a)
                err = max(err, float(np.abs(got - ref).max() / max(1.0, np.abs(ref).max())))
            if err > 1e-9:
                self.notes.append(
                    f"Drake's Parser replaced {replaced} link inertia(s) of the URDF that fail "
                    f"its physical-validity test: its inverse dynamics differ from the suite's "
                    f"by up to {err:.2g} (relative)"
                )

    def to_drake(self, x: np.ndarray) -> np.ndarray:
        """Columns (or entries) in the suite's joint order -> Drake's position order."""
        x = np.asarray(x, float)
        out = np.empty_like(x)
        out[..., self.perm] = x
        return out

    def inverse_dynamics(self, q, v, vd) -> np.ndarray:
        """τ = M(q) v̇ + C(q, v) v − τ_g(q) by Drake (rigid body only), in the suite's order."""
        plant = self.plant
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, self.to_drake(q))
        plant.SetVelocities(ctx, self.to_drake(v))
        M = plant.CalcMassMatrix(ctx)
        tau = M @ self.to_drake(vd) + plant.CalcBiasTerm(ctx)
        tau -= plant.CalcGravityGeneralizedForces(ctx)
        return tau[self.perm]


_PLANTS: dict[int, DrakePlant] = {}


def drake_plant(robot) -> DrakePlant:
    """The robot's plant, built once per robot object per process."""
    key = id(robot)
    logging.getLogger("drake").setLevel(logging.CRITICAL)  # Drake logs its failures itself
    if key not in _PLANTS:
        _PLANTS[key] = DrakePlant(robot)
    return _PLANTS[key]


def drake_path(spline, plant: DrakePlant):
    """The suite's natural spline as Drake's cubic Hermite PiecewisePolynomial (exact: a
    cubic is fixed by its end values and slopes), in Drake's joint order."""
    from pydrake.trajectories import PiecewisePolynomial

    x = spline.knots
    return PiecewisePolynomial.CubicHermite(
        x, plant.to_drake(spline(x)).T, plant.to_drake(spline(x, 1)).T
    )


class _DrakeLaw:
    """s(t), ṡ, s̈ of Drake's piecewise-quadratic path parameterisation."""

    def __init__(self, s_traj) -> None:
        self.s, self.t0 = s_traj, s_traj.start_time()
        self.d1, self.d2 = s_traj.derivative(1), s_traj.derivative(2)
        self.duration = s_traj.end_time() - self.t0

    def __call__(self, t):
        tt = self.t0 + np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.duration)
        s = self.s.vector_values(tt)[0]
        return np.clip(s, 0.0, 1.0), self.d1.vector_values(tt)[0], self.d2.vector_values(tt)[0]


def prepare_drake_toppra(ctx: Ctx) -> Callable[[], MinTimeOutput]:
    inst: MinTimeInstance = ctx.instance
    skip = cannot_honour(inst, "drake_toppra")
    if skip:
        return skip
    from pydrake.multibody.optimization import Toppra, ToppraDiscretization

    logging.getLogger("drake").setLevel(logging.CRITICAL)  # Drake logs its failures itself
    mp = ctx.method_params
    disc = mp.get("discretisation", "interpolation")
    N = int(mp.get("gridpoints") or len(inst.grid))
    try:
        dp = drake_plant(inst.robot)
    except ValueError as e:
        msg = f"drake_toppra cannot run robot {inst.robot.name}: {e}"
        return lambda: MinTimeOutput("skipped", "", msg)
    path = drake_path(inst.path, dp)
    kind = {
        "interpolation": ToppraDiscretization.kInterpolation,
        "collocation": ToppraDiscretization.kCollocation,
    }[disc]
    # the grid's ends must equal the path's exactly (a DRAKE_DEMAND aborts the process
    # otherwise); chord-length knots can end at 1 − 1e-16
    tp = Toppra(path, dp.plant, np.linspace(path.start_time(), path.end_time(), N))
    if inst.qd_max is not None:
        v = dp.to_drake(inst.qd_max)
        tp.AddJointVelocityLimit(-v, v)
    if inst.qdd_max is not None:
        a = dp.to_drake(inst.qdd_max)
        tp.AddJointAccelerationLimit(-a, a, kind)
    if inst.tau_max is not None:
        tau = dp.to_drake(inst.tau_max)
        tp.AddJointTorqueLimit(-tau, tau, kind)

    keep = (path, dp)  # Toppra holds references to the path and the plant: keep them alive
    note = "; ".join(dp.notes)

    def solve():
        assert keep
        s_traj = tp.SolvePathParameterization()
        if s_traj is None:
            return MinTimeOutput(
                "failed",
                "no parameterisation",
                "drake Toppra returned none (not controllable or a failed LP; Drake does not "
                "say which)",
            )
        law = _DrakeLaw(s_traj)
        tk = np.asarray(s_traj.get_segment_times(), float) - law.t0
        s, sd, _ = law(tk)
        return MinTimeOutput(
            "ok",
            "solved",
            note,
            float(law.duration),
            on_path(inst, law),
            np.column_stack([s, sd]),
        )

    return solve
