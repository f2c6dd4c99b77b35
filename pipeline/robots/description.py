"""A robot's description: the TOML file beside its URDF that tells the core how to use it.

``assets/robots/<name>.toml`` names what the URDF cannot say: which joints form the base, which
joints carry motors and their torque limits, which frames touch the floor and how, closed loops,
the floor's friction and the joints that an imported motion drives. Example (the tap dancer)::

    urdf = "tapdance_small.urdf"          # beside this file; default "<name>.urdf"
    family = "legged"                     # "legged" (contacts, the hybrid core) | "smooth"
    summary = "thesis table 3.1, Small"

    [base]
    kind = "planar"                       # "planar": world x, world z, pitch about y | "fixed"
    joints = ["slide_x", "slide_z", "tilt"]

    [motors.head_joint]
    torque_limit_nm = 1.5

    [contacts.right_foot]
    frame = "right_foot"
    kind = "point"                        # "point" | "roller" | "slide" (``pipeline.contact.kinds``)

    [floor]
    friction_mu = 0.8

    [motion]
    joints = ["tilt", "head_joint"]       # the coordinates of the retargeted motion, in order

    [[loops]]                             # position-level holonomic constraints, always held
    name = "heel_on_floor"
    frame = "left_heel"
    to = "floor"                          # "floor" or another frame name
    axes = ["z"]                          # world axes held equal: any of "x", "z"

Reading checks every key and name against the URDF (``pipeline.robots.multibody``) and raises a
``RobotDescriptionError`` naming the file, the table and the key; unknown keys list the valid ones.
"""
from __future__ import annotations

import difflib
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.errors import PipelineError

CONTACT_KINDS = ("point", "roller", "slide")
BASE_KINDS = ("planar", "fixed")
FAMILIES = ("legged", "smooth")
AXES = ("x", "z")


class RobotDescriptionError(PipelineError):
    """A robot description (or its URDF) is malformed: names the file, the table and the key."""

    def __init__(self, file: Path | str, where: str, message: str):
        super().__init__(f"{Path(file).name}: {where}: {message}")
        self.file, self.where = str(file), where


@dataclass(frozen=True)
class Motor:
    """One actuated joint: its URDF name and |τ| ≤ torque_limit_nm [N·m] (or N for a slider)."""

    joint: str
    torque_limit_nm: float


@dataclass(frozen=True)
class ContactPoint:
    """A frame that may touch the floor. ``kind`` is its default contact kind; a contact schedule
    may use it as another kind in a given mode (a heel is a ``point`` in a walk, a ``roller`` in
    the moonwalk)."""

    name: str
    frame: str
    kind: str


@dataclass(frozen=True)
class Loop:
    """A closed loop held at position level: frame ``frame`` and ``to`` (a frame, or "floor" at
    height 0) have equal world coordinates along ``axes``."""

    name: str
    frame: str
    to: str
    axes: tuple[str, ...]


@dataclass(frozen=True)
class RobotDescription:
    """A robot as the core sees it (see the module docstring for the file format).

    Attributes:
        name: robot name (the file stem); file: the description file; urdf: the URDF file.
        family: "legged" or "smooth"; summary: one line on what the body is.
        base_kind: "planar" or "fixed"; base_joints: (x slide, z slide, pitch) for "planar".
        motors: actuated joints in order (the input vector u follows this order).
        contacts: contact points by name, in file order.
        loops: closed loops.
        friction_mu: floor friction coefficient μ.
        motion_joints: joints driven by the retargeted motion's coordinates, in order.
    """

    name: str
    file: Path
    urdf: Path
    family: str
    summary: str
    base_kind: str
    base_joints: tuple[str, ...]
    motors: tuple[Motor, ...]
    contacts: tuple[ContactPoint, ...]
    loops: tuple[Loop, ...]
    friction_mu: float
    motion_joints: tuple[str, ...]

    def contact(self, name: str) -> ContactPoint:
        """The contact point ``name``; an unknown one lists the valid names."""
        for c in self.contacts:
            if c.name == name:
                return c
        raise RobotDescriptionError(self.file, "[contacts]", _unknown("contact", name,
                                                                       [c.name for c in self.contacts]))

    @property
    def contact_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.contacts)

    @property
    def motor_joints(self) -> tuple[str, ...]:
        return tuple(m.joint for m in self.motors)


def _unknown(what: str, name: str, valid) -> str:
    valid = sorted(valid)
    close = difflib.get_close_matches(name, valid, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown {what} {name!r}{hint}; valid: {', '.join(valid) if valid else '(none)'}"


def _keys(file: Path, where: str, table: dict, required: tuple, optional: tuple) -> None:
    if not isinstance(table, dict):
        raise RobotDescriptionError(file, where, f"must be a table, got {type(table).__name__}")
    for key in table:
        if key not in required + optional:
            raise RobotDescriptionError(file, where, _unknown("key", key, required + optional))
    for key in required:
        if key not in table:
            raise RobotDescriptionError(file, where, f"missing key {key!r}")


def _string(file: Path, where: str, value: Any, choices: tuple | None = None) -> str:
    if not isinstance(value, str) or not value:
        raise RobotDescriptionError(file, where, f"must be a non-empty string, got {value!r}")
    if choices is not None and value not in choices:
        raise RobotDescriptionError(file, where, _unknown("value", value, choices))
    return value


def _strings(file: Path, where: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise RobotDescriptionError(file, where, f"must be a list of names, got {value!r}")
    if len(set(value)) != len(value):
        raise RobotDescriptionError(file, where, f"names repeat: {value!r}")
    return tuple(value)


def _positive(file: Path, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise RobotDescriptionError(file, where, f"must be a number > 0, got {value!r}")
    return float(value)


def read_description(path: Path | str) -> RobotDescription:
    """Read and check ``path`` (a robot's TOML description). URDF names are checked when the
    model is built (``pipeline.robots.multibody.load_multibody``)."""
    file = Path(path)
    try:
        raw = tomllib.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RobotDescriptionError(file, "file", "does not exist") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise RobotDescriptionError(file, "file", f"is not valid TOML: {err}") from None
    _keys(file, "top level", raw, ("base",),
          ("urdf", "family", "summary", "motors", "contacts", "floor", "motion", "loops"))
    name = file.stem
    urdf = file.parent / _string(file, "urdf", raw.get("urdf", f"{name}.urdf"))
    if not urdf.is_file():
        raise RobotDescriptionError(file, "urdf", f"{urdf.name} does not exist beside the description")
    family = _string(file, "family", raw.get("family", "legged"), FAMILIES)

    base = raw["base"]
    _keys(file, "[base]", base, ("kind",), ("joints",))
    base_kind = _string(file, "[base] kind", base["kind"], BASE_KINDS)
    base_joints = _strings(file, "[base] joints", base.get("joints", []))
    if base_kind == "planar" and len(base_joints) != 3:
        raise RobotDescriptionError(file, "[base] joints", "a planar base names 3 joints: "
                                    f"x slide, z slide, pitch; got {list(base_joints)}")
    if base_kind == "fixed" and base_joints:
        raise RobotDescriptionError(file, "[base] joints", "a fixed base has no joints")

    motors_raw = raw.get("motors", {})
    _keys(file, "[motors]", motors_raw, (), tuple(motors_raw))
    motors = []
    for joint, table in motors_raw.items():
        _keys(file, f"[motors.{joint}]", table, ("torque_limit_nm",), ())
        motors.append(Motor(joint, _positive(file, f"[motors.{joint}] torque_limit_nm",
                                             table["torque_limit_nm"])))
    if set(m.joint for m in motors) & set(base_joints):
        raise RobotDescriptionError(file, "[motors]", "a base joint cannot carry a motor")

    contacts_raw = raw.get("contacts", {})
    _keys(file, "[contacts]", contacts_raw, (), tuple(contacts_raw))
    contacts = []
    for cname, table in contacts_raw.items():
        _keys(file, f"[contacts.{cname}]", table, ("frame",), ("kind",))
        contacts.append(ContactPoint(
            cname, _string(file, f"[contacts.{cname}] frame", table["frame"]),
            _string(file, f"[contacts.{cname}] kind", table.get("kind", "point"), CONTACT_KINDS)))
    if family == "legged" and not contacts:
        raise RobotDescriptionError(file, "[contacts]", "a legged robot needs at least one contact point")
    if family == "legged" and base_kind != "planar":
        raise RobotDescriptionError(file, "[base] kind", "a legged robot needs a floating (planar) base")

    floor = raw.get("floor", {})
    _keys(file, "[floor]", floor, (), ("friction_mu",))
    mu = _positive(file, "[floor] friction_mu", floor.get("friction_mu", 0.8))

    motion = raw.get("motion", {})
    _keys(file, "[motion]", motion, (), ("joints",))
    motion_joints = _strings(file, "[motion] joints", motion.get("joints", []))

    loops = []
    loops_raw = raw.get("loops", [])
    if not isinstance(loops_raw, list):
        raise RobotDescriptionError(file, "[[loops]]", "must be an array of tables")
    for i, table in enumerate(loops_raw):
        where = f"[[loops]] #{i + 1}"
        _keys(file, where, table, ("name", "frame", "to", "axes"), ())
        axes = _strings(file, f"{where} axes", table["axes"])
        for axis in axes:
            _string(file, f"{where} axes", axis, AXES)
        loops.append(Loop(_string(file, f"{where} name", table["name"]),
                          _string(file, f"{where} frame", table["frame"]),
                          _string(file, f"{where} to", table["to"]), axes))
    return RobotDescription(
        name=name, file=file, urdf=urdf, family=family, summary=str(raw.get("summary", "")),
        base_kind=base_kind, base_joints=base_joints, motors=tuple(motors),
        contacts=tuple(contacts), loops=tuple(loops), friction_mu=mu, motion_joints=motion_joints)
