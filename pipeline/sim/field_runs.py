"""A state-feedback field of any robot description run in PyBullet, and what a walk run measures.

``FieldLaw`` samples the field u = h(q, v) every ``control_period_s`` and holds it in between (the
controller's own rate: the linearised cycle the field was built on holds u over each interval the
same way); nothing in it knows the time of the cycle. ``ClockedLaw`` is the comparison the
field is judged beside: the same pull-back pieces indexed by time (u = u_r,i + K_i (x − x_r,i)
with i the reference interval the run time falls in), i.e. the law of eq. 2.21 with a clock.

A run's ``cycles`` are the whole periods of the motion it walked before the end or a fall: the
smaller of its run time and its forward travel, each in units of the motion's (period, travel per
period) — a robot that stands, or shuffles at a fraction of the pace, does not count as walking.
For a motion in place (travel below ``IN_PLACE_M``, such as the tap dancer's rocking) there is no
travel to count: its cycles are the smaller of the run time in periods and the oscillations the
run made, each a rising zero crossing of its phase signal against the motion's own cycle
(``pipeline.sim.oscillation.phase_signal``: the projection on the cycle's first principal
direction, over the coordinates that move in the motion) — a robot that stands still counts none.
Without the motion's cycle, a motion in place counts by run time alone. A run's ``speed_ratio`` is
its pace against the motion's: its forward travel per run time over the motion's for a walk, its
oscillations per period of run time for a motion in place (NaN without the motion's cycle).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from pipeline.sim.multibody_bullet import BulletRun, BulletWorld, simulate
from pipeline.sim.oscillation import phase_signal, rising_zero_crossings

IN_PLACE_M = 1e-6
"""A motion whose travel per period is below this [m] is a motion in place (its cycles by time)."""

CYCLE_SLACK = 1e-3
"""[cycles]: a run's duration is whole physics steps, up to half a step short of whole periods."""

MOVING_AMPLITUDE = 1e-6
"""[m, rad]: a coordinate whose half range over the motion's cycle is below this does not move in
it and is left out of a motion in place's phase signal."""


class FieldLaw:
    """u = h(q, v), sampled every ``control_period_s`` [s] and held (a PyBullet controller)."""

    def __init__(self, field: Callable[[np.ndarray, np.ndarray], np.ndarray], control_period_s: float):
        if not control_period_s > 0.0:
            raise ValueError(f"control period {control_period_s} s: must be > 0")
        self.field, self.period = field, float(control_period_s)
        self._u: np.ndarray | None = None
        self._next = 0.0

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self._u is None or t >= self._next - 1e-12:
            self._u = np.asarray(self.field(q, v), dtype=float)
            self._next = t + self.period
        return self._u


class ClockedLaw:
    """u = u_r,i + K_i (x − x_r,i), i the reference interval at cycle time t + ``start_s``
    (module docstring); ``dt_s`` (M,) the intervals of one cycle [s], held over each;
    ``start_s``: the cycle time the run starts at [s] (0: the cycle's first knot; a start drawn at
    a later knot starts the clock there)."""

    def __init__(self, field, dt_s: np.ndarray, start_s: float = 0.0):
        self.field = field
        self.ends = np.cumsum(np.asarray(dt_s, dtype=float))
        self.period = float(self.ends[-1])
        if not 0.0 <= float(start_s) < self.period:
            raise ValueError(f"clock start {start_s} s: must be in [0, {self.period:g}) s (one cycle)")
        self.start_s = float(start_s)
        self._u: np.ndarray | None = None
        self._step = int(np.searchsorted(self.ends, self.start_s + 1e-12, side="right")) - 1
        self._end = 0.0

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        t = t + self.start_s
        if self._u is None or t >= self._end - 1e-12:
            self._step += 1
            M = self.ends.shape[0]
            i, c = self._step % M, self._step // M
            self._end = c * self.period + self.ends[i]
            f = self.field
            x = np.concatenate([q, v])[list(f.state_index)]
            u = f.reference_u_nm[i] + f.gains[i] @ (x - f.reference_x[i])
            self._u = np.clip(u, -f.torque_limit_nm, f.torque_limit_nm)
        return self._u


@dataclass(frozen=True)
class WalkRun:
    """One run: the logged PyBullet run, its whole cycles walked (module docstring), its forward
    travel [m] and mean forward speed over the motion's [fraction]."""

    label: str
    run: BulletRun
    cycles: int
    travel_m: float
    speed_ratio: float


def oscillations(run: BulletRun, reference_q: np.ndarray) -> int:
    """Rising zero crossings of the run's phase signal against the motion's cycle of positions
    ``reference_q`` (K, nq) (module docstring)."""
    ref = np.asarray(reference_q, dtype=float)
    moving = 0.5 * (ref.max(axis=0) - ref.min(axis=0)) >= MOVING_AMPLITUDE
    q = np.asarray(run.q, dtype=float)
    t = np.asarray(run.t_s, dtype=float)
    ok = np.all(np.isfinite(q), axis=1)
    if not moving.any() or ok.sum() < 2:
        return 0
    signal = phase_signal(q[ok][:, moving], ref[:, moving])
    return int(rising_zero_crossings(t[ok], signal).size)


def walked_cycles(run: BulletRun, x_index: int | None, period_s: float, travel_m: float,
                  reference_q: np.ndarray | None = None) -> tuple[int, float, float]:
    """(cycles, travel [m], pace against the motion's) of a run (module docstring); ``reference_q``: the motion's
    cycle of positions, which a motion in place counts its oscillations against."""
    by_time = float(run.duration_s) / period_s
    if x_index is None or abs(travel_m) < IN_PLACE_M:
        n = int(math.floor(by_time + CYCLE_SLACK))
        pace = float("nan")
        if reference_q is not None:
            made = oscillations(run, reference_q)
            n, pace = min(n, made), (made / by_time if by_time > 0 else float("nan"))
        return n, 0.0, pace
    q = np.asarray(run.q)
    q = q[np.all(np.isfinite(q), axis=1)]
    moved = float(q[-1, x_index] - q[0, x_index])
    by_travel = moved / travel_m
    speed = by_travel / by_time if by_time > 0 else float("nan")
    return int(max(math.floor(min(by_time, by_travel) + CYCLE_SLACK), 0)), moved, float(speed)


def period_travels(run: BulletRun, x_index: int, period_s: float) -> np.ndarray:
    """(n,) the base's x travel over each whole period [(k−1)T, kT] of the run [m], the logged x
    interpolated at the period boundaries (n = whole periods logged; empty when none)."""
    t = np.asarray(run.t_s, dtype=float)
    x = np.asarray(run.q, dtype=float)[:, x_index]
    ok = np.isfinite(x)
    t, x = t[ok], x[ok]
    if t.size < 2:
        return np.zeros(0)
    n = int(math.floor((t[-1] - t[0]) / period_s + 1e-9))
    at = np.interp(t[0] + period_s * np.arange(n + 1), t, x)
    return np.diff(at)


def run_law(world: BulletWorld, law, label: str, q0: np.ndarray, v0: np.ndarray, cycles: float,
            period_s: float, travel_m: float, log_every: int = 10,
            reference_q: np.ndarray | None = None, before_step=None) -> WalkRun:
    """``cycles`` periods of run time from (q₀, v₀) under ``law``, measured (``reference_q``: see
    ``walked_cycles``; ``before_step``: ``multibody_bullet.simulate``'s hook, a disturbance)."""
    run = simulate(world, law, q0, v0, cycles * period_s, log_every=log_every, before_step=before_step)
    mb = world.multibody
    x = mb.base_index[0] if mb.base_index else None
    n, moved, speed = walked_cycles(run, x, period_s, travel_m, reference_q)
    return WalkRun(label=label, run=run, cycles=n, travel_m=moved, speed_ratio=speed)
