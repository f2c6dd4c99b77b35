"""A robot from its files: the Pinocchio model of its URDF and the indices its description names.

``load_multibody(name)`` reads ``assets/robots/<name>.toml`` (``description``) and its URDF, and
checks every joint and frame the description names against the model: an unknown name is a
``RobotDescriptionError`` that lists the model's names. The core (``pipeline.dynamics``,
``pipeline.optimise.transcription``) needs nothing else of a robot.

Conventions: q, v, a in Pinocchio's order (nq = nv for the planar robots: revolute joints with
limits, no continuous joints); u = motor torques in the description's motor order, entering the
equations of motion as S u with S (nv, nu); joint damping D (nv,) [N·m·s/rad] from the URDF's
``<dynamics damping>``, a generalised force −D v.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from pipeline.robots.description import (RobotDescription, RobotDescriptionError, _unknown,
                                         read_description)


@dataclass(frozen=True)
class Multibody:
    """A robot's model and the indices the core uses.

    Attributes:
        description: the robot's description (names, kinds, limits).
        model: Pinocchio model of the URDF (do not mutate).
        joint_names: (nv,) name of each velocity coordinate's joint (nq = nv here).
        base_index: (3,) velocity indices of the base's x, z and pitch joints (planar), or ().
        motor_index: (nu,) velocity index of each motor's joint.
        S: (nv, nu) actuation matrix; torque_limit: (nu,) [N·m or N].
        damping: (nv,) viscous damping [N·m·s/rad or N·s/m].
        lower, upper: (nq,) position limits [m, rad] (±inf for the base).
        contact_frame: {contact name: Pinocchio frame id}.
        frame_ids: {frame name: frame id} of every frame in the URDF.
        motion_index: velocity indices of the description's motion joints.
    """

    description: RobotDescription
    model: pin.Model
    joint_names: tuple[str, ...]
    base_index: tuple[int, ...]
    motor_index: tuple[int, ...]
    S: np.ndarray
    torque_limit: np.ndarray
    damping: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    contact_frame: dict
    frame_ids: dict
    motion_index: tuple[int, ...]

    @property
    def name(self) -> str:
        return self.description.name

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def nu(self) -> int:
        return self.S.shape[1]

    def frame(self, name: str) -> int:
        """Frame id of ``name``; an unknown frame lists the URDF's frames."""
        try:
            return self.frame_ids[name]
        except KeyError:
            raise RobotDescriptionError(self.description.file, "frame",
                                        _unknown("frame", name, self.frame_ids)) from None

    def index(self, joint: str) -> int:
        """Velocity index of joint ``joint``; an unknown joint lists the model's joints."""
        if joint not in self.joint_names:
            raise RobotDescriptionError(self.description.file, "joint",
                                        _unknown("joint", joint, self.joint_names))
        return self.joint_names.index(joint)

    def new_data(self) -> pin.Data:
        return self.model.createData()


def build_multibody(description: RobotDescription) -> Multibody:
    """The model of ``description``'s URDF, every name checked (see the module docstring)."""
    file = description.file
    try:
        model = pin.buildModelFromUrdf(str(description.urdf))
    except (RuntimeError, ValueError) as err:
        raise RobotDescriptionError(description.urdf, "URDF", f"Pinocchio cannot read it: {err}") from None
    if model.nq != model.nv:
        raise RobotDescriptionError(description.urdf, "joints", f"nq = {model.nq} ≠ nv = {model.nv}: "
                                    "continuous joints are not supported (use revolute with wide limits)")
    joints = []
    for jid in range(1, model.njoints):
        if model.joints[jid].nv != 1:
            raise RobotDescriptionError(description.urdf, f"joint {model.names[jid]}",
                                        "only 1-dof joints are supported on a planar robot")
        joints.append(model.names[jid])
    joints = tuple(joints)

    def index(joint: str, where: str) -> int:
        if joint not in joints:
            raise RobotDescriptionError(file, where, _unknown("joint", joint, joints))
        return joints.index(joint)

    base = tuple(index(j, "[base] joints") for j in description.base_joints)
    motors = tuple(index(m.joint, f"[motors.{m.joint}]") for m in description.motors)
    motion = tuple(index(j, "[motion] joints") for j in description.motion_joints)
    frame_ids = {model.frames[i].name: i for i in range(len(model.frames))}
    contact_frame = {}
    for c in description.contacts:
        if c.frame not in frame_ids:
            raise RobotDescriptionError(file, f"[contacts.{c.name}] frame", _unknown("frame", c.frame, frame_ids))
        contact_frame[c.name] = frame_ids[c.frame]
    for loop in description.loops:
        for f in (loop.frame, loop.to):
            if f != "floor" and f not in frame_ids:
                raise RobotDescriptionError(file, f"[[loops]] {loop.name}", _unknown("frame", f, frame_ids))
    S = np.zeros((model.nv, len(motors)))
    for col, row in enumerate(motors):
        S[row, col] = 1.0
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    lower[list(base)] = -np.inf
    upper[list(base)] = np.inf
    return Multibody(description=description, model=model, joint_names=joints, base_index=base,
                     motor_index=motors, S=S,
                     torque_limit=np.array([m.torque_limit_nm for m in description.motors]),
                     damping=np.array(model.damping, dtype=float), lower=lower, upper=upper,
                     contact_frame=contact_frame, frame_ids=frame_ids, motion_index=motion)


@lru_cache(maxsize=None)
def _load(path: str, mtime_ns: int) -> Multibody:
    return build_multibody(read_description(Path(path)))


def load_multibody(name: str) -> Multibody:
    """The robot ``name`` found by the registry (cached per process and file version)."""
    from pipeline.robots.registry import description_path
    path = description_path(name)
    return _load(str(path), path.stat().st_mtime_ns + path.with_suffix(".urdf").stat().st_mtime_ns
                 if path.with_suffix(".urdf").exists() else path.stat().st_mtime_ns)
