"""What the reports' Rerun recordings (``run.rrd``) share: the application id, the timeline ``"t"``
(duration, seconds), decimation to at most ``max_rate_hz`` samples per second, a cycle repeated
over a duration (``periodic_schedule``), scalar and line-strip columns, and the two-link bodies'
drawing.

Drawing needs only three lengths of the robot (``RobotGeometry``) and its configuration
q = (x, z, θ1, θ2): (x, z) is the leg link's origin, midway between the feet, in the world's
x–z (frontal) plane; the leg link is rotated by θ1 about the world y axis, the head by θ1 + θ2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import rerun as rr

APP_ID = "motion-convert"
TIMELINE = "t"


@dataclass(frozen=True)
class RobotGeometry:
    """The robot lengths needed to draw it (drawing only; the dynamics use the robot model).

    Attributes:
        foot_spacing_m: distance between the two feet along the leg link's x axis [m].
        leg_length_m: l1, from the feet midpoint up the leg to the head joint [m].
        head_com_m: l3, from the head joint to the head's centre of mass [m].
    """

    foot_spacing_m: float = 0.06
    leg_length_m: float = 0.21
    head_com_m: float = 0.11


def robot_points(q: np.ndarray, geometry: RobotGeometry) -> dict[str, np.ndarray]:
    """World points of the robot for configurations q = (x, z, θ1, θ2, …), shape (..., ≥4).

    Returns (..., 3) arrays: "right_foot", "left_foot" (at ±w/2 on the leg link's x axis; the
    right foot is on +x so it is the lower one when θ1 > 0), "base" (feet midpoint), "head_joint"
    (l1 up the leg), "head_com" (l3 along the head, at θ1 + θ2 from vertical).
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1] < 4:
        raise ValueError(f"q needs (x, z, θ1, θ2) in its last axis, got shape {q.shape}")
    x, z, t1, t2 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    zero = np.zeros_like(x)
    base = np.stack([x, zero, z], axis=-1)
    lateral = np.stack([np.cos(t1), zero, -np.sin(t1)], axis=-1)  # leg link x axis
    up = np.stack([np.sin(t1), zero, np.cos(t1)], axis=-1)  # leg link z axis
    head_dir = np.stack([np.sin(t1 + t2), zero, np.cos(t1 + t2)], axis=-1)
    half = 0.5 * geometry.foot_spacing_m
    head_joint = base + geometry.leg_length_m * up
    return {
        "right_foot": base + half * lateral,
        "left_foot": base - half * lateral,
        "base": base,
        "head_joint": head_joint,
        "head_com": head_joint + geometry.head_com_m * head_dir,
    }


def configuration_from_theta(theta: np.ndarray, geometry: RobotGeometry) -> np.ndarray:
    """q = (x, z, θ1, θ2) with the stance foot (right when θ1 > 0) pinned at the world origin.

    For drawing runs whose configuration lacks the base coordinates. theta: (T, 2) → (T, 4).
    """
    theta = np.asarray(theta, dtype=float).reshape(-1, 2)
    t1 = theta[:, 0]
    side = np.where(t1 >= 0.0, 1.0, -1.0)  # +1: right foot (+w/2) is the pivot
    half = 0.5 * geometry.foot_spacing_m
    x = -side * half * np.cos(t1)
    z = side * half * np.sin(t1)
    return np.column_stack([x, z, theta])


def link_strips(q: np.ndarray, geometry: RobotGeometry) -> np.ndarray:
    """The three line strips of each configuration: (..., ≥4) → (..., 3, 2, 3).

    Strip 0: stance foot (the lower one) → other foot; 1: feet midpoint → head joint (leg);
    2: head joint → head CoM.
    """
    p = robot_points(q, geometry)
    right_stance = (p["right_foot"][..., 2] <= p["left_foot"][..., 2])[..., None]
    stance = np.where(right_stance, p["right_foot"], p["left_foot"])
    swing = np.where(right_stance, p["left_foot"], p["right_foot"])
    return np.stack([np.stack([stance, swing], axis=-2),
                     np.stack([p["base"], p["head_joint"]], axis=-2),
                     np.stack([p["head_joint"], p["head_com"]], axis=-2)], axis=-3)


def decimate(t_s: np.ndarray, max_rate_hz: float) -> np.ndarray:
    """Indices of the first sample in each 1/max_rate_hz time bin (≤ max_rate_hz samples per second)."""
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    bins = np.floor((t - t[0]) * float(max_rate_hz) + 1e-9).astype(np.int64)
    _, first = np.unique(bins, return_index=True)
    return np.sort(first)


def _cycle_samples(t_s: np.ndarray, period_s: float) -> np.ndarray:
    """Indices of one cycle's samples with t in [0, period), duplicates (switch knots) removed."""
    t = np.asarray(t_s, dtype=float)
    keep = np.flatnonzero(t < period_s - 1e-12)
    if keep.size == 0:
        return keep
    _, first = np.unique(t[keep], return_index=True)
    return keep[np.sort(first)]


def periodic_schedule(t_s: np.ndarray, period_s: float, duration_s: float,
                      max_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(sample index, time) pairs repeating one cycle's samples over [0, duration], decimated."""
    idx = _cycle_samples(t_s, period_s)
    if idx.size == 0 or not (period_s > 0):
        return np.zeros(0, dtype=int), np.zeros(0)
    n_cycles = max(1, int(math.ceil(duration_s / period_s - 1e-9)))
    t0 = np.asarray(t_s, dtype=float)[idx]
    times = (t0[None, :] + period_s * np.arange(n_cycles)[:, None]).reshape(-1)
    which = np.tile(idx, n_cycles)
    inside = times <= max(duration_s, period_s) + 1e-12
    times, which = times[inside], which[inside]
    sel = decimate(times, max_rate_hz)
    return which[sel], times[sel]


def log_scalars(rec: rr.RecordingStream, path: str, t_s: np.ndarray, values: np.ndarray) -> None:
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size == 0:
        return
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t_s, dtype=float))],
                     columns=rr.Scalars.columns(scalars=values))


def log_strips(rec: rr.RecordingStream, path: str, t_s: np.ndarray, strips: np.ndarray,
            colors: np.ndarray, radius: float) -> None:
    """Line strips per time sample as one column; strips: (T, S, P, 3). Style logged once, static."""
    strips = np.asarray(strips, dtype=float)
    if strips.shape[0] == 0:
        return
    n, per = strips.shape[0], strips.shape[1]
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t_s, dtype=float))],
                     columns=rr.LineStrips3D.columns(strips=list(strips.reshape(n * per, *strips.shape[2:])))
                     .partition(np.full(n, per)))
    rec.log(path, rr.LineStrips3D.from_fields(colors=colors, radii=np.full(per, radius)), static=True)


LINK_COLORS = np.array([[200, 120, 40], [60, 110, 200], [200, 60, 60]], dtype=np.uint8)
