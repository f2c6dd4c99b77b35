"""Strides from the feet: which foot bears the weight in each frame, the stance changes, one stride.

Format-neutral: reads a ``MarkerTrajectories`` holding ``right_toe``, ``left_toe``,
``right_heel`` and ``left_heel`` (any up axis). The stance foot is the lower, slower one: per
frame each foot scores its height above the floor (its lower marker, the floor being the lowest
foot point of the clip) plus ``SPEED_HORIZON_S`` × its horizontal speed, and the lower score
bears the weight. Stance phases shorter than ``min_phase_s`` are merged into their neighbours.
A stride runs from a left→right stance change (the right foot takes the weight) to the next one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import InputError
from pipeline.mocap.marker_set import AXES, MarkerTrajectories

FOOT_MARKERS = ("right_toe", "left_toe", "right_heel", "left_heel")
"""The markers the stride detection reads."""
SPEED_HORIZON_S = 0.1
"""Weight of a foot's horizontal speed against its height [s]: a foot moving 0.5 m/s counts as 5 cm
higher. Chosen so that a swing foot passing low over the floor still scores above the stance foot."""
DEFAULT_MIN_PHASE_S = 0.1
"""Shortest stance phase kept [s] (a human's single stance lasts 0.25–0.5 s; shorter flickers merge)."""


@dataclass(frozen=True)
class Strides:
    """Stance per frame and the strides found in it.

    Fields (T frames):
        stance: (T,) int8, +1 right foot bears the weight, −1 left (after merging short phases).
        right_on: (R,) frame indices where the right foot takes the weight (left→right changes).
        left_on: (L,) frame indices where the left foot takes the weight (right→left changes).
        strides: (S, 2) [start, stop) frame indices of each stride: start at a left→right change,
            stop at the next one (frame ``stop`` starts the next stride).
        cyclic: whether the clip was read as a loop (changes across its end counted).
    """

    stance: np.ndarray
    right_on: np.ndarray
    left_on: np.ndarray
    strides: np.ndarray
    cyclic: bool


def _horizontal_speed(p: np.ndarray, t: np.ndarray, up: int, cyclic: bool, period_s: float) -> np.ndarray:
    """(T,) horizontal speed [m/s] of (T, 3) positions by central differences (cyclic for a loop)."""
    h = np.delete(p, up, axis=1)
    if cyclic:
        dt = np.diff(np.concatenate([t, [t[0] + period_s]]))
        d = np.diff(np.concatenate([h, h[:1]]), axis=0)
        v = d / dt[:, None]
        speed = np.linalg.norm(0.5 * (v + np.roll(v, 1, axis=0)), axis=1)
    else:
        speed = np.linalg.norm(np.gradient(h, t, axis=0), axis=1)
    return speed


def stance_scores(markers: MarkerTrajectories, cyclic: bool = False, period_s: float | None = None
                  ) -> np.ndarray:
    """(T, 2) right and left foot scores [m]: height above the floor + SPEED_HORIZON_S × speed.

    For a loop (``cyclic``) the speed of the last frame uses the first one, ``period_s`` after
    frame 0 (the clip's duration); the toe and heel must be filled (no NaN).
    """
    up = AXES.index(markers.up_axis)
    feet = [markers.marker(n) for n in FOOT_MARKERS]
    if any(np.isnan(f).any() for f in feet):
        raise InputError("foot markers have gaps: fill them before looking for strides",
                         file=markers.source, field="feet")
    rt, lt, rh, lh = feet
    floor = min(f[:, up].min() for f in feet)
    t = markers.times_s
    period = float(period_s) if period_s is not None else float(t[-1] - t[0])
    scores = []
    for toe, heel in ((rt, rh), (lt, lh)):
        height = np.minimum(toe[:, up], heel[:, up]) - floor
        speed = _horizontal_speed(0.5 * (toe + heel), t, up, cyclic, period)
        scores.append(height + SPEED_HORIZON_S * speed)
    return np.stack(scores, axis=1)


def _merge_short(stance: np.ndarray, t: np.ndarray, min_phase_s: float, cyclic: bool) -> np.ndarray:
    """Phases shorter than ``min_phase_s`` take the stance of the phase before them."""
    s = stance.copy()
    dt = np.median(np.diff(t)) if t.size > 1 else 0.0
    while True:
        change = np.nonzero(s != np.roll(s, 1))[0] if cyclic else np.nonzero(np.diff(s))[0] + 1
        if not cyclic:
            change = np.concatenate([[0], change])
        if change.size < 2:
            return s
        bounds = np.concatenate([change, [change[0] + s.size if cyclic else s.size]])
        lengths = np.diff(bounds) * dt
        k = int(np.argmin(lengths))
        if lengths[k] >= min_phase_s:
            return s
        idx = np.arange(bounds[k], bounds[k + 1]) % s.size
        before = s[(bounds[k] - 1) % s.size] if (cyclic or bounds[k] > 0) else s[bounds[k + 1] % s.size]
        s[idx] = before


def find_strides(markers: MarkerTrajectories, cyclic: bool = False, period_s: float | None = None,
                 min_phase_s: float = DEFAULT_MIN_PHASE_S) -> Strides:
    """Stance per frame and the strides of ``markers`` (see the module docstring).

    For a loop (``cyclic``, e.g. a DeepMimic ``wrap`` clip without its closing frame), a stance
    change between the last frame and the first counts, and a stride may run across the end.
    """
    score = stance_scores(markers, cyclic, period_s)
    stance = np.where(score[:, 0] <= score[:, 1], 1, -1).astype(np.int8)
    stance = _merge_short(stance, markers.times_s, min_phase_s, cyclic)
    prev = np.roll(stance, 1)
    changes = np.nonzero(stance != prev)[0]
    if not cyclic:
        changes = changes[changes > 0]
    right_on = changes[stance[changes] > 0]
    left_on = changes[stance[changes] < 0]
    if cyclic and right_on.size:
        stops = np.concatenate([right_on[1:], [right_on[0] + stance.size]])
    else:
        stops = right_on[1:]
    strides = np.stack([right_on[:stops.size], stops], axis=1) if stops.size else np.zeros((0, 2), int)
    return Strides(stance=stance, right_on=right_on, left_on=left_on, strides=strides.astype(int),
                   cyclic=cyclic)


def closing_gap_m(markers: MarkerTrajectories, start: int, stop: int) -> float:
    """RMS over markers of the shape mismatch [m] between frame ``start`` and frame ``stop``.

    Each frame's markers are taken about their centroid, so the distance travelled does not count;
    ``stop`` may be ``n_frames`` or more for a loop (taken modulo the clip's frames).
    """
    a = markers.positions_m[start % markers.n_frames]
    b = markers.positions_m[stop % markers.n_frames]
    a = a - np.nanmean(a, axis=0)
    b = b - np.nanmean(b, axis=0)
    return float(np.sqrt(np.nanmean(np.sum((a - b) ** 2, axis=1))))


def heading_yaw_rad(markers: MarkerTrajectories, stance: np.ndarray) -> np.ndarray:
    """(T,) unwrapped yaw [rad] of the body's heading about the up axis.

    From the pelvis when the markers hold ``right_hip`` and ``left_hip`` (forward ⟂ the hip line),
    else from the stance foot's heel → toe direction (``stance``: (T,) +1 right, −1 left).
    """
    up = AXES.index(markers.up_axis)
    plane = [i for i in range(3) if i != up]
    if "right_hip" in markers.names and "left_hip" in markers.names:
        axis = np.zeros(3)
        axis[up] = 1.0
        lateral = markers.marker("left_hip") - markers.marker("right_hip")
        d = np.cross(lateral, axis)[:, plane]
    else:
        right = (markers.marker("right_toe") - markers.marker("right_heel"))[:, plane]
        left = (markers.marker("left_toe") - markers.marker("left_heel"))[:, plane]
        d = np.where((np.asarray(stance) > 0)[:, None], right, left)
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


STRIDE_CHOICES = ("auto", "whole", "first", "best")
"""``stride`` choices besides an index: ``whole`` the clip is the cycle (a loop), ``first`` the first
complete stride, ``best`` the best-closing one, ``auto`` the whole loop when it holds exactly one
stride, else the best-closing stride."""


def choose_stride(found: Strides, markers: MarkerTrajectories, choice: str | int, loop: bool
                  ) -> tuple[int, int, str]:
    """(start, stop, how) frame indices of the cycle to use (``stop`` may pass the end of a loop).

    ``choice``: one of ``STRIDE_CHOICES`` or the index of a stride in ``found.strides``. Raises
    ``InputError`` when the clip has no complete stride (or not the one asked for).
    """
    n = markers.n_frames
    one_loop = loop and found.right_on.size == 1 and found.left_on.size == 1
    if choice == "whole" or (choice == "auto" and one_loop):
        if not loop:
            raise InputError("stride = 'whole' needs a clip that loops (DeepMimic Loop = 'wrap')",
                             file=markers.source, field="stride")
        return 0, n, "the whole loop"
    if found.strides.shape[0] == 0:
        raise InputError(f"no recognisable stride: the right foot takes the weight "
                         f"{found.right_on.size} time(s) and the left {found.left_on.size} time(s) "
                         f"(frames {_frames(markers, found.right_on)} and {_frames(markers, found.left_on)}); "
                         f"a stride needs the right foot to take the weight twice with the left in "
                         f"between", file=markers.source, field="feet")
    strides = found.strides
    if isinstance(choice, int):
        if not 0 <= choice < strides.shape[0]:
            raise InputError(f"stride {choice} asked for, the clip has {strides.shape[0]} "
                             f"(0 … {strides.shape[0] - 1})", file=markers.source, field="stride")
        k, how = choice, f"stride {choice}"
    elif choice == "first":
        k, how = 0, "the first stride"
    else:
        gaps = [closing_gap_m(markers, a, b) for a, b in strides]
        k = int(np.argmin(gaps))
        how = f"the best-closing stride ({k} of {strides.shape[0]})"
    a, b = (int(v) for v in strides[k])
    return a, b, how


def _frames(markers: MarkerTrajectories, idx: np.ndarray) -> str:
    return "[" + ", ".join(str(int(markers.frame_numbers[i])) for i in idx) + "]"
