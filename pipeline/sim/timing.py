"""The timing both simulators share: a controller sampled every control period, the physics
stepped ``substeps`` times per period, for a duration rounded up to whole periods."""
from __future__ import annotations

import numpy as np


class SampledTiming:
    """Mixin for settings dataclasses with ``duration_s``, ``control_period_s`` [s] and ``substeps``."""

    duration_s: float
    control_period_s: float
    substeps: int

    @property
    def physics_step_s(self) -> float:
        """The fixed physics (integration) step [s]: the control period over ``substeps``."""
        return self.control_period_s / self.substeps

    @property
    def control_steps(self) -> int:
        """Control periods simulated (the duration rounded up to whole control periods)."""
        return int(np.ceil(self.duration_s / self.control_period_s - 1e-9))
