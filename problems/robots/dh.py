"""Denavit–Hartenberg tables, standard (seed §2.2.1, eq. 2.38) or modified (Craig), and their
exact conversion to a pinocchio Model.

Convention (seed 2.38): ``A_i = Tz(d_i) Rz(theta_i) Tx(a_i) Rx(alpha_i)``; joint i moves
about / along z_{i-1}.  The pinocchio model has one joint per DH row:

* joint i's fixed placement (relative to joint i-1's frame) is
  ``Tx(a_{i-1}) Rx(alpha_{i-1}) · Tz(d_i) Rz(theta_i)`` for a revolute row (the joint
  then adds ``Rz(q_i)``), and ``Tx(a_{i-1}) Rx(alpha_{i-1}) · Rz(theta_i) Tz(d_i)`` for a
  prismatic row (the joint then adds ``Tz(q_i)``); for i = 1 the first factor is the base
  transform (identity unless given);
* the last row's ``Tx(a_n) Rx(alpha_n)`` becomes the operational frame ``flange`` = DH
  frame n; frames ``dh_i`` (DH frame i, i = 1..n) are added too;
* a link inertial (m, COM r, inertia I about the COM, all in DH frame i as in the seed
  and in roboticstoolbox) is moved into joint i's frame by ``Tx(a_i) Rx(alpha_i)``.

So ``oMf[dh_i]`` equals the seed's ``0A_i`` (eq. 2.40) exactly, for every q.

Modified (Craig) convention, ``convention="modified"``: row i carries ``a_{i-1}, alpha_{i-1},
d_i, theta_i`` and ``i-1 T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``; frame i sits on
joint i's axis, so joint i's placement is that product without the joint motion (``Rx`` and
``Tx`` commute), ``dh_i`` is joint i's own frame, ``flange`` = frame n and the inertials are
given in frame i as they are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

__all__ = [
    "CONVENTIONS",
    "DHRow",
    "DHTable",
    "dh_fk_chain",
    "dh_matrix",
    "dh_matrix_modified",
    "dh_to_model",
]

CONVENTIONS = ("standard", "modified")


@dataclass(frozen=True)
class DHRow:
    """One DH row (in a modified table ``a``/``alpha`` are a_{i-1}/alpha_{i-1}).  For a
    revolute row q is added to ``theta``; for a prismatic row q is added to ``d``.  Inertial:
    mass ``m`` (kg), COM ``r`` (m) and inertia ``I`` = (Ixx, Iyy, Izz, Ixy, Iyz, Ixz) about the
    COM (kg m²), all in DH frame i (the roboticstoolbox ordering)."""

    d: float = 0.0
    a: float = 0.0
    alpha: float = 0.0
    theta: float = 0.0  # joint-angle offset (revolute) or fixed angle (prismatic)
    joint: str = "R"  # 'R' or 'P'
    m: float = 0.0
    r: tuple[float, float, float] = (0.0, 0.0, 0.0)
    I: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.joint not in ("R", "P"):
            raise ValueError(f"DH joint type must be 'R' or 'P', got {self.joint!r}.")


@dataclass(frozen=True)
class DHTable:
    """A serial arm as a DH table plus limits (one entry per row)."""

    rows: tuple[DHRow, ...]
    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    qd_max: tuple[float, ...]
    tau_max: tuple[float, ...]
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    convention: str = "standard"  # or "modified" (Craig)

    def __post_init__(self) -> None:
        if self.convention not in CONVENTIONS:
            raise ValueError(
                f"DH convention must be one of {', '.join(CONVENTIONS)}, got {self.convention!r}."
            )

    @property
    def n(self) -> int:
        return len(self.rows)

    @property
    def joint_types(self) -> tuple[str, ...]:
        return tuple(r.joint for r in self.rows)


def dh_matrix(d: float, theta: float, a: float, alpha: float) -> np.ndarray:
    """The seed's DH transformation matrix ``i-1 A_i`` (eq. 2.38)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -ca * st, sa * st, a * ct],
            [st, ca * ct, -sa * ct, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_matrix_modified(d: float, theta: float, a: float, alpha: float) -> np.ndarray:
    """Craig's ``i-1 T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`` (a, alpha of row i)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_fk_chain(table: DHTable, q: Sequence[float]) -> list[np.ndarray]:
    """``[0A_0 (= base), 0A_1, ..., 0A_n]`` by the loop-closure product (eq. 2.40)."""
    T = np.array(table.base, dtype=float)
    out = [T]
    mat = dh_matrix if table.convention == "standard" else dh_matrix_modified
    for row, qi in zip(table.rows, q):
        if row.joint == "R":
            A = mat(row.d, row.theta + qi, row.a, row.alpha)
        else:
            A = mat(row.d + qi, row.theta, row.a, row.alpha)
        T = T @ A
        out.append(T)
    return out


def _se3(R: np.ndarray, p: Sequence[float]) -> pin.SE3:
    return pin.SE3(np.asarray(R, dtype=float), np.asarray(p, dtype=float))


def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _tail(row: DHRow) -> pin.SE3:
    """``Tx(a) Rx(alpha)``: joint frame i -> DH frame i."""
    return _se3(_rx(row.alpha), (row.a, 0.0, 0.0))


def _head(row: DHRow) -> pin.SE3:
    """``Tz(d) Rz(theta)`` (revolute) or ``Rz(theta) Tz(d)`` (prismatic; they commute)."""
    return _se3(_rz(row.theta), (0.0, 0.0, row.d))


def _inertia_I(I6: Sequence[float]) -> np.ndarray:
    ixx, iyy, izz, ixy, iyz, ixz = (float(v) for v in I6)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def dh_to_model(table: DHTable, name: str, tool: np.ndarray | None = None) -> pin.Model:
    """Build a pinocchio Model whose frame ``dh_i`` is the seed's ``0A_i`` exactly (either
    convention).

    Adds operational frames ``dh_1..dh_n``, ``flange`` (= ``dh_n``) and ``tool``
    (= flange · ``tool``).  Gravity is ``table.gravity``."""
    model = pin.Model()
    model.name = name
    model.gravity = pin.Motion(np.asarray(table.gravity, dtype=float), np.zeros(3))
    modified = table.convention == "modified"
    prev_tail = pin.SE3(np.asarray(table.base, dtype=float))
    parent = 0
    for i, row in enumerate(table.rows):
        if modified:  # row i's (a, alpha) are a_{i-1}, alpha_{i-1}: they lead to joint i
            prev_tail = prev_tail * _tail(row)
        placement = prev_tail * _head(row)
        jmodel = pin.JointModelRZ() if row.joint == "R" else pin.JointModelPZ()
        jid = model.addJoint(
            parent,
            jmodel,
            placement,
            f"joint{i + 1}",
            np.array([table.tau_max[i]], dtype=float),
            np.array([table.qd_max[i]], dtype=float),
            np.array([table.q_min[i]], dtype=float),
            np.array([table.q_max[i]], dtype=float),
        )
        tail = pin.SE3.Identity() if modified else _tail(row)
        inertia_dh = pin.Inertia(float(row.m), np.asarray(row.r, dtype=float), _inertia_I(row.I))
        model.appendBodyToJoint(jid, tail.act(inertia_dh), pin.SE3.Identity())
        model.addFrame(pin.Frame(f"dh_{i + 1}", jid, 0, tail, pin.FrameType.OP_FRAME))
        prev_tail = tail
        parent = jid
    model.addFrame(pin.Frame("flange", parent, 0, prev_tail, pin.FrameType.OP_FRAME))
    tool_se3 = pin.SE3(np.eye(4) if tool is None else np.asarray(tool, dtype=float))
    model.addFrame(pin.Frame("tool", parent, 0, prev_tail * tool_se3, pin.FrameType.OP_FRAME))
    return model
