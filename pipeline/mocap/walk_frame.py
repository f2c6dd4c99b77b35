"""Recorded markers → the walk frame the two-link import reads: x forward, y left, z up, floor z = 0.

A recorded file keeps its own axes (``MarkerTrajectories.up_axis``) and its own origin. Here the
markers are turned about the vertical so that x is the walk's mean heading — the horizontal travel
of the ``belly`` marker over the clip, or, for a clip that travels less than ``MIN_TRAVEL_M``
(in place), the mean facing of the pelvis (forward ⟂ the ``left_hip`` − ``right_hip`` line) — and
shifted so the lowest foot marker of the clip touches z = 0. The files are taken as right-handed
(TRC, C3D and BVH all are), so y = up × x is the body's left.
"""
from __future__ import annotations

import numpy as np

from pipeline.errors import InputError
from pipeline.mocap.marker_set import AXES, MarkerTrajectories
from pipeline.mocap.strides import FOOT_MARKERS

MIN_TRAVEL_M = 0.05
"""Below this horizontal belly travel over the clip the heading is the pelvis' facing instead."""


def walk_heading(markers: MarkerTrajectories) -> np.ndarray:
    """(3,) unit horizontal mean heading in the file's axes (see the module docstring)."""
    up = np.zeros(3)
    up[AXES.index(markers.up_axis)] = 1.0
    belly = markers.marker("belly")
    travel = belly[-1] - belly[0]
    travel = travel - up * (travel @ up)
    if np.linalg.norm(travel) >= MIN_TRAVEL_M:
        return travel / np.linalg.norm(travel)
    if not {"right_hip", "left_hip"} <= set(markers.names):
        raise InputError(f"the clip travels {np.linalg.norm(travel):.3f} m, less than {MIN_TRAVEL_M} m, "
                         f"and has no right_hip / left_hip markers to face by", file=markers.source,
                         field="markers")
    forward = np.cross(markers.marker("left_hip") - markers.marker("right_hip"), up).mean(axis=0)
    forward = forward - up * (forward @ up)
    return forward / np.linalg.norm(forward)


def to_walk_frame(markers: MarkerTrajectories) -> MarkerTrajectories:
    """The same markers in the walk frame (``up_axis`` ``"z"``, metres, floor at z = 0)."""
    up = np.zeros(3)
    up[AXES.index(markers.up_axis)] = 1.0
    heading = walk_heading(markers)
    rot = np.stack([heading, np.cross(up, heading), up], axis=1)  # columns: forward, left, up
    p = markers.positions_m @ rot
    feet = [markers.index(n) for n in FOOT_MARKERS if n in markers.names]
    if feet:
        p[..., 2] -= np.nanmin(p[:, feet, 2])
    return MarkerTrajectories(names=markers.names, positions_m=p, times_s=markers.times_s,
                              frame_numbers=markers.frame_numbers, source=markers.source,
                              units=markers.units, up_axis="z")
