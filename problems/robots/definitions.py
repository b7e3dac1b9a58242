"""Robots defined by the user: a ``[[robot]]`` table of a TOML suite, or the same dict in the
Python API, from (a) a URDF file, (b) a URDF example-robot-data ships, by name, or (c) a
standard or modified DH table; and :func:`load_robot`, which takes a catalog name, an
example-robot-data name or such a definition.

A definition is made canonical once (:func:`robot_definition`: every key checked, paths
absolute, the URDF's SHA-256 recorded, base and tool links spelt out) and then travels as
a plain JSON-able dict inside the instance parameters — to worker processes in the case
spec and into run.json — so a run folder names exactly the robot it ran, and a worker needs
no registry to rebuild it.  Keys (docs/architecture.md, "A robot"; README "Your robot"):

* source, exactly one: ``urdf = "path/arm.urdf"`` (relative to the suite file),
  ``example_robot_data = "ur10"``, or ``dh = [[a, alpha, d, theta], ...]`` (m, rad);
* URDF robots: ``base``, ``tool`` (link names; default the root link and the child link of
  the last movable joint in the file);
* DH robots: ``dh_convention = "standard" | "modified"`` (modified rows carry a_{i-1},
  alpha_{i-1}), ``joints = "RRPRRR"`` (default all revolute), optional inertials ``mass``
  (kg), ``com`` ([x, y, z] m) and ``inertia`` ([Ixx, Iyy, Izz, Ixy, Iyz, Ixz] kg m² about the
  COM), all in DH frame i; ``tool_xyz``/``tool_rpy`` and ``base_xyz``/``base_rpy`` (m, rad,
  URDF roll-pitch-yaw); ``q_limits`` is required;
* any robot: ``q_limits = [[lo, hi], ...]``, ``qd_max``, ``qdd_max``, ``tau_max`` (a number
  or one per joint; they replace the URDF's values), ``q_nominal``, ``gravity`` (m/s²).
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import re
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from problems.robots.catalog import list_robots, load_catalog_robot
from problems.robots.dh import CONVENTIONS, DHRow, DHTable, dh_to_model
from problems.robots.erd import erd_urdfs
from problems.robots.robot import Robot
from problems.robots.urdf import UrdfSource, joint_types_of, urdf_chain

__all__ = [
    "DEFINITION_KEYS",
    "erd_definition",
    "erd_robot",
    "erd_version",
    "known_robot_names",
    "load_robot",
    "robot_definition",
]

SOURCES = ("urdf", "example_robot_data", "dh")
_LIMITS = ("q_limits", "qd_max", "qdd_max", "tau_max", "q_nominal", "gravity")
_URDF_KEYS = ("base", "tool")
_DH_KEYS = (
    "dh_convention", "joints", "mass", "com", "inertia",
    "tool_xyz", "tool_rpy", "base_xyz", "base_rpy",
)  # fmt: skip
#: the keys a definition of each source accepts
DEFINITION_KEYS = {
    "urdf": ("name", "urdf", "sha256", *_URDF_KEYS, *_LIMITS),
    "example_robot_data": (
        "name",
        "example_robot_data",
        "file",
        "version",
        "sha256",
        *_URDF_KEYS,
        *_LIMITS,
    ),
    "dh": ("name", "dh", *_DH_KEYS, *_LIMITS),
}
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.\-]*(/[A-Za-z0-9_.\-]+)?")
#: the robots built from definitions in this process, by canonical definition (JSON)
_DEFINED: dict[str, Robot] = {}
#: a checked table (JSON) -> its canonical definition, for tables that leave the links out
_COMPLETED: dict[str, dict] = {}


def _did_you_mean(value: str, known) -> str:
    near = difflib.get_close_matches(value, list(known), n=1, cutoff=0.7)
    return f"; did you mean '{near[0]}'?" if near else ";"


def known_robot_names() -> tuple[list[str], list[str]]:
    """(catalog names, example-robot-data names) that ``robot = "..."`` accepts."""
    return list_robots(), list(erd_urdfs())


# ---------------------------------------------------------------- checking a definition


def _number(v: Any, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"'{key}' must hold finite numbers, got {v!r}")
    return float(v)


def _vector(v: Any, key: str, size: int | None = None) -> list[float]:
    if not isinstance(v, (list, tuple)) or (size is not None and len(v) != size):
        want = f"a list of {size} numbers" if size else "a list of numbers"
        raise ValueError(f"'{key}' must be {want}, got {v!r}")
    return [_number(x, key) for x in v]


def _per_joint(v: Any, key: str, n: int, positive: bool = True) -> list[float]:
    """A number (every joint) or n numbers; ``inf`` allowed (no limit), > 0."""
    vals = [v] * n if isinstance(v, (int, float)) and not isinstance(v, bool) else v
    if not isinstance(vals, (list, tuple)) or len(vals) != n:
        raise ValueError(f"'{key}' must be a number or {n} numbers (one per joint), got {v!r}")
    out = []
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or math.isnan(x):
            raise ValueError(f"'{key}' must hold numbers, got {v!r}")
        if positive and not x > 0:
            raise ValueError(f"'{key}' must be positive (inf for no limit), got {v!r}")
        out.append(float(x))
    return out


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def robot_definition(table: dict, base_dir: str | Path | None = None) -> dict:
    """The canonical definition of a ``[[robot]]`` table (ValueError saying what is wrong and
    what is accepted).  Idempotent: a canonical definition comes back unchanged; one whose
    URDF has changed since its SHA-256 was recorded is refused."""
    return _canonical(table, base_dir)


def erd_definition(name: str) -> dict:
    """The canonical definition of the example-robot-data URDF ``name`` (a name or alias
    :func:`~problems.robots.erd.erd_urdfs` knows), as an instance records ``robot = "NAME"``:
    its default chain, the file as installed, the package version and the file's SHA-256."""
    try:
        return _canonical({"name": name, "example_robot_data": name}, builtin_ok=True)
    except ValueError as e:
        if "defines no link" in str(e) and f"{name}_robot" in erd_urdfs():
            raise ValueError(f"{e}; the robot of that name is '{name}_robot'") from None
        raise


def _canonical(table: dict, base_dir: str | Path | None = None, builtin_ok: bool = False) -> dict:
    if not isinstance(table, dict):
        raise ValueError(f"a robot definition must be a table, got {table!r}")  # noqa: TRY004
    name = table.get("name")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(
            "a [[robot]] table needs a 'name' (letters, digits, '_', '-', '.'; starting with "
            f"a letter), got {name!r}"
        )
    if name in list_robots() and not builtin_ok:
        raise ValueError(
            f"robot name '{name}' is a built-in robot's; choose another name for yours"
        )
    given = [s for s in SOURCES if s in table]
    if len(given) != 1:
        raise ValueError(
            f"robot '{name}': give exactly one of urdf = \"path.urdf\", example_robot_data = "
            f'"NAME" or dh = [[a, alpha, d, theta], ...]; got {given or "none"}'
        )
    src = given[0]
    allowed = DEFINITION_KEYS[src]
    for k in table:
        if k not in allowed:
            raise ValueError(
                f"robot '{name}': unknown key '{k}' for a {src} robot{_did_you_mean(k, allowed)} "
                f"accepted: {', '.join(allowed)}"
            )
    out = dict(table)
    if src == "urdf":
        p = table["urdf"]
        if not isinstance(p, str) or not p:
            raise ValueError(f"robot '{name}': 'urdf' must be a file path, got {p!r}")
        path = Path(p).expanduser()
        if not path.is_absolute():
            path = Path(base_dir or ".") / path
        path = path.resolve()
        if not path.is_file():
            raise ValueError(f"robot '{name}': URDF file '{path}' does not exist")
        digest = _sha256(path)
        if "sha256" in table and table["sha256"] != digest:
            raise ValueError(
                f"robot '{name}': URDF '{path}' has changed since this definition recorded it "
                f"(sha256 {table['sha256'][:12]}…, now {digest[:12]}…)"
            )
        out["urdf"], out["sha256"] = str(path), digest
    elif src == "example_robot_data":
        e = table["example_robot_data"]
        names = erd_urdfs()
        if not isinstance(e, str) or e not in names:
            raise ValueError(
                f"robot '{name}': example_robot_data '{e}' is not a URDF the installed "
                f"example-robot-data ships{_did_you_mean(str(e), names)} see "
                "trajbench list robots --available"
            )
        entry = names[e]
        digest, version = _sha256(Path(entry.path)), erd_version()
        if "sha256" in table and table["sha256"] != digest:
            was = f"version {table.get('version', '?')}, sha256 {str(table['sha256'])[:12]}…"
            raise ValueError(
                f"robot '{name}': example-robot-data's {entry.relpath} has changed since this "
                f"definition recorded it ({was}; installed: version {version}, sha256 "
                f"{digest[:12]}…)"
            )
        # the file as installed here (another machine keeps it elsewhere: the hash names it)
        out["example_robot_data"] = entry.name
        out["file"], out["version"], out["sha256"] = entry.path, version, digest
    key = json.dumps(out, sort_keys=True)
    if key in _DEFINED:
        return out
    if key in _COMPLETED:  # the same table, canonical but for the links it spells out
        return dict(_COMPLETED[key])
    try:
        robot, links = _build(out)  # every value checked against the model
    except ValueError as e:
        raise ValueError(f"robot '{name}': {e}") from None
    if src != "dh":
        out["base"], out["tool"] = links  # spelt out: the record is explicit
    _DEFINED[json.dumps(out, sort_keys=True)] = robot
    _COMPLETED[key] = dict(out)
    return out


# ---------------------------------------------------------------- building


def _rpy(v: list[float]) -> np.ndarray:
    return pin.rpy.rpyToMatrix(*v)


def _transform(d: dict, prefix: str) -> np.ndarray:
    T = np.eye(4)
    if f"{prefix}_xyz" in d:
        T[:3, 3] = _vector(d[f"{prefix}_xyz"], f"{prefix}_xyz", 3)
    if f"{prefix}_rpy" in d:
        T[:3, :3] = _rpy(_vector(d[f"{prefix}_rpy"], f"{prefix}_rpy", 3))
    return T


def _is_planar(model: pin.Model, q_min: np.ndarray, q_max: np.ndarray) -> bool:
    """The tool moves in the base x–y plane and turns about z only: the Jacobian's z, ωx, ωy
    rows vanish at 16 seeded configurations."""
    data = model.createData()
    fid = model.getFrameId("tool")
    rng = np.random.default_rng(0)
    for _ in range(16):
        q = rng.uniform(q_min, q_max)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        if np.abs(J[2:5]).max() > 1e-12 * max(1.0, np.abs(J).max()):
            return False
    return True


def _limits(d: dict, n: int) -> dict[str, np.ndarray]:
    """The limit overrides a definition gives, checked for n joints."""
    out = {}
    if "q_limits" in d:
        ql = d["q_limits"]
        if not isinstance(ql, list) or len(ql) != n:
            raise ValueError(f"'q_limits' must be {n} pairs [lo, hi] (one per joint), got {ql!r}")
        pairs = np.array([_vector(p, "q_limits", 2) for p in ql])
        for j, (lo, hi) in enumerate(pairs):
            if not lo < hi:
                raise ValueError(f"'q_limits' of joint {j + 1} must have lo < hi, got [{lo}, {hi}]")
        out["q_min"], out["q_max"] = pairs[:, 0], pairs[:, 1]
    for k in ("qd_max", "qdd_max", "tau_max"):
        if k in d:
            out[k] = np.array(_per_joint(d[k], k, n))
    return out


def _dh_table(d: dict) -> DHTable:
    rows_in = d["dh"]
    if not isinstance(rows_in, list) or not rows_in:
        raise ValueError("'dh' must be a list of rows [a, alpha, d, theta] (m, rad)")
    rows = [_vector(r, "dh", 4) for r in rows_in]
    n = len(rows)
    joints = d.get("joints", "R" * n)
    if not isinstance(joints, str) or len(joints) != n or set(joints) - {"R", "P"}:
        raise ValueError(
            f"'joints' must be {n} letters R (revolute) or P (prismatic), got {joints!r}"
        )
    conv = d.get("dh_convention", "standard")
    if conv not in CONVENTIONS:
        raise ValueError(f"'dh_convention' must be one of {', '.join(CONVENTIONS)}, got {conv!r}")
    if "q_limits" not in d:
        raise ValueError(
            "a DH robot needs 'q_limits' = [[lo, hi], ...] (rad or m), one pair per joint"
        )
    if any(k in d for k in ("com", "inertia")) and "mass" not in d:
        raise ValueError("inertials need 'mass' (kg, one per joint); 'com', 'inertia' optional")
    mass = _per_joint(d.get("mass", 0.0), "mass", n, positive=False)
    if any(m < 0 or math.isinf(m) for m in mass):
        raise ValueError(f"'mass' must be finite and non-negative, got {d['mass']!r}")
    com = d.get("com", [[0.0, 0.0, 0.0]] * n)
    inertia = d.get("inertia", [[0.0] * 6] * n)
    if not isinstance(com, list) or len(com) != n:
        raise ValueError(f"'com' must be {n} rows [x, y, z] (m), got {com!r}")
    if not isinstance(inertia, list) or len(inertia) != n:
        raise ValueError(
            f"'inertia' must be {n} rows [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] (kg m²), got {inertia!r}"
        )
    dh_rows = tuple(
        DHRow(
            a=a, alpha=al, d=dd, theta=th, joint=jt, m=m,
            r=tuple(_vector(c, "com", 3)), I=tuple(_vector(i6, "inertia", 6)),
        )
        for (a, al, dd, th), jt, m, c, i6 in zip(rows, joints, mass, com, inertia)
    )  # fmt: skip
    lim = _limits(d, n)
    inf = np.full(n, math.inf)
    return DHTable(
        rows=dh_rows,
        q_min=tuple(lim["q_min"]), q_max=tuple(lim["q_max"]),
        qd_max=tuple(lim.get("qd_max", inf)), tau_max=tuple(lim.get("tau_max", inf)),
        gravity=tuple(_vector(d.get("gravity", [0.0, 0.0, -9.81]), "gravity", 3)),
        base=_transform(d, "base"), convention=conv,
    )  # fmt: skip


def erd_version() -> str:
    """The installed example-robot-data's version ("?" when it is not installed)."""
    try:
        return metadata.version("example-robot-data")
    except metadata.PackageNotFoundError:
        return "?"


def _build(d: dict) -> tuple[Robot, tuple[str, str]]:
    """The Robot of a (canonical or being-checked) definition and its (base, tool) links
    ("" for DH robots); ValueError when a value does not fit the model."""
    name = d["name"]
    dh, urdf = None, None
    links = ("", "")
    given = [k for k in ("q_limits", "qd_max", "qdd_max", "tau_max") if k in d]
    if "dh" in d:
        dh = _dh_table(d)
        model = dh_to_model(dh, name, tool=_transform(d, "tool"))
        has_dynamics = "mass" in d and any(r.m > 0 for r in dh.rows)
        source = f"{dh.convention} DH table of {dh.n} rows from its [[robot]] table" + (
            ", with inertials" if has_dynamics else "; kinematics only (no inertials)"
        )
        limits = "from the [[robot]] table: " + ", ".join(given)
        absent = [k for k in ("qd_max", "tau_max") if k not in d]
        if absent:
            limits += "; none given (no limit): " + ", ".join(absent)
        lim = _limits(d, dh.n)
    else:
        if "urdf" in d:
            path, origin = d["urdf"], f"URDF {d['urdf']}"
            if "sha256" in d:
                origin += f" (sha256 {d['sha256'][:12]})"
        else:
            e = erd_urdfs()[d["example_robot_data"]]
            path = e.path
            origin = f"example-robot-data {erd_version()} {e.path}"
        for k in _URDF_KEYS:
            if k in d and not isinstance(d[k], str):
                raise ValueError(f"'{k}' must be a link name, got {d[k]!r}")
        chain = urdf_chain(path, name, d.get("base"), d.get("tool"))
        urdf = UrdfSource.of(path, chain)
        model = chain.model
        links = (chain.base, chain.tool)
        masses = [model.inertias[i].mass for i in range(1, model.njoints)]
        has_dynamics = all(m > 0 for m in masses)
        source = f"{origin}, chain {chain.base} → {chain.tool} ({len(chain.joints)} joints)"
        if chain.locked:
            source += "; locked at 0: " + ", ".join(chain.locked)
        if not has_dynamics:
            source += "; no dynamics (a moving link has no mass in the URDF)"
        limits = "q, q̇, τ from the URDF" + "".join(f"; {x}" for x in chain.notes)
        if given:
            limits += "; given in the [[robot]] table: " + ", ".join(given)
        lim = _limits(d, model.nq)
        if "q_min" in lim:
            model.lowerPositionLimit, model.upperPositionLimit = lim["q_min"], lim["q_max"]
        if "qd_max" in lim:
            model.velocityLimit = lim["qd_max"]
        if "tau_max" in lim:
            model.effortLimit = lim["tau_max"]
        if "gravity" in d:
            g = _vector(d["gravity"], "gravity", 3)
            model.gravity = pin.Motion(np.array(g), np.zeros(3))
    if "qdd_max" not in lim:
        limits += "; no acceleration limit"
    n = model.nq
    q_min, q_max = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    q_nom = None  # searched on first use (problems/robots/nominal.py)
    if "q_nominal" in d:
        q_nom = np.array(_vector(d["q_nominal"], "q_nominal", n))
    if q_nom is not None and (np.any(q_nom < q_min - 1e-9) or np.any(q_nom > q_max + 1e-9)):
        j = int(np.flatnonzero((q_nom < q_min - 1e-9) | (q_nom > q_max + 1e-9))[0])
        raise ValueError(
            f"'q_nominal' of joint {j + 1} ({model.names[j + 1]}) = {q_nom[j]:g} is outside "
            f"[{q_min[j]:g}, {q_max[j]:g}]"
        )
    robot = Robot(
        name, model,
        joint_types=dh.joint_types if dh else joint_types_of(model), q_nominal=q_nom,
        has_dynamics=has_dynamics, planar=_is_planar(model, q_min, q_max), source=source,
        limits_source=limits, description=f"user-defined robot ({'DH' if dh else 'URDF'})",
        dh=dh, qdd_max=lim.get("qdd_max"), urdf=urdf,
        q_nominal_source="given in the [[robot]] table" if q_nom is not None else "",
    )  # fmt: skip
    return robot, links


# ---------------------------------------------------------------- the one entry point


def _load_defined(d: dict) -> Robot:
    key = json.dumps(d, sort_keys=True)
    if key not in _DEFINED:
        _DEFINED[key] = _build(d)[0]
    return _DEFINED[key]


def erd_robot(name: str) -> Robot:
    """The default chain of the example-robot-data URDF ``name`` (also when a built-in robot
    has that name: ``load_robot("panda")`` is the catalog's)."""
    return _load_defined(erd_definition(name))


def load_robot(value: str | dict) -> Robot:
    """The cached Robot ``value`` names: a catalog name (``list_robots()``), an
    example-robot-data name (its default chain, limits from the URDF), or a definition dict
    (checked and made canonical first).  ValueError says what is accepted."""
    if isinstance(value, dict):
        return _load_defined(robot_definition(value))
    if not isinstance(value, str):
        raise ValueError(f"a robot is a name or a definition table, got {value!r}")  # noqa: TRY004
    if value in list_robots():
        return load_catalog_robot(value)
    erd = erd_urdfs()
    if value in erd:
        return erd_robot(value)
    cat = list_robots()
    raise ValueError(
        f"unknown robot '{value}'{_did_you_mean(value, cat + list(erd))} available: "
        f"{', '.join(cat)} (built in), a URDF of example-robot-data (trajbench list robots "
        "--available) or the name of a [[robot]] table of the suite"
    )
