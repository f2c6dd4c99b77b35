"""Closed-loop runs of a source body, its mapped target and the control case (the source's
controller used unchanged on the target), and the exact check of the map on the linear models.

The mapped controller (thesis 3.13) is μ = h(T⁻¹ξ) + Kᵀ T⁻¹ξ. Its field part h is sampled and held
over each control period, as on the source; its linear part acts continuously (every physics
step). Then the target's linear model at ξ = T x is, exactly, the source's under u = h(x_k) held:
ẋ = T⁻¹(αξ + βμ) = Ãx + B(h + Kᵀx) = Ax + B h. Holding the linear part too would add a
K·(x_k − x(t)) input error of the order of the control period.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pipeline.field.attractor import AttractorField
from pipeline.linear.discretise import zero_order_hold
from pipeline.linear.models import LinearBody
from pipeline.linear.regulated_motion import RegulatedMotion
from pipeline.mapping.linear_map import LinearMap
from pipeline.sim.oscillation import OscillationFigures, oscillation_figures


@dataclass(frozen=True)
class MappedRun:
    """One closed-loop run.

    Attributes:
        label: "reference" or "perturbed-<i>" (the start).
        body: the simulated robot.
        controller: "own" (the source's field on the source), "mapped" (eq. 3.13 on the target) or
            "unchanged" (the source's field on the target: the control case).
        engine: "pybullet".
        x0: (4,) initial state in the body's own coordinates.
        rollout: the run (``pipeline.sim.smooth_bullet.SmoothRollout``).
        reference: (M, 4) the orbit it is measured against (X_r for the source, T X_r for the
            mapped target and, for the control case, T X_r too: what the target should do).
        figures: cycles, period, orbit distance against ``reference``.
    """

    label: str
    body: str
    controller: str
    engine: str
    x0: np.ndarray
    rollout: object
    reference: np.ndarray
    figures: OscillationFigures


@dataclass(frozen=True)
class LinearMapSimulation:
    """The simulate_linear_map stage's output.

    Attributes:
        runs: every PyBullet run (source own, target mapped, target unchanged).
        model_check: the map checked on the linear models: the target's model under the mapped
            controller against T × the source's model under its own, over ``cycles`` periods from
            the reference start — {"max_abs_error", "max_relative_error", "cycles"}.
        reference_period_s: the source motion's period [s].
        settings: the scenario (cycles, control period, substeps, perturbations, fraction).
    """

    runs: tuple
    model_check: dict
    reference_period_s: float
    settings: dict


def mapped_controller(field: AttractorField, m: LinearMap) -> tuple[Callable, Callable]:
    """(field part ξ ↦ h(T⁻¹ξ), sampled; linear part ξ ↦ Kᵀ T⁻¹ξ, continuous) of eq. 3.13."""
    def sampled(xi: np.ndarray) -> float:
        return float(field(m.unmap_state(xi)))

    def continuous(xi: np.ndarray) -> float:
        return float(m.unmap_state(xi) @ m.K)

    return sampled, continuous


def model_check(motion: RegulatedMotion, source: LinearBody, target: LinearBody, field: AttractorField,
                m: LinearMap, cycles: int) -> dict:
    """Run both linear models exactly (zero-order hold by the matrix exponential) and compare
    ξ_k with T x_k. The target's closed loop under the continuous linear part is
    ξ̇ = (α + β Kᵀ T⁻¹) ξ + β h_k, discretised exactly."""
    A_d, B_d = zero_order_hold(source.A, source.B, motion.dt_s)
    closed = target.A + np.outer(target.B, m.K @ m.T_inv)
    F_d, G_d = zero_order_hold(closed, target.B, motion.dt_s)
    x = motion.x[0].copy()
    xi = m.map_state(x)
    err, scale = 0.0, float(np.max(np.abs(m.map_state(motion.x))))
    for _ in range(cycles * motion.samples):
        u = float(field(x))
        mu_field = float(field(m.unmap_state(xi)))
        x = A_d @ x + B_d * u
        xi = F_d @ xi + G_d * mu_field
        err = max(err, float(np.max(np.abs(xi - m.map_state(x)))))
    return {"max_abs_error": err, "max_relative_error": err / max(scale, 1e-300), "cycles": int(cycles)}


def figures_of(rollout, reference: np.ndarray, period_s: float) -> OscillationFigures:
    return oscillation_figures(rollout.t_s, rollout.x, reference, period_s)
