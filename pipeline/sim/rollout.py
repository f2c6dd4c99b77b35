"""One closed-loop simulation run and its measured figures."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Rollout:
    """A closed-loop run of u = h(x) from one initial state.

    Fields (T logged samples):
        label: "reference" or "perturbed-<i>".
        controller: which field drove it ("optimised" or "human-unoptimised").
        engine: "pybullet" or "pinocchio-hybrid".
        x0: (4,) initial minimal state [rad, rad, rad/s, rad/s].
        t_s: (T,) [s]; x: (T, 4) minimal state; u_nm: (T,) applied (clipped) torque [N·m].
        q: (T, nq) full configuration [m, rad] (for drawing).
        normal_force_n: (T, 2) right and left foot floor normal forces [N].
        fell: whether a fall was detected; fall_time_s: when (NaN if none); fall_reason: text.
        cycles: complete cycles (left→right switches after the first) before the end or the fall.
        period_s: mean cycle duration over the steady part (NaN when < 2 cycles).
        orbit_rms_fraction: steady-state RMS distance to the reference orbit, per coordinate,
            divided by each coordinate's amplitude, averaged over θ1, θ2 (NaN when undefined).
        switch_times_s: (S,) times of the left→right switches.
    """

    label: str
    controller: str
    engine: str
    x0: np.ndarray
    t_s: np.ndarray
    x: np.ndarray
    u_nm: np.ndarray
    q: np.ndarray
    normal_force_n: np.ndarray
    fell: bool
    fall_time_s: float
    fall_reason: str
    cycles: int
    period_s: float
    orbit_rms_fraction: float
    switch_times_s: np.ndarray
