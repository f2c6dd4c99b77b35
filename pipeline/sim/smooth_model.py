"""Closed-loop simulation of a smooth body on its Pinocchio model (the twin of ``smooth_bullet``).

Same loop, timing and input semantics as ``pipeline.sim.smooth_bullet.simulate_smooth_pybullet``
(field held over each control period, ``continuous`` re-evaluated and added at each physics step,
the sum clipped to ±input_limit, the same divergence checks); only the integrator differs: one
classical RK4 step of the physics step with the input held, on ẋ = (v, ABA(q, v, S u − D v − K q)).
Comparing the two engines separates modelling errors from integration ones.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from pipeline.robots.smooth_system import SmoothSystem, rk4_step
from pipeline.sim.smooth_bullet import SmoothBulletSettings, SmoothRollout, run_sampled

ENGINE = "pinocchio"


def simulate_smooth_model(system: SmoothSystem, field: Callable[[np.ndarray], float], x0: np.ndarray,
                          settings: SmoothBulletSettings,
                          continuous: Callable[[np.ndarray], float] | None = None) -> SmoothRollout:
    """Run u = clip(field(x_k) + continuous(x), ±input_limit) from x0 on the Pinocchio model.

    Args:
        system: from ``load_smooth_system``.
        field: called on the state (q, v) at t = k·control_period_s; returns the input [N], held.
        x0: (n_states,) initial state.
        settings: the scenario (physics_step_s is the RK4 step [s]).
        continuous: optional, called at every physics step; its input [N] is added to the held one.
    """
    data = system.new_data()
    h = settings.physics_step_s

    def step(x: np.ndarray, u: float) -> np.ndarray:
        return rk4_step(system, data, x, u, h)

    return run_sampled(system, field, x0, settings, continuous, step, ENGINE)
