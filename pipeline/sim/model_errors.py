"""The model errors every report tries: the robot's masses off by ±10 % and the friction
coefficient off by ±30 %, in PyBullet from the reference start, the controller unchanged.

Masses are scaled together (both heavier, both lighter) and crosswise (a heavier leg with a
lighter head and the reverse: the centre of mass moves, which a common factor does not do);
inertias scale with their masses (``disturbances.ModelScale``).
"""
from __future__ import annotations

from pipeline.sim.disturbances import ModelScale


def model_errors(mass_fraction: float = 0.10, friction_fraction: float = 0.30) -> tuple[ModelScale, ...]:
    """The six cases: masses ×(1 ∓ f) together and crosswise, friction ×(1 ∓ g)."""
    lo, hi = 1.0 - mass_fraction, 1.0 + mass_fraction
    return (ModelScale(leg_mass=lo, head_mass=lo), ModelScale(leg_mass=hi, head_mass=hi),
            ModelScale(leg_mass=hi, head_mass=lo), ModelScale(leg_mass=lo, head_mass=hi),
            ModelScale(friction=1.0 - friction_fraction), ModelScale(friction=1.0 + friction_fraction))
