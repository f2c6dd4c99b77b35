"""Gaps in marker trajectories: found, filled by a cubic spline up to a bound, or refused.

A gap is a run of frames in which one marker is missing (NaN). It is filled when the marker is
seen on both sides and the time it is unseen (from its last sample before to its first after)
is at most ``max_gap_s``; a longer gap, or one at the start or end of the clip (nothing to
interpolate towards), is refused with the marker and the file's frame numbers named.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import CubicSpline

from pipeline.errors import InputError
from pipeline.mocap.marker_set import MarkerTrajectories

DEFAULT_MAX_GAP_S = 0.1
"""Longest gap filled by default [s]: 10 frames at 100 Hz, a fifth of a walking stance."""


@dataclass(frozen=True)
class Gap:
    """One run of missing frames of one marker.

    Fields:
        marker: the marker's name.
        first_frame / last_frame: the file's frame numbers of the first and last missing frame.
        unseen_s: time from the last sample before the gap to the first after it [s]
            (infinite for a gap at the start or end of the clip).
    """

    marker: str
    first_frame: int
    last_frame: int
    unseen_s: float


def find_gaps(markers: MarkerTrajectories) -> tuple[Gap, ...]:
    """Every gap of every marker, in marker order then time."""
    gaps = []
    missing = markers.missing
    t = markers.times_s
    for m, name in enumerate(markers.names):
        miss = missing[:, m]
        if not miss.any():
            continue
        edges = np.diff(np.concatenate(([0], miss.astype(np.int8), [0])))
        for start, stop in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]):
            inside = start > 0 and stop < markers.n_frames
            unseen = float(t[stop] - t[start - 1]) if inside else float("inf")
            gaps.append(Gap(marker=name, first_frame=int(markers.frame_numbers[start]),
                            last_frame=int(markers.frame_numbers[stop - 1]), unseen_s=unseen))
    return tuple(gaps)


def fill_gaps(markers: MarkerTrajectories, max_gap_s: float = DEFAULT_MAX_GAP_S
              ) -> tuple[MarkerTrajectories, tuple[Gap, ...]]:
    """(markers with every gap filled, the gaps filled); ``InputError`` for a gap it cannot fill.

    Each marker's coordinates are interpolated by one cubic spline (not-a-knot) through all of its
    samples; a marker seen in fewer than 4 frames, a gap longer than ``max_gap_s`` [s] or a gap
    at either end of the clip raises ``InputError`` naming the file, the first missing frame (the
    file's number) and the marker.
    """
    gaps = find_gaps(markers)
    for gap in gaps:
        if not np.isfinite(gap.unseen_s):
            where = "start" if gap.first_frame == int(markers.frame_numbers[0]) else "end"
            raise InputError(f"marker {gap.marker} is missing from frame {gap.first_frame} to "
                             f"{gap.last_frame}, at the {where} of the clip: nothing to interpolate "
                             f"towards (cut the clip to frames where it is seen)", file=markers.source,
                             frame=gap.first_frame, field=gap.marker)
        if gap.unseen_s > max_gap_s:
            raise InputError(f"marker {gap.marker} is missing from frame {gap.first_frame} to "
                             f"{gap.last_frame} (unseen for {gap.unseen_s:.3f} s), longer than the "
                             f"{max_gap_s:g} s gap bound", file=markers.source, frame=gap.first_frame,
                             field=gap.marker)
    if not gaps:
        return markers, gaps
    positions = markers.positions_m.copy()
    t = markers.times_s
    for m in sorted({markers.index(g.marker) for g in gaps}):
        seen = ~markers.missing[:, m]
        if seen.sum() < 4:
            raise InputError(f"marker {markers.names[m]} is seen in only {int(seen.sum())} frames",
                             file=markers.source, field=markers.names[m])
        spline = CubicSpline(t[seen], positions[seen, m], axis=0)
        positions[~seen, m] = spline(t[~seen])
    return replace(markers, positions_m=positions), gaps
