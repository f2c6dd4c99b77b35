"""The human two-link model's angles from virtual markers projected on the frontal plane (thesis ch. 4).

The frontal plane is the vertical plane perpendicular to the walk's mean heading; its axes are the
body's right (lateral, −y of the marker frame) and up (z). In it:

- θ1 = tilt from vertical of the leg link, toes' midpoint → belly, positive when the belly is to the
  right of the toes' midpoint;
- θ2 = angle of the upper-body link, belly → head top, relative to the leg link (same sign), so the
  upper body's absolute tilt is θ1 + θ2.

Stance (thesis §7, condition (a)): the right foot when θ1 > 0, the left when θ1 < 0.
"""
from __future__ import annotations

import numpy as np

from pipeline.mocap.motion import MARKERS

_HEAD, _BELLY, _RTOE, _LTOE = (MARKERS.index(m) for m in ("head_top", "belly", "right_toe", "left_toe"))


def frontal_projection(markers_m: np.ndarray) -> np.ndarray:
    """(F, 4, 2) markers on the frontal plane as (right, up) [m].

    ``markers_m``: (F, 4, 3) in the z-up walk frame of ``pipeline.mocap.markers`` (x forward, y left).
    """
    m = np.asarray(markers_m, dtype=float)
    return np.stack([-m[..., 1], m[..., 2]], axis=-1)


def _tilt(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Angle from vertical of lower → upper on the frontal plane, positive toward the right [rad]."""
    d = upper - lower
    return np.arctan2(d[..., 0], d[..., 1])


def two_link_angles(markers_m: np.ndarray) -> np.ndarray:
    """(F, 2) θ1, θ2 [rad] from (F, 4, 3) markers in the z-up walk frame (see module docstring)."""
    p = frontal_projection(markers_m)
    toes = 0.5 * (p[:, _RTOE] + p[:, _LTOE])
    theta1 = _tilt(toes, p[:, _BELLY])
    theta2 = _tilt(p[:, _BELLY], p[:, _HEAD]) - theta1
    return np.stack([theta1, theta2], axis=1)


def stance_from_theta(theta1_rad: np.ndarray) -> np.ndarray:
    """Stance per sample, int8: +1 right foot (θ1 ≥ 0), −1 left foot (θ1 < 0)."""
    return np.where(np.asarray(theta1_rad) >= 0.0, 1, -1).astype(np.int8)


def stance_agreement(theta_rad: np.ndarray, stance_feet: np.ndarray) -> float:
    """Fraction of frames where sign(θ1) names the foot that bears the weight.

    ``theta_rad``: (F, 2) or (F,) θ1 [rad]; ``stance_feet``: (F,) +1 right, −1 left, from the feet
    (``pipeline.mocap.strides``: the lower, slower foot). Near 1 confirms the thesis' convention
    (right stance when θ1 > 0); near 0 the opposite; near 0.5 θ1 does not follow the feet.
    """
    theta = np.asarray(theta_rad, dtype=float)
    theta1 = theta[:, 0] if theta.ndim == 2 else theta
    return float(np.mean(np.asarray(stance_feet) == stance_from_theta(theta1)))
