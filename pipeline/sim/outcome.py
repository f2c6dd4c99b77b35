"""What one closed-loop trial of a sweep keeps: whether it fell, when and why, its cycles, its step
period and its distance to the reference orbit — the figures, not the logged path."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TrialOutcome:
    """One trial of a sweep.

    Fields:
        label: the trial's name ("random-17", "corner-3"…).
        engine: "pinocchio-hybrid" or "pybullet".
        x0: (4,) initial state [rad, rad, rad/s, rad/s].
        fell: whether a fall was detected; fall_time_s: when [s] (NaN if none); fall_reason: text.
        cycles: complete cycles (left → right switches after the first) before the end or the fall.
        period_s: mean cycle duration over the later half of the cycles [s] (NaN when < 2).
        orbit_rms_fraction: steady RMS distance to the reference orbit / amplitude, mean of θ1 and
            θ2 (NaN for a fall), as ``metrics.orbit_rms_fraction``.
        duration_s: simulated time [s].
        switch_times_s: (S,) times of the left → right switches [s].
        x_end: (4,) the state at the end of the run or at the fall.
    """

    label: str
    engine: str
    x0: np.ndarray
    fell: bool
    fall_time_s: float
    fall_reason: str
    cycles: int
    period_s: float
    orbit_rms_fraction: float
    duration_s: float
    switch_times_s: np.ndarray
    x_end: np.ndarray

    def survived(self, min_cycles: int) -> bool:
        """No fall and at least ``min_cycles`` complete cycles."""
        return (not self.fell) and self.cycles >= min_cycles


class SurvivalCounts:
    """Counts over a set of starts run together (a basin-map slice, the box's corners): a dataclass
    mixing this in has ``survived`` (bool array: completed the cycles asked for) and ``kinds`` (str
    array: the fall's kind, a reason not run, or "" for no fall)."""

    survived: np.ndarray
    kinds: np.ndarray

    @property
    def points(self) -> int:
        """Starts in the set."""
        return int(np.asarray(self.survived).size)

    @property
    def survivors(self) -> int:
        """Starts that completed the cycles asked for."""
        return int(np.sum(self.survived))

    def kind_counts(self) -> dict[str, int]:
        """Starts per fall kind and per reason not run; survivors and runs without a fall are not
        counted."""
        out: dict[str, int] = {}
        for k in np.asarray(self.kinds).ravel():
            if k:
                out[str(k)] = out.get(str(k), 0) + 1
        return out
