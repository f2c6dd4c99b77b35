"""The PyBullet runs of a nonlinear-map experiment (thesis 3.3.2): the source tap-dance robot under
its own field, the target under the mapped controller μ = h(T⁻¹(ξ)) (eq. 3.33), and the target
under the source's field unchanged — the comparison the thesis makes (the step periods)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from pipeline.field.attractor import AttractorField
from pipeline.mapping.polynomial_map import PolynomialMap
from pipeline.mapping.stance_maps import StanceMaps


@dataclass(frozen=True)
class StructureMapSimulation:
    """The simulate_structure_map stage's output.

    Attributes:
        own: Rollouts of the source robot under its own field (reference start first).
        mapped: Rollouts of the target under μ = h(T⁻¹(ξ)) from the images T(x0) of the same starts;
            their orbit figures are against the image T(X_r) of the source's reference.
        unchanged: the target under the source's field h, from T(x0) (label "reference") and from
            the source's own start x0 (label "source-start"); orbit figures against T(X_r) too.
        source, target: robot names; reference_period_s: the source motion's period [s].
        mapped_reference: (M, 4) T(X_r), the orbit the mapped target should follow.
        settings: the scenario.
    """

    own: tuple
    mapped: tuple
    unchanged: tuple
    source: str
    target: str
    reference_period_s: float
    mapped_reference: np.ndarray
    settings: dict


def mapped_field(field: AttractorField, inverse: PolynomialMap | StanceMaps) -> Callable[[np.ndarray], float]:
    """ξ ↦ h(T⁻¹(ξ)) [N·m] (eq. 3.33). With per-stance maps (``StanceMaps``) T⁻¹ is the inverse of
    the stance of ξ (sign of θ1; on the guard, the stance θ̇1 heads into): T_R⁻¹ or its mirror."""
    def controller(xi: np.ndarray) -> float:
        return float(field(inverse(np.asarray(xi, dtype=float))))

    return controller
