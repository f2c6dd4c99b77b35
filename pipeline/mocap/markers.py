"""Virtual markers of the human two-link model (thesis fig. 4.3) by forward kinematics in PyBullet.

The clip's poses are applied to the DeepMimic humanoid as DeepMimic does
(``resetBasePositionAndOrientation`` + ``resetJointStateMultiDof``), in a private DIRECT client
that is disconnected afterwards, and four points are read off per frame:

- ``head_top``: the top of the head sphere of the ``neck`` link (centre (0, 0.70, 0), radius 0.41);
- ``belly``: the ``root`` link's centre of mass (0, 0.28, 0), the pelvis;
- ``right_toe`` / ``left_toe``: the front-bottom edge of the foot box of each ankle link
  (box centre (0.18, −0.09, 0), size 0.708 × 0.22 × 0.36, so the edge is at (0.534, −0.20, 0));
- ``right_heel`` / ``left_heel`` (``virtual_marker_set`` only): its back-bottom edge (−0.174, −0.20, 0);
- ``right_hip`` / ``left_hip`` (``virtual_marker_set`` only): the hip joints (the pelvis' sides).

Offsets are in the URDF's link frames before ``globalScaling`` (the clip's ``skeleton_scale``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet
import pybullet_data

from pipeline.errors import UnknownNameError
from pipeline.mocap.importer import MotionClip
from pipeline.mocap.marker_set import MarkerTrajectories
from pipeline.mocap.motion import MARKERS
from pipeline.native_output import native_stdout_silenced

MARKER_LINKS: dict[str, dict[str, tuple[str, tuple[float, float, float]]]] = {
    "humanoid/humanoid.urdf": {
        "head_top": ("neck", (0.0, 0.70 + 0.41, 0.0)),
        "belly": ("root", (0.0, 0.28, 0.0)),
        "right_toe": ("right_ankle", (0.18 + 0.708 / 2, -0.09 - 0.22 / 2, 0.0)),
        "left_toe": ("left_ankle", (0.18 + 0.708 / 2, -0.09 - 0.22 / 2, 0.0)),
        "right_heel": ("right_ankle", (0.18 - 0.708 / 2, -0.09 - 0.22 / 2, 0.0)),
        "left_heel": ("left_ankle", (0.18 - 0.708 / 2, -0.09 - 0.22 / 2, 0.0)),
        "right_hip": ("right_hip", (0.0, 0.0, 0.0)),
        "left_hip": ("left_hip", (0.0, 0.0, 0.0)),
    },
}
"""Skeleton → marker name → (link, offset in the link frame, unscaled URDF units)."""

FORWARD_AXIS_LOCAL = np.array([1.0, 0.0, 0.0])
"""The humanoid's forward direction in its root frame (the feet point along +x)."""
MIN_TRAVEL_M = 0.05
"""Below this net root travel over the clip the heading is taken from the root's facing instead."""

VIRTUAL_MARKERS = MARKERS + ("right_heel", "left_heel", "right_hip", "left_hip")
"""The markers of ``virtual_marker_set``: the two-link model's four, the heels, the hip joints."""

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class MarkerTrajectory:
    """Virtual markers per frame, in a z-up world frame aligned with the walk.

    The frame: x forward along the mean heading (horizontal), y to the left, z up; origin at the
    file's origin, so the floor (the file's up = 0 plane, DeepMimic's ground) is z = 0. The body's
    right is −y.

    Fields (F frames):
        positions_m: (F, 4, 3) markers in the order of ``pipeline.mocap.motion.MARKERS`` [m].
        toe_height_m: (F, 2) right and left toe heights above the floor [m].
        heading_file: (3,) the mean heading as a unit vector in the file's frame.
        up_file: (3,) the up direction in the file's frame.
    """

    positions_m: np.ndarray
    toe_height_m: np.ndarray
    heading_file: np.ndarray
    up_file: np.ndarray


def mean_heading(clip: MotionClip) -> np.ndarray:
    """Unit horizontal mean heading in the file's frame.

    The net root travel from the first to the last frame; for a clip travelling less than
    ``MIN_TRAVEL_M`` (in place), the mean of the root's horizontal facing direction.
    """
    up = np.zeros(3)
    up[_AXES[clip.up_axis]] = 1.0
    travel = clip.root_position_m[-1] - clip.root_position_m[0]
    travel = travel - up * (travel @ up)
    if np.linalg.norm(travel) >= MIN_TRAVEL_M:
        return travel / np.linalg.norm(travel)
    facing = _rotate(clip.root_orientation_xyzw, FORWARD_AXIS_LOCAL).mean(axis=0)
    facing = facing - up * (facing @ up)
    return facing / np.linalg.norm(facing)


def _rotate(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(F, 3) the vector ``v`` rotated by each quaternion of (F, 4) ``q_xyzw``."""
    u, w = q_xyzw[:, :3], q_xyzw[:, 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def _forward_kinematics(clip: MotionClip, names: tuple[str, ...]) -> np.ndarray:
    """(F, M, 3) the markers ``names`` in the file's frame [m], by PyBullet forward kinematics."""
    try:
        spec = MARKER_LINKS[clip.skeleton]
    except KeyError:
        raise UnknownNameError("marker skeleton", clip.skeleton, tuple(MARKER_LINKS)) from None
    scale = clip.skeleton_scale
    raw = np.empty((clip.n_frames, len(names), 3))  # file frame
    client = pybullet.connect(pybullet.DIRECT)
    try:
        with native_stdout_silenced():
            body = pybullet.loadURDF(str(Path(pybullet_data.getDataPath()) / clip.skeleton),
                                     globalScaling=scale, useFixedBase=True,
                                     flags=pybullet.URDF_MAINTAIN_LINK_ORDER, physicsClientId=client)
        joint_of, link_of = {}, {}
        for j in range(pybullet.getNumJoints(body, physicsClientId=client)):
            info = pybullet.getJointInfo(body, j, physicsClientId=client)
            joint_of[info[1].decode()] = j
            link_of[info[12].decode()] = j
        links = [link_of[spec[m][0]] for m in names]
        offsets = [tuple(scale * c for c in spec[m][1]) for m in names]
        joints = [joint_of[name] for name in clip.joint_names]
        for k in range(clip.n_frames):
            pybullet.resetBasePositionAndOrientation(body, clip.root_position_m[k].tolist(),
                                                     clip.root_orientation_xyzw[k].tolist(),
                                                     physicsClientId=client)
            for name, j in zip(clip.joint_names, joints):
                pybullet.resetJointStateMultiDof(body, j, clip.joint_rotations[name][k].tolist(),
                                                 physicsClientId=client)
            for i, (link, offset) in enumerate(zip(links, offsets)):
                state = pybullet.getLinkState(body, link, computeForwardKinematics=True,
                                              physicsClientId=client)
                raw[k, i] = pybullet.multiplyTransforms(state[4], state[5], offset, (0, 0, 0, 1),
                                                        physicsClientId=client)[0]
    finally:
        pybullet.disconnect(client)
    return raw


def _walk_frame(clip: MotionClip) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R (3, 3) with columns heading, left, up in the file's frame, heading, up)."""
    up = np.zeros(3)
    up[_AXES[clip.up_axis]] = 1.0
    heading = mean_heading(clip)
    left = np.cross(up, heading)
    return np.stack([heading, left, up], axis=1), heading, up


def virtual_marker_set(clip: MotionClip, names: tuple[str, ...] = VIRTUAL_MARKERS) -> MarkerTrajectories:
    """The clip's virtual markers as a ``MarkerTrajectories`` in the walk frame (x forward, y left,
    z up, floor at z = 0), times at the frames' starts: the same marker layer a recorded file gives."""
    rot, _, _ = _walk_frame(clip)
    positions = _forward_kinematics(clip, names) @ rot
    return MarkerTrajectories(names=tuple(names), positions_m=positions, times_s=clip.frame_t_s,
                              frame_numbers=np.arange(clip.n_frames), source=clip.source, units="m",
                              up_axis="z")


def frame_markers(clip: MotionClip) -> MarkerTrajectory:
    """Forward kinematics of every frame of ``clip`` to the virtual markers (see ``MarkerTrajectory``)."""
    rot, heading, up = _walk_frame(clip)
    positions = _forward_kinematics(clip, MARKERS) @ rot  # (F, 4, 3) in (forward, left, up)
    toe = positions[:, [MARKERS.index("right_toe"), MARKERS.index("left_toe")], 2]
    return MarkerTrajectory(positions_m=positions, toe_height_m=toe, heading_file=heading, up_file=up)
