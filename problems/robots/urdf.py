"""URDF robots: where example-robot-data keeps its files, a URDF turned into a model with the
suite's ``flange`` and ``tool`` frames (nothing is downloaded), the serial chain between two
links of any URDF (:func:`urdf_chain`), and the joint types and axes of a serial model (read
from pinocchio's motion subspaces).

The default chain (no ``tool`` given; docs/architecture.md, "The default chain"): the longest
chain of the tree cut before its first gripper joint (:data:`GRIPPER_WORDS` in the joint's
name), ending at the best-named link fixed to the arm's last link (:data:`TOOL_WORDS`: tcp,
tool, ee, flange, gripper), else where the gripper hangs, else the last link
(:meth:`UrdfTree.default_end`); the gripper's joints are held like every joint off the chain."""

from __future__ import annotations

import difflib
import math
import os
import re
import sys
import sysconfig
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

__all__ = [
    "DefaultEnd",
    "UrdfChain",
    "UrdfJoint",
    "UrdfSource",
    "UrdfTree",
    "add_tool_frames",
    "erd_robots_dir",
    "joint_axes",
    "joint_types_of",
    "read_urdf_tree",
    "rpy_of",
    "urdf_chain",
    "urdf_model",
]

#: position range given to a URDF ``continuous`` joint (it has none): two turns, as UR's ±2π
CONTINUOUS_RANGE = (-2.0 * math.pi, 2.0 * math.pi)


def erd_robots_dir() -> str:
    """The ``robots/`` folder of the installed example-robot-data package (cmeel layout)."""
    rel = os.path.join("cmeel.prefix", "share", "example-robot-data", "robots")
    cands = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path]
    for base in cands:
        if base:
            d = os.path.join(base, rel)
            if os.path.isdir(d):
                return d
    raise ValueError(
        "example-robot-data is not installed: no cmeel.prefix/share/example-robot-data/robots "
        "folder on sys.path (pip install example-robot-data)."
    )


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw of a rotation matrix (R = Rz(y) Ry(p) Rx(r)) that rebuild R to
    rounding, near |p| = π/2 too.

    p = atan2(−R₂₀, √(R₀₀² + R₁₀²)) is exact everywhere; y = atan2(R₁₀, R₀₀) is not near the
    gimbal lock (cos p → 0 makes both arguments tiny: at cos p = 5e-12, as TIAGo's URDF writes
    pitch −1.57079632679, y is off by ~1e-5), so r is then taken from the big entries of
    Ry(p)ᵀ Rz(y)ᵀ R = Rx(r), which absorbs that error: the product of the three equals R to
    ~1e-16 whatever y is."""
    R = np.asarray(R, float)
    cp = math.hypot(R[0, 0], R[1, 0])
    p = math.atan2(-R[2, 0], cp)  # atan2, not asin: exact near |p| = π/2 too
    y = math.atan2(R[1, 0], R[0, 0]) if cp > 1e-300 else 0.0
    c, s = math.cos(y), math.sin(y)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    c, s = math.cos(p), math.sin(p)
    Ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    Rx = Ry.T @ Rz.T @ R
    return math.atan2(Rx[2, 1], Rx[1, 1]), p, y


def joint_axes(model: pin.Model) -> list[tuple[str, np.ndarray]]:
    """``[(type, axis)]`` per joint 1..n: type 'R' or 'P', axis a unit 3-vector in the
    joint frame (read from the joint's constant motion subspace).  Requires a serial chain
    of 1-dof revolute/prismatic joints."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    out = []
    for i in range(1, model.njoints):
        jm = model.joints[i]
        if jm.nq != 1 or jm.nv != 1:
            raise ValueError(
                f"Joint {model.names[i]!r} ({jm.shortname()}) is not a 1-dof joint; "
                "only revolute and prismatic joints are supported."
            )
        if model.parents[i] != i - 1:
            raise ValueError(f"Model {model.name!r} is not a serial chain.")
        S = np.asarray(data.joints[i].S).reshape(6)
        lin, ang = S[:3], S[3:]
        if np.linalg.norm(lin) < 1e-12 and abs(np.linalg.norm(ang) - 1) < 1e-12:
            out.append(("R", ang.copy()))
        elif np.linalg.norm(ang) < 1e-12 and abs(np.linalg.norm(lin) - 1) < 1e-12:
            out.append(("P", lin.copy()))
        else:
            raise ValueError(f"Joint {model.names[i]!r} is neither revolute nor prismatic.")
    return out


def joint_types_of(model: pin.Model) -> tuple[str, ...]:
    return tuple(t for t, _ in joint_axes(model))


def add_tool_frames(model: pin.Model, tool_frame_name: str) -> None:
    """Add 'flange' (= last joint's frame) and 'tool' (= the URDF frame) as OP frames."""
    last = model.njoints - 1
    fid = model.getFrameId(tool_frame_name)
    if fid >= len(model.frames):
        raise ValueError(f"URDF frame {tool_frame_name!r} not found.")
    fr = model.frames[fid]
    if fr.parentJoint != last:
        raise ValueError(f"Frame {tool_frame_name!r} is not attached to the last joint.")
    model.addFrame(pin.Frame("flange", last, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("tool", last, 0, fr.placement, pin.FrameType.OP_FRAME))


def urdf_model(path: str, name: str, tool_frame: str, lock: Sequence[str] = ()) -> pin.Model:
    """The pinocchio Model of a URDF with the joints ``lock`` locked at 0 and the operational
    frames ``flange`` (last joint) and ``tool`` (= URDF frame ``tool_frame``) added."""
    model = pin.buildModelFromUrdf(path)
    if lock:
        ids = [model.getJointId(nm) for nm in lock]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    model.name = name
    add_tool_frames(model, tool_frame)
    return model


# ---------------------------------------------------------------- any URDF: the chain base → tool


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` of a URDF: name, type (revolute, continuous, prismatic, fixed, ...),
    parent and child link."""

    name: str
    type: str
    parent: str
    child: str


#: words of a joint's name that make it a gripper's or a hand's joint (the default chain ends
#: before the first one: docs/architecture.md, "The default chain")
GRIPPER_WORDS = frozenset(
    {"finger", "fingers", "fingertip", "gripper", "jaw", "thumb", "knuckle", "hand"}
)
#: classes of words of a tool link's name, best first (tcp, tool0, ee_link, flange, gripper)
TOOL_WORDS = (
    ("tcp",),
    ("tool",),
    ("ee", "eef", "effector", "endpoint"),
    ("flange",),
    ("gripper", "hand"),
)


def name_words(name: str) -> set[str]:
    """The lower-case words of a link or joint name, split at every non-letter and at camel
    humps: ``jointGripper`` → {joint, gripper}, ``tool0`` → {tool}, ``TCP`` → {tcp}."""
    return {w.lower() for w in re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+", name)}


@dataclass(frozen=True)
class DefaultEnd:
    """Where a URDF's default chain ends: the tool ``link``, the gripper joints cut off (locked
    like every joint off the chain), the arm's last joint and why this link was chosen."""

    link: str
    gripper: tuple[str, ...]
    last_joint: str
    why: str


@dataclass(frozen=True)
class UrdfTree:
    """The link tree of a URDF file, joints in document order."""

    name: str
    root: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]

    @property
    def movable(self) -> tuple[UrdfJoint, ...]:
        return tuple(j for j in self.joints if j.type != "fixed")

    @property
    def deepest_link(self) -> str:
        """The child link of the movable joint with the most movable joints between it and
        the root (the last in the file among equals; the root if none moves)."""
        up = {j.child: j for j in self.joints}

        def depth(j: UrdfJoint) -> int:
            n, link = 0, j.child
            while link in up:
                n += up[link].type != "fixed"
                link = up[link].parent
            return n

        best = None
        for j in self.movable:
            if best is None or depth(j) >= depth(best):
                best = j
        return best.child if best else self.root

    def rigid_links(self, link: str) -> list[tuple[str, int]]:
        """``link`` and every link fixed to it by a chain of fixed joints below it, each with
        the number of fixed joints between them, in breadth-first document order."""
        out, todo = [], [(link, 0)]
        while todo:
            ln, d = todo.pop(0)
            out.append((ln, d))
            todo += [(j.child, d + 1) for j in self.joints if j.parent == ln and j.type == "fixed"]
        return out

    def default_end(self) -> DefaultEnd:
        """The default tool link of the arm this URDF's longest chain is (module doc, "The
        default chain"): the chain root → :attr:`deepest_link` is cut before its first gripper
        joint (:data:`GRIPPER_WORDS` in the joint's name; never the chain's first joint); the
        tool is the link fixed to the arm's last link whose name holds the best class of
        :data:`TOOL_WORDS` (the farthest such link, the first in the file among equals), else
        the link the gripper hangs from, else the arm's last link."""
        movable = [j for j in self.path(self.root, self.deepest_link) if j.type != "fixed"]
        if not movable:
            return DefaultEnd(self.root, (), "", "the URDF has no movable joint")
        grips = [bool(name_words(j.name) & GRIPPER_WORDS) for j in movable]
        # a hand or a finger robot (its first joint is a finger's) is not cut
        cut = None if grips[0] else next((k for k, g in enumerate(grips) if g), None)
        arm = movable if cut is None else movable[:cut]
        gripper = tuple(j.name for j in movable[cut:]) if cut is not None else ()
        rigid = self.rigid_links(arm[-1].child)
        for words in TOOL_WORDS:
            hits = [(ln, d) for ln, d in rigid if name_words(ln) & set(words)]
            if hits:
                far = max(d for _, d in hits)
                link = next(ln for ln, d in hits if d == far)
                why = f"the link fixed to {arm[-1].child} named for '{'/'.join(words)}'"
                return DefaultEnd(link, gripper, arm[-1].name, why)
        if cut is not None:
            why = f"the link gripper joint {movable[cut].name} hangs from"
            return DefaultEnd(movable[cut].parent, gripper, arm[-1].name, why)
        return DefaultEnd(arm[-1].child, (), arm[-1].name, "the child link of the last joint")

    @property
    def default_tool(self) -> str:
        """The tool link of the default chain (:meth:`default_end`)."""
        return self.default_end().link

    def path(self, base: str, tool: str) -> list[UrdfJoint]:
        """The joints from link ``base`` down to link ``tool`` (ValueError if tool is not
        below base)."""
        up = {j.child: j for j in self.joints}
        out, link = [], tool
        while link != base:
            if link not in up:
                raise ValueError(
                    f"link '{tool}' is not below link '{base}' in the URDF's tree (give a "
                    f"base that is an ancestor of the tool; the root is '{self.root}')"
                )
            j = up[link]
            out.append(j)
            link = j.parent
        return out[::-1]

    def check_link(self, link: str, role: str) -> None:
        if link not in self.links:
            near = difflib.get_close_matches(link, self.links, n=1)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            some = ", ".join(self.links[:20]) + (", …" if len(self.links) > 20 else "")
            raise ValueError(
                f"{role} link '{link}' is not a link of the URDF{hint} "
                f"({len(self.links)} links: {some})"
            )


def read_urdf_tree(path: str) -> UrdfTree:
    """Links and joints of a URDF file (ValueError if it is not one)."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ValueError(f"'{path}' is not a well-formed XML file: {e}") from None
    except OSError as e:
        raise ValueError(f"cannot read '{path}': {e.strerror}") from None
    if root.tag != "robot":
        raise ValueError(f"'{path}' is not a URDF: its root element is <{root.tag}>, not <robot>")
    links = tuple(el.get("name", "") for el in root.findall("link"))
    joints = []
    for el in root.findall("joint"):
        p, c = el.find("parent"), el.find("child")
        if p is None or c is None:
            raise ValueError(f"'{path}': joint '{el.get('name')}' lacks <parent> or <child>")
        joints.append(
            UrdfJoint(el.get("name", ""), el.get("type", ""), p.get("link"), c.get("link"))
        )
    if not links:
        raise ValueError(
            f"'{path}' defines no link: its <robot> element is empty (nothing to load)"
        )
    children = {j.child for j in joints}
    roots = [ln for ln in links if ln not in children]
    if not roots:
        raise ValueError(
            f"'{path}' has no root link: every link is some joint's child (a closed loop)"
        )
    if len(roots) > 1:
        some = ", ".join(roots[:5]) + (", …" if len(roots) > 5 else "")
        raise ValueError(
            f"'{path}' is not one tree: {len(roots)} links have no parent joint ({some})"
        )
    return UrdfTree(root.get("name", ""), roots[0], links, tuple(joints))


@dataclass(frozen=True)
class UrdfChain:
    """The serial chain base → tool of a URDF as a pinocchio Model expressed in the base
    link's frame, with the ``flange`` (last joint's frame) and ``tool`` frames; ``locked``
    the movable joints off the chain (held at 0, clamped into their limits); ``notes`` what
    the URDF did not give (ranges of continuous joints, absent velocity or effort limits)."""

    model: pin.Model
    base: str
    tool: str
    joints: tuple[str, ...]
    locked: tuple[str, ...]
    notes: tuple[str, ...]
    held: tuple[float, ...] = ()  # the position each locked joint is held at (rad or m)


@dataclass(frozen=True)
class UrdfSource:
    """The URDF a robot's model was read from: the file, the links its chain runs between and
    the joints the suite holds still (``locked``, each at ``held``), so that a peer loads the
    same file with the same links (TRAC-IK, Drake) and says what it strips or locks."""

    path: str
    base: str
    tool: str
    locked: tuple[str, ...] = ()
    held: tuple[float, ...] = ()

    @staticmethod
    def of(path: str, chain: UrdfChain) -> UrdfSource:
        return UrdfSource(path, chain.base, chain.tool, chain.locked, chain.held)


def _pinocchio_model(path: str, tree: UrdfTree) -> tuple[pin.Model, dict[str, str]]:
    """pinocchio's model of the whole URDF and the joints renamed for it ({URDF name: name in
    the model}): pinocchio 4.1 cannot reduce a model where a joint and a link share a name
    ("Several frames match the filter"; anymal_c's legs, b1-z1's gripperStator), so such a
    joint is given a fresh name in the text pinocchio reads; the chain keeps the URDF's."""
    links = set(tree.links)
    names = links | {j.name for j in tree.joints}
    alias = {}
    for j in tree.joints:
        if j.name in links:
            new = f"{j.name}_joint"
            while new in names:
                new += "_"
            alias[j.name] = new
            names.add(new)
    try:
        if not alias:
            return pin.buildModelFromUrdf(path), alias
        root = ET.parse(path).getroot()
        for el in root.iter("joint"):  # <joint> elements and transmissions' references
            if el.get("name") in alias:
                el.set("name", alias[el.get("name")])
        for el in root.iter("mimic"):
            if el.get("joint") in alias:
                el.set("joint", alias[el.get("joint")])
        return pin.buildModelFromXML(ET.tostring(root, encoding="unicode")), alias
    except (ValueError, RuntimeError) as e:
        raise ValueError(f"pinocchio cannot read '{path}': {' '.join(str(e).split())}") from None


_AXIS_JOINTS = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}


def urdf_chain(path: str, name: str, base: str | None = None, tool: str | None = None) -> UrdfChain:
    """The chain from link ``base`` (default: the root link) to link ``tool`` (default: the
    default chain's tool link, :meth:`UrdfTree.default_end`) of the URDF at ``path``.

    Every movable joint off the chain is locked at 0 (clamped into its limits) and its
    bodies merged into the chain (``pinocchio.buildReducedModel``); the model is then rebuilt
    with the first joint placed relative to ``base`` and gravity expressed in it.  A
    ``continuous`` joint becomes a revolute joint on :data:`CONTINUOUS_RANGE` (±2π); a velocity or
    effort limit the URDF gives as 0 (or not at all) becomes ``inf`` (no limit).  Position,
    velocity and effort limits are the URDF's; ValueError names what is wrong."""
    tree = read_urdf_tree(path)
    base = base or tree.root
    tool = tool or tree.default_tool
    tree.check_link(base, "base")
    tree.check_link(tool, "tool")
    chain = [j.name for j in tree.path(base, tool) if j.type != "fixed"]
    if not chain:
        if not tree.movable:
            raise ValueError("the URDF has no movable joint: a rigid body, no arm to benchmark")
        raise ValueError(f"no movable joint between base link '{base}' and tool link '{tool}'")
    notes: list[str] = []
    full, alias = _pinocchio_model(path, tree)
    name_of = {v: k for k, v in alias.items()}  # pinocchio's joint name -> the URDF's
    if alias:
        notes.append(
            "joints renamed inside pinocchio only (a joint and a link share the name): "
            + ", ".join(alias)
        )
    lock_ids = [
        i for i in range(1, full.njoints) if name_of.get(full.names[i], full.names[i]) not in chain
    ]
    q_lock = pin.neutral(full)
    for i in lock_ids:
        jm = full.joints[i]
        if jm.nq == 1:
            k = jm.idx_q
            q_lock[k] = min(max(0.0, full.lowerPositionLimit[k]), full.upperPositionLimit[k])
    try:
        red = pin.buildReducedModel(full, lock_ids, q_lock) if lock_ids else full
    except (ValueError, RuntimeError) as e:
        raise ValueError(f"pinocchio cannot lock the joints off the chain: {e}") from None
    if [name_of.get(n, n) for n in red.names[1:]] != chain:  # the order in the tree
        raise ValueError(f"joints {chain} do not form a serial chain in '{path}'")
    rdata = red.createData()
    pin.framesForwardKinematics(red, rdata, pin.neutral(red))
    oMb = rdata.oMf[red.getFrameId(base, pin.FrameType.BODY)].copy()
    model = pin.Model()
    model.name = name
    model.gravity = pin.Motion(oMb.rotation.T @ np.asarray(red.gravity.linear), np.zeros(3))
    absent_v, absent_e = [], []
    for i in range(1, red.njoints):
        jm, jname = red.joints[i], name_of.get(red.names[i], red.names[i])
        short = jm.shortname()
        if short.startswith("JointModelRUB") and short[-1] in _AXIS_JOINTS:
            jnew, (lo, hi) = _AXIS_JOINTS[short[-1]](), CONTINUOUS_RANGE
            notes.append(f"continuous joint {jname}: q ∈ [−2π, 2π] (the URDF gives none)")
        elif short == "JointModelRevoluteUnboundedUnaligned":
            jnew = pin.JointModelRevoluteUnaligned(np.asarray(jm.extract().axis, float))
            lo, hi = CONTINUOUS_RANGE
            notes.append(f"continuous joint {jname}: q ∈ [−2π, 2π] (the URDF gives none)")
        elif jm.nq == 1 and jm.nv == 1:
            jnew = jm
            lo, hi = red.lowerPositionLimit[jm.idx_q], red.upperPositionLimit[jm.idx_q]
            if not lo < hi:
                raise ValueError(
                    f"joint {jname} has no position range in the URDF ([{lo:g}, {hi:g}]): give "
                    "q_limits = [[lo, hi], ...] in a [[robot]] table (README, 'Your robot')"
                )
        else:
            raise ValueError(
                f"joint {jname} ({short}) is not a revolute, continuous or prismatic joint"
            )
        v, e = float(red.velocityLimit[jm.idx_v]), float(red.effortLimit[jm.idx_v])
        if not v > 0:
            v = math.inf
            absent_v.append(jname)
        if not e > 0:
            e = math.inf
            absent_e.append(jname)
        placement = red.jointPlacements[i]
        if i == 1:
            placement = oMb.inverse() * placement
        jid = model.addJoint(
            i - 1, jnew, placement, jname, np.array([e]), np.array([v]),
            np.array([float(lo)]), np.array([float(hi)]),
        )  # fmt: skip
        model.appendBodyToJoint(jid, red.inertias[i], pin.SE3.Identity())
    if absent_v:
        notes.append("no velocity limit in the URDF for " + ", ".join(absent_v))
    if absent_e:
        notes.append("no effort limit in the URDF for " + ", ".join(absent_e))
    ftool = red.frames[red.getFrameId(tool, pin.FrameType.BODY)]
    last = model.njoints - 1
    if ftool.parentJoint != last:
        raise ValueError(f"tool link '{tool}' does not move with the chain's last joint")
    model.addFrame(pin.Frame("flange", last, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.addFrame(pin.Frame("tool", last, 0, ftool.placement, pin.FrameType.OP_FRAME))
    locked = tuple(name_of.get(full.names[i], full.names[i]) for i in lock_ids)
    held = tuple(
        float(q_lock[full.joints[i].idx_q]) if full.joints[i].nq == 1 else 0.0 for i in lock_ids
    )
    return UrdfChain(model, base, tool, tuple(chain), locked, tuple(notes), held)
