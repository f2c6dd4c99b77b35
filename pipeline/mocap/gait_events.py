"""Gait events from the heel and toe markers: heel strikes, toe offs, and each foot's contact.

A foot marker is *down* in a frame when it is within ``height_tol_m`` of its own lowest height
over the clip (a marker sits some millimetres above the floor) and its horizontal speed is below
``speed_tol_m_s``. A foot is in contact while its heel or its toe is down. A heel strike is the
first frame of a contact phase, a toe off its last; a phase cut by the clip's start or end has no
event at that end. Phases and gaps shorter than ``min_phase_s`` are merged away.

Defaults: 30 mm, 1.0 m/s (heel speed falls from ≈ 4 m/s in swing to < 0.2 m/s within two frames
of touching down; the toe leaves the floor at ≈ 0.8 m/s and is at ≈ 2.5 m/s one frame later);
0.05 s. Speeds by central differences of the raw positions (no filter: the events are read at
frame resolution).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from pipeline.mocap.marker_set import AXES, MarkerTrajectories

SIDES = ("right", "left")
DEFAULT_HEIGHT_TOL_M = 0.03
DEFAULT_SPEED_TOL_M_S = 1.0
DEFAULT_MIN_PHASE_S = 0.05


@dataclass(frozen=True)
class GaitEvent:
    """One event: ``side`` "right" | "left", ``kind`` "heel_strike" | "toe_off", the frame index
    (array index), the file's frame number and its time [s]."""

    side: str
    kind: str
    index: int
    frame: int
    time_s: float


@dataclass(frozen=True)
class GaitEvents:
    """Contact per frame and the events of a clip (T frames).

    Fields:
        times_s: (T,) frame times [s].
        contact: (T, 2) bool, the right and left foot on the floor.
        events: every event in time order.
    """

    times_s: np.ndarray
    contact: np.ndarray
    events: tuple[GaitEvent, ...]

    def times(self, side: str, kind: str) -> np.ndarray:
        """Times [s] of one side's events of one kind."""
        return np.array([e.time_s for e in self.events if e.side == side and e.kind == kind])


def _down(p: np.ndarray, t: np.ndarray, up: int, height_tol_m: float, speed_tol_m_s: float) -> np.ndarray:
    height = p[:, up] - p[:, up].min()
    speed = np.linalg.norm(np.gradient(np.delete(p, up, axis=1), t, axis=0), axis=1)
    return (height < height_tol_m) & (speed < speed_tol_m_s)


def _clean(mask: np.ndarray, t: np.ndarray, min_phase_s: float) -> np.ndarray:
    """Merge runs (of either value) shorter than ``min_phase_s`` into their neighbours."""
    mask = mask.copy()
    for value in (False, True):            # close short gaps first, then drop short phases
        edges = np.diff(np.concatenate(([False], mask == value, [False])).astype(int))
        runs = zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0])
        for start, stop in runs:
            inside = start > 0 and stop < len(mask)
            if inside and t[stop - 1] - t[start] < min_phase_s:
                mask[start:stop] = not value
    return mask


def detect_gait_events(markers: MarkerTrajectories, mapping: Mapping[str, str],
                       height_tol_m: float = DEFAULT_HEIGHT_TOL_M,
                       speed_tol_m_s: float = DEFAULT_SPEED_TOL_M_S,
                       min_phase_s: float = DEFAULT_MIN_PHASE_S) -> GaitEvents:
    """Events of ``markers`` from the heel and toe markers ``mapping`` names (keys
    ``right_heel``, ``right_toe``, ``left_heel``, ``left_toe``; other keys are ignored)."""
    up = AXES.index(markers.up_axis)
    t = markers.times_s
    contact = np.zeros((markers.n_frames, 2), dtype=bool)
    events = []
    for k, side in enumerate(SIDES):
        down = [_down(markers.marker(mapping[f"{side}_{part}"]), t, up, height_tol_m, speed_tol_m_s)
                for part in ("heel", "toe")]
        on = _clean(down[0] | down[1], t, min_phase_s)
        contact[:, k] = on
        edges = np.diff(on.astype(int))
        for i in np.nonzero(edges == 1)[0] + 1:
            events.append(GaitEvent(side, "heel_strike", int(i), int(markers.frame_numbers[i]), float(t[i])))
        for i in np.nonzero(edges == -1)[0]:
            events.append(GaitEvent(side, "toe_off", int(i), int(markers.frame_numbers[i]), float(t[i])))
    events.sort(key=lambda e: (e.time_s, e.side))
    return GaitEvents(times_s=t.copy(), contact=contact, events=tuple(events))
