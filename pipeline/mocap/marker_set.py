"""The format-neutral marker artefact: named 3-D marker trajectories, in metres, gaps as NaN.

Every marker reader (TRC, C3D, BVH joint positions, the DeepMimic clips' virtual markers)
returns a ``MarkerTrajectories``; everything downstream (gap filling, gait events, inverse
kinematics) reads only this. Positions stay in the file's own axes (``up_axis`` says which is
vertical); only the length unit is converted to metres, and the unit the file stated is kept.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from pipeline.errors import InputError, UnknownNameError

LENGTH_UNITS_M: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "dm": 1e-1, "m": 1.0}
"""Length unit as a file states it → metres per unit."""
AXES = ("x", "y", "z")
MAX_SPREAD_M = 10.0
"""Largest plausible extent of one frame's markers [m]: a larger cloud means the unit is wrong."""
MIN_SPREAD_M = 0.05
"""Smallest plausible extent of a body's markers [m] (a 1 : 20 model is still ≥ 5 cm)."""


def metres_per_unit(unit: str, file: str | None = None, field: str | None = None) -> float:
    """Metres per ``unit`` (``mm``, ``cm``, ``dm``, ``m``; case-insensitive).

    Raises ``InputError`` naming ``file`` and ``field`` for any other unit.
    """
    key = str(unit).strip().lower()
    if key in ("millimeters", "millimetres"):
        key = "mm"
    elif key in ("meters", "metres"):
        key = "m"
    if key not in LENGTH_UNITS_M:
        raise InputError(f"unknown length unit {unit!r}; known: {', '.join(LENGTH_UNITS_M)}",
                         file=file, field=field)
    return LENGTH_UNITS_M[key]


@dataclass(frozen=True)
class MarkerTrajectories:
    """Marker positions over time as read from one file (T frames, M markers).

    Fields:
        names: (M,) marker names as in the file (unique).
        positions_m: (T, M, 3) positions in the file's axes [m]; NaN (all three coordinates) where
            the marker is missing in that frame.
        times_s: (T,) frame times [s], strictly increasing (the file's own clock, not shifted).
        frame_numbers: (T,) int, the file's own frame numbers (TRC ``Frame#``, C3D's first frame +
            k, BVH frame index): error messages name frames by these.
        source: the file read (as given, or relative to a package's data folder).
        units: the length unit the file stated (e.g. ``"mm"``), before conversion to metres.
        up_axis: the file's vertical axis, ``"x"``, ``"y"`` or ``"z"``.
    """

    names: tuple[str, ...]
    positions_m: np.ndarray
    times_s: np.ndarray
    frame_numbers: np.ndarray
    source: str
    units: str
    up_axis: str = "y"

    def __post_init__(self) -> None:
        p, t, f = self.positions_m, self.times_s, self.frame_numbers
        m = len(self.names)
        if p.ndim != 3 or p.shape[1:] != (m, 3):
            raise ValueError(f"positions_m must be (T, {m}, 3), got {p.shape}")
        if t.shape != (p.shape[0],) or f.shape != (p.shape[0],):
            raise ValueError(f"times_s and frame_numbers must be ({p.shape[0]},), got {t.shape}, {f.shape}")
        if len(set(self.names)) != m:
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise InputError(f"duplicate marker names {dup}", file=self.source)
        if self.up_axis not in AXES:
            raise ValueError(f"up_axis must be one of {AXES}, got {self.up_axis!r}")
        if t.size > 1 and not np.all(np.diff(t) > 0.0):
            k = int(np.nonzero(np.diff(t) <= 0.0)[0][0]) + 1
            raise InputError(f"frame times must increase: {t[k - 1]!r} s then {t[k]!r} s",
                             file=self.source, frame=int(f[k]), field="time")

    @property
    def n_frames(self) -> int:
        """T."""
        return int(self.times_s.shape[0])

    @property
    def n_markers(self) -> int:
        """M."""
        return len(self.names)

    @property
    def rate_hz(self) -> float:
        """Median frame rate [Hz] (1 / median frame interval)."""
        return float(1.0 / np.median(np.diff(self.times_s)))

    @property
    def missing(self) -> np.ndarray:
        """(T, M) bool: True where a marker is missing (NaN)."""
        return np.isnan(self.positions_m).any(axis=2)

    def index(self, name: str) -> int:
        """Column of marker ``name``; ``UnknownNameError`` lists the markers of the file."""
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownNameError(f"marker (in {self.source})", name, self.names) from None

    def marker(self, name: str) -> np.ndarray:
        """(T, 3) positions of marker ``name`` [m] (a view)."""
        return self.positions_m[:, self.index(name)]

    def select(self, mapping: Mapping[str, str]) -> "MarkerTrajectories":
        """The markers named by ``mapping`` (new name → name in the file), under their new names.

        This is how an experiment file's marker-name mapping is applied (e.g.
        ``{"right_toe": "R.Toe"}``); an unknown file name raises ``UnknownNameError`` listing the
        file's markers.
        """
        cols = [self.index(src) for src in mapping.values()]
        return MarkerTrajectories(names=tuple(mapping), positions_m=self.positions_m[:, cols].copy(),
                                  times_s=self.times_s, frame_numbers=self.frame_numbers,
                                  source=self.source, units=self.units, up_axis=self.up_axis)

    def frames(self, start: int, stop: int) -> "MarkerTrajectories":
        """Frames ``start:stop`` (array indices, not file frame numbers), times kept as they are."""
        return MarkerTrajectories(names=self.names, positions_m=self.positions_m[start:stop].copy(),
                                  times_s=self.times_s[start:stop].copy(),
                                  frame_numbers=self.frame_numbers[start:stop].copy(),
                                  source=self.source, units=self.units, up_axis=self.up_axis)

    def up_m(self) -> np.ndarray:
        """(T, M) height of every marker along the file's vertical axis [m]."""
        return self.positions_m[..., AXES.index(self.up_axis)]


def check_plausible_size(markers: MarkerTrajectories) -> float:
    """Median over frames of the markers' extent [m] (largest bounding-box side); checks the unit.

    Raises ``InputError`` naming the file and its stated unit when the extent is outside
    [``MIN_SPREAD_M``, ``MAX_SPREAD_M``]: a body 1700 m tall is in mm labelled m, and so on.
    """
    if markers.n_markers < 2:
        return float("nan")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN frames
        extent = np.nanmax(np.nanmax(markers.positions_m, axis=1) - np.nanmin(markers.positions_m, axis=1),
                           axis=1)
    spread = float(np.nanmedian(extent)) if np.isfinite(extent).any() else float("nan")
    if np.isfinite(spread) and not (MIN_SPREAD_M <= spread <= MAX_SPREAD_M):
        raise InputError(f"the markers span {spread:.4g} m with the stated unit {markers.units!r}, "
                         f"outside the plausible [{MIN_SPREAD_M:g}, {MAX_SPREAD_M:g}] m of a body: "
                         f"is the unit wrong?", file=markers.source, field="units")
    return spread

