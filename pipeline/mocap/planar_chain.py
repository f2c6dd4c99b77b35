"""Kinematics of a planar 7-link body in the sagittal plane (x forward, z up; angles about y).

The chain is the biped's (``pipeline/robots/biped7_urdf.py``) and uses its joint names and signs:

    q = (x, z, pitch, right_hip, right_knee, right_ankle, left_hip, left_knee, left_ankle)

(x, z) is the hip (the base) [m]; angles [rad] turn +z toward +x. The torso points along
(sin a, cos a) with a = pitch; a thigh hangs along (−sin a, −cos a) with a = pitch + hip, its shank
with a = pitch + hip + knee; a foot is rigid, turned by a = pitch + hip + knee + ankle from its
flat pose, in which its heel and toe sit at ``heel_m`` and ``toe_m`` from the ankle. So pitch > 0
leans forward, hip > 0 extends, knee > 0 flexes, ankle > 0 points the toe down.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

JOINTS = ("slide_x", "slide_z", "pitch", "right_hip", "right_knee", "right_ankle",
          "left_hip", "left_knee", "left_ankle")
"""The coordinates of q, in order (the biped's joint names)."""
SIDES = ("right", "left")
POINTS = ("hip", "shoulder", "right_knee", "right_ankle", "right_heel", "right_toe",
          "left_knee", "left_ankle", "left_heel", "left_toe")
"""The chain's landmarks, in the order ``points`` returns them."""


@dataclass(frozen=True)
class ChainGeometry:
    """Segment lengths [m] and each foot's heel and toe in its flat pose, relative to its ankle.

    Attributes:
        torso_m: hip → shoulder; thigh_m: hip → knee; shank_m: knee → ankle.
        heel_m, toe_m: {"right", "left"} → (2,) (forward, up) offset from the ankle [m].
    """

    torso_m: float
    thigh_m: float
    shank_m: float
    heel_m: dict
    toe_m: dict


def _up(a: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(a), np.cos(a)], axis=-1)


def _rot(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(a) v for (…,) angles and a (2,) vector: (u cos a + w sin a, −u sin a + w cos a)."""
    c, s = np.cos(a), np.sin(a)
    return np.stack([v[0] * c + v[1] * s, -v[0] * s + v[1] * c], axis=-1)


def _rot_d(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """d/da R(a) v."""
    c, s = np.cos(a), np.sin(a)
    return np.stack([-v[0] * s + v[1] * c, -v[0] * c - v[1] * s], axis=-1)


def link_angles(q: np.ndarray) -> dict[str, np.ndarray]:
    """Absolute angles [rad] of the torso and each side's thigh, shank and foot, for (…, 9) q."""
    out = {"torso": q[..., 2]}
    for k, side in enumerate(SIDES):
        hip, knee, ankle = q[..., 3 + 3 * k], q[..., 4 + 3 * k], q[..., 5 + 3 * k]
        out[f"{side}_thigh"] = q[..., 2] + hip
        out[f"{side}_shank"] = out[f"{side}_thigh"] + knee
        out[f"{side}_foot"] = out[f"{side}_shank"] + ankle
    return out


def points(q: np.ndarray, geom: ChainGeometry) -> np.ndarray:
    """(…, 10, 2) world (x, z) of the ``POINTS`` landmarks [m] for (…, 9) q."""
    a = link_angles(q)
    hip = q[..., :2]
    out = [hip, hip + geom.torso_m * _up(a["torso"])]
    for side in SIDES:
        knee = hip - geom.thigh_m * _up(a[f"{side}_thigh"])
        ankle = knee - geom.shank_m * _up(a[f"{side}_shank"])
        out += [knee, ankle, ankle + _rot(a[f"{side}_foot"], geom.heel_m[side]),
                ankle + _rot(a[f"{side}_foot"], geom.toe_m[side])]
    return np.stack(out, axis=-2)


def points_jacobian(q: np.ndarray, geom: ChainGeometry) -> np.ndarray:
    """(20, 9) d points / dq at one configuration q (9,), rows (x, z) of each landmark in order."""
    a = link_angles(q)
    J = np.zeros((10, 2, 9))
    J[:, 0, 0] = 1.0            # every point moves with the hip
    J[:, 1, 1] = 1.0
    d_torso = geom.torso_m * np.array([np.cos(a["torso"]), -np.sin(a["torso"])])
    J[1, :, 2] = d_torso
    for k, side in enumerate(SIDES):
        base = 2 + 4 * k
        pitch, hip, knee, ankle = 2, 3 + 3 * k, 4 + 3 * k, 5 + 3 * k
        d_thigh = -geom.thigh_m * np.array([np.cos(a[f"{side}_thigh"]), -np.sin(a[f"{side}_thigh"])])
        d_shank = -geom.shank_m * np.array([np.cos(a[f"{side}_shank"]), -np.sin(a[f"{side}_shank"])])
        d_heel = _rot_d(a[f"{side}_foot"], geom.heel_m[side])
        d_toe = _rot_d(a[f"{side}_foot"], geom.toe_m[side])
        for point, terms in ((base, [d_thigh]), (base + 1, [d_thigh, d_shank]),
                             (base + 2, [d_thigh, d_shank, d_heel]), (base + 3, [d_thigh, d_shank, d_toe])):
            # a joint moves every segment below it: thigh terms from pitch and hip, shank terms
            # from pitch, hip and knee, foot terms from all four
            for depth, term in enumerate(terms):
                for joint in (pitch, hip, knee, ankle)[:depth + 2]:
                    J[point, :, joint] += term
    return J.reshape(20, 9)
