"""The knot grid of a contact schedule: each mode a uniform phase whose ends sit on the switches."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.contact.schedule import ContactSchedule


@dataclass(frozen=True)
class PhaseGrid:
    """Knots of one cycle, phase by phase.

    Phase p has ``intervals[p]`` uniform intervals of ``dt[p]`` seconds and intervals+1 knots; its
    last knot is the pre-impact state at the next switch, the next phase's first knot the
    post-impact state at the same instant. K = Σ (intervals + 1) knots.

    Attributes:
        period_s, t0_s: cycle duration and origin [s] (the schedule's).
        intervals: (P,) interval counts (sum = samples per cycle N); dt: (P,) [s].
        start, end: (P,) index of each phase's first / last knot.
        t_s: (K,) knot times after t0 [s]; phase: (K,) phase index of each knot.
    """

    period_s: float
    t0_s: float
    intervals: np.ndarray
    dt: np.ndarray
    start: np.ndarray
    end: np.ndarray
    t_s: np.ndarray
    phase: np.ndarray

    @property
    def knots(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def phases(self) -> int:
        return int(self.intervals.shape[0])


def phase_grid(schedule: ContactSchedule, samples: int) -> PhaseGrid:
    """N = ``samples`` intervals per cycle shared out in proportion to the mode durations (each
    phase at least 2), the switches exactly on the schedule's instants."""
    durations = schedule.durations_s
    P = durations.shape[0]
    if samples < 2 * P:
        raise ValueError(f"{samples} samples cannot give {P} phases 2 intervals each")
    raw = samples * durations / schedule.period_s
    intervals = np.maximum(2, np.round(raw)).astype(int)
    while intervals.sum() > samples:
        intervals[np.argmax(intervals - raw)] -= 1
    while intervals.sum() < samples:
        intervals[np.argmin(intervals - raw)] += 1
    dt = durations / intervals
    t, phase, start, end = knot_layout(schedule.start_s, dt, intervals)
    return PhaseGrid(period_s=float(schedule.period_s), t0_s=float(schedule.t0_s),
                     intervals=intervals, dt=dt, start=start, end=end, t_s=t, phase=phase)


def knot_layout(start_s: np.ndarray, dt: np.ndarray, intervals: np.ndarray):
    """Knots of consecutive uniform phases: phase p starts at ``start_s[p]`` [s] with
    ``intervals[p]`` steps of ``dt[p]`` [s]. Returns the knot times (K,) [s], each knot's phase
    index (K,), and each phase's first and last knot index (P,), (P,)."""
    t, ph, start, end = [], [], [], []
    for p in range(len(intervals)):
        start.append(len(t))
        t.extend(start_s[p] + dt[p] * np.arange(intervals[p] + 1))
        ph.extend([p] * (intervals[p] + 1))
        end.append(len(t) - 1)
    return np.array(t), np.array(ph, dtype=np.int64), np.array(start), np.array(end)
