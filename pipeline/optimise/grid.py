"""The knot grid of a two-phase hybrid cycle, aligned on the human's stance switches."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.contact.grid import knot_layout
from pipeline.robots.model import LEFT, RIGHT


@dataclass(frozen=True)
class HybridGrid:
    """Knots of one cycle: right stance from the left→right switch, then left stance.

    Each phase p has ``intervals[p]`` uniform intervals of ``dt[p]`` seconds and intervals+1 knots;
    its last knot is the pre-impact state, the next phase's first knot the post-impact state at the
    same instant. K = Σ (intervals + 1) knots in all.

    Attributes:
        period_s: cycle duration [s]; t0_s: the left→right switch time [s] (cycle origin).
        sides: (P,) stance of each phase (RIGHT, LEFT).
        intervals: (P,) interval counts (sum = samples per cycle N).
        dt: (P,) interval durations [s].
        start, end: (P,) index of each phase's first / last knot.
        t_s: (K,) knot times from t0 [s]; phase: (K,) stance at each knot.
    """

    period_s: float
    t0_s: float
    sides: np.ndarray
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
    def switch_times_s(self) -> np.ndarray:
        """[left→right, right→left] switch instants on the grid, modulo the period [s]."""
        return np.mod(np.array([self.t_s[self.start[0]], self.t_s[self.start[1]]]), self.period_s)


def hybrid_grid(period_s: float, switch_times_s: np.ndarray, samples: int) -> HybridGrid:
    """Grid for N = ``samples`` intervals per cycle with the switches exactly at the human's instants.

    ``switch_times_s`` = [left→right, right→left] in [0, period). Intervals are shared out in
    proportion to the phase durations (each phase gets at least 2).
    """
    t_lr, t_rl = float(switch_times_s[0]), float(switch_times_s[1])
    right = (t_rl - t_lr) % period_s
    left = period_s - right
    k_r = int(min(max(2, round(samples * right / period_s)), samples - 2))
    k_l = samples - k_r
    durations = np.array([right, left])
    intervals = np.array([k_r, k_l])
    dt = durations / intervals
    sides = np.array([RIGHT, LEFT])
    t, index, start, end = knot_layout(np.array([0.0, durations[0]]), dt, intervals)
    return HybridGrid(period_s=period_s, t0_s=t_lr, sides=sides, intervals=intervals, dt=dt,
                      start=start, end=end, t_s=t, phase=sides[index].astype(np.int8))
