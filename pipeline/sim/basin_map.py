"""Slices of the controller's basin: a grid of starts through a point of the orbit, run on the
hybrid model, each marked by whether it survived.

A slice varies two state coordinates (e.g. θ1 and θ̇1) over ± ``fraction`` of their amplitudes
around the reference start x_ref[0] (the post-impact state at a left → right switch), the other
two held at the orbit's values; every grid point is a closed-loop start on the hybrid model
(``batch_hybrid``). A start whose θ1 is negative begins on the left foot (``initial_side``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pipeline.sim.hybrid import HybridSimSettings
from pipeline.sim.starts import amplitude
from pipeline.sim.sweep import SweepBackend
from pipeline.sim.trials import hybrid_sweep

STATE_NAMES = ("θ1", "θ2", "θ̇1", "θ̇2")
STATE_UNITS = ("rad", "rad", "rad/s", "rad/s")
SLICES = ((0, 2), (1, 3))
"""The default slices: θ1 × θ̇1 (the rocking mode) and θ2 × θ̇2 (the head)."""


@dataclass(frozen=True)
class BasinMap:
    """One slice.

    Fields:
        axes: (2,) the state coordinates varied (0..3 in (θ1, θ2, θ̇1, θ̇2)).
        center: (4,) the orbit state the slice goes through.
        values_a, values_b: (n,) the grid values of the two coordinates [rad or rad/s].
        survived: (n, n) bool, [i, j] for (values_a[i], values_b[j]): no fall in ``cycles``
            periods and at least ``cycles`` − 2 complete cycles.
        cycles_done: (n, n) int, complete cycles made.
        cycles: the cycles each start was run for.
        fraction: the half-width of the grid, as a fraction of each coordinate's amplitude.
    """

    axes: np.ndarray
    center: np.ndarray
    values_a: np.ndarray
    values_b: np.ndarray
    survived: np.ndarray
    cycles_done: np.ndarray
    cycles: int
    fraction: float

    @property
    def survival_fraction(self) -> float:
        return float(np.mean(self.survived))

    @property
    def title(self) -> str:
        a, b = (int(k) for k in self.axes)
        return f"{STATE_NAMES[a]} × {STATE_NAMES[b]}"


def basin_map(robot: str, controller: Callable, x_ref: np.ndarray, axes: tuple[int, int],
              fraction: float, points: int, cycles: int, period_s: float, step_s: float,
              control_period_s: float, backend: SweepBackend) -> BasinMap:
    """Run the ``points`` × ``points`` grid of one slice for ``cycles`` periods each."""
    x_ref = np.asarray(x_ref, dtype=float)
    amp = amplitude(x_ref)
    center = x_ref[0].copy()
    a, b = axes
    va = center[a] + fraction * amp[a] * np.linspace(-1.0, 1.0, points)
    vb = center[b] + fraction * amp[b] * np.linspace(-1.0, 1.0, points)
    starts = []
    for i in range(points):
        for j in range(points):
            x = center.copy()
            x[a], x[b] = va[i], vb[j]
            starts.append((f"map-{a}{b}-{i}-{j}", x))
    settings = HybridSimSettings(duration_s=cycles * period_s, step_s=step_s,
                                 control_period_s=control_period_s)
    outs = hybrid_sweep(robot, controller, starts, settings, x_ref, backend, orbit_distance=False)
    fell = np.array([o.fell for o in outs]).reshape(points, points)
    done = np.array([o.cycles for o in outs]).reshape(points, points)
    return BasinMap(axes=np.array(axes), center=center, values_a=va, values_b=vb,
                    survived=~fell & (done >= cycles - 2), cycles_done=done, cycles=int(cycles), fraction=float(fraction))
