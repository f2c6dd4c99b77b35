"""A planar pivot robot loaded from its URDF into Pinocchio, with the indices the solvers need."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from pipeline.robots.registry import body, description, generated_names, urdf_path
from pipeline.robots.tapdance_urdf import TapDanceBody

RIGHT, LEFT = +1, -1
"""Stance labels: right-foot stance (θ1 > 0) and left-foot stance (θ1 < 0)."""


@dataclass(frozen=True)
class RobotModel:
    """Pinocchio model of a planar-base two-link body and what the dynamics code needs of it.

    Configuration q = (x, z, θ1, θ2) [m, m, rad, rad]: base slides, leg tilt, head angle; v, a alike.
    Minimal coordinates in stance: θ = (θ1, θ2). The input is the head torque τ [N·m].

    Attributes:
        name: robot name; params: its physical parameters (generated bodies; None for a robot
            added by its files).
        model: the Pinocchio model (do not mutate); nq = nv = 4.
        foot_frame: {RIGHT: frame id, LEFT: frame id} of the contact points.
        foot_local: {RIGHT: (2,), LEFT: (2,)} contact point in the leg frame (x, z) [m].
        actuation: (nv,) Sᵀ — the generalised force of a unit head torque.
        damping: (nv,) viscous joint damping [N·m·s/rad] (from the URDF), a generalised force −D v.
        head_limits_rad: (lower, upper) head joint range [rad].
    """

    name: str
    params: TapDanceBody | None
    model: pin.Model
    foot_frame: dict
    foot_local: dict
    actuation: np.ndarray
    damping: np.ndarray
    head_limits_rad: tuple

    @property
    def nv(self) -> int:
        return self.model.nv

    torque_limit: float = 1.5

    @property
    def torque_limit_nm(self) -> float:
        """The head motor's |τ| limit [N·m], from the robot's description."""
        return float(self.torque_limit)

    def new_data(self) -> pin.Data:
        return self.model.createData()


@lru_cache(maxsize=None)
def load_robot(name: str) -> RobotModel:
    """Load robot ``name`` (a two-link planar body with the joints and foot frames below) from its
    URDF and description (cached per process)."""
    params = body(name) if name in generated_names() else None
    motors = description(name).motors
    model = pin.buildModelFromUrdf(str(urdf_path(name)))
    expected = ["universe", "slide_x", "slide_z", "tilt", "head_joint"]
    if list(model.names) != expected:
        raise ValueError(f"{urdf_path(name).name}: joints {list(model.names)}, expected {expected}")
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    frames, local = {}, {}
    leg = model.frames[model.getFrameId("leg")]
    for side, fname in ((RIGHT, "right_foot"), (LEFT, "left_foot")):
        fid = model.getFrameId(fname)
        frames[side] = fid
        placement = model.frames[fid].placement  # relative to the parent joint (tilt)
        local[side] = np.array([placement.translation[0], placement.translation[2]])
    del leg
    actuation = np.zeros(model.nv)
    actuation[3] = 1.0
    if len(motors) != 1 or motors[0].joint != "head_joint":
        raise ValueError(f"{urdf_path(name).name}: a two-link body has one motor, at head_joint")
    return RobotModel(name=name, params=params, model=model, foot_frame=frames, foot_local=local,
                      torque_limit=motors[0].torque_limit_nm,
                      actuation=actuation, damping=np.array(model.damping, dtype=float),
                      head_limits_rad=(float(model.lowerPositionLimit[3]),
                                       float(model.upperPositionLimit[3])))
