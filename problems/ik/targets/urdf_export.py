"""A URDF of a suite robot's kinematic chain, written from its pinocchio model, for peers
that read only URDF (TRAC-IK).  For a DH robot the model is the one built from its DH table
(problems/robots/dh.py: joint i's placement = DH tail of row i−1 · head of row i), so the
URDF is the DH model: links ``base_link, link1..linkn, tool``, joint i's ``<origin>`` its
placement in the parent joint's frame, ``<axis>`` its motion axis, limits from the model,
and a fixed ``tool_joint`` = the model's ``tool`` frame.  Numbers are written with
``repr`` (17 digits): the URDF's FK equals the model's to ~1e-16 (checked by the peer).
No inertials: the chain's kinematics only."""

from __future__ import annotations

import math

import numpy as np

from problems.robots import Robot
from problems.robots.urdf import joint_axes, rpy_of

BASE, TIP = "base_link", "tool"


def _num(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else "1e9"


def _origin(T: np.ndarray) -> str:
    r, p, y = rpy_of(T[:3, :3])
    xyz = " ".join(repr(float(v)) for v in T[:3, 3])
    return f'<origin xyz="{xyz}" rpy="{r!r} {p!r} {y!r}"/>'


def chain_urdf(robot: Robot) -> str:
    """URDF text of ``robot``'s chain base → tool (module doc); base link ``base_link``,
    tip ``tool``."""
    m = robot.model
    axes = joint_axes(m)
    out = ['<?xml version="1.0"?>', f'<robot name="{robot.name}">', f'  <link name="{BASE}"/>']
    parent = BASE
    for i, (kind, axis) in enumerate(axes, start=1):
        link = f"link{i}"
        out += [
            f'  <joint name="{m.names[i]}" type="{"revolute" if kind == "R" else "prismatic"}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{link}"/>',
            f"    {_origin(m.jointPlacements[i].homogeneous)}",
            f'    <axis xyz="{" ".join(repr(float(a)) for a in axis)}"/>',
            (
                f'    <limit lower="{_num(robot.q_min[i - 1])}" upper="{_num(robot.q_max[i - 1])}" '
                f'velocity="{_num(robot.qd_max[i - 1])}" effort="{_num(robot.tau_max[i - 1])}"/>'
            ),
            "  </joint>",
            f'  <link name="{link}"/>',
        ]
        parent = link
    tool = m.frames[m.getFrameId("tool")]
    if tool.parentJoint != m.njoints - 1:
        raise ValueError(f"robot {robot.name}: its tool frame is not on the last joint")
    out += [
        '  <joint name="tool_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{TIP}"/>',
        f"    {_origin(tool.placement.homogeneous)}",
        "  </joint>",
        f'  <link name="{TIP}"/>',
        "</robot>",
    ]
    return "\n".join(out) + "\n"
