"""What a robustness trial does to the robot: a horizontal push, and scaled masses and friction."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Push:
    """A horizontal impulse on the leg's centre of mass, applied over one physics step.

    Attributes:
        impulse_ns: impulse along world x [N·s] (the right foot is on the +x side).
        after_switch: the push comes after this many left → right stance switches (≥ 1), so the
            gait has settled first.
        phase: when, after that switch, as a fraction of ``period_s`` (0.25: mid right stance,
            0.75: mid left stance, for a gait whose two stances take half a cycle each).
        period_s: the reference cycle period [s].
    """

    impulse_ns: float
    after_switch: int
    phase: float
    period_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.impulse_ns) and self.after_switch >= 1 and 0.0 <= self.phase < 1.0
                and self.period_s > 0.0):
            raise ValueError(f"{self}: needs a finite impulse, after_switch ≥ 1, phase in [0, 1) "
                             f"and period_s > 0")


@dataclass(frozen=True)
class ModelScale:
    """A model error for PyBullet: the leg's and the head's mass and rotational inertia times
    ``leg_mass`` and ``head_mass`` (a uniform density error), the floor's and feet's friction
    coefficient times ``friction``. The controller is not told."""

    leg_mass: float = 1.0
    head_mass: float = 1.0
    friction: float = 1.0

    def __post_init__(self) -> None:
        for key in ("leg_mass", "head_mass", "friction"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"ModelScale.{key} = {v!r}: must be a positive number")

    @property
    def label(self) -> str:
        """E.g. "masses ×1.1/×0.9 (leg/head)", "friction ×0.7", "nominal"."""
        parts = []
        if (self.leg_mass, self.head_mass) != (1.0, 1.0):
            if self.leg_mass == self.head_mass:
                parts.append(f"masses ×{self.leg_mass:g}")
            else:
                parts.append(f"masses ×{self.leg_mass:g}/×{self.head_mass:g} (leg/head)")
        if self.friction != 1.0:
            parts.append(f"friction ×{self.friction:g}")
        return ", ".join(parts) or "nominal"
