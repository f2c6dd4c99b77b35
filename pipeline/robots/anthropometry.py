"""Body-segment parameters of the human body as fractions (Winter's anthropometric table).

Source: D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed. (Wiley, 2009),
table 4.1 (after Dempster 1955): for each segment its mass as a fraction of the whole body, the
position of its centre of mass as a fraction of the segment length measured from the proximal
end, and its radius of gyration about the centre of mass as a fraction of the segment length.
The four segments of a sagittal 7-link model partition the body (fractions sum to 1):

    HAT    head, arms and trunk: greater trochanter (hip) → glenohumeral joint (shoulder)
    thigh  greater trochanter (hip) → femoral condyles (knee)
    leg    femoral condyles (knee) → medial malleolus (ankle)
    foot   lateral malleolus (ankle) → head of metatarsal II (the toe pivot)

The radius of gyration is used for rotation in the sagittal plane (about the medio-lateral
axis), which is what the table's whole-segment figure describes for these long segments.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SegmentFractions:
    """One segment's parameters as fractions (dimensionless).

    Attributes:
        mass: segment mass / body mass.
        com_from_proximal: distance proximal end → centre of mass / segment length.
        gyration: radius of gyration about the centre of mass / segment length.
    """

    mass: float
    com_from_proximal: float
    gyration: float


WINTER_2009: dict[str, SegmentFractions] = {
    "hat": SegmentFractions(mass=0.678, com_from_proximal=0.626, gyration=0.496),
    "thigh": SegmentFractions(mass=0.100, com_from_proximal=0.433, gyration=0.323),
    "leg": SegmentFractions(mass=0.0465, com_from_proximal=0.433, gyration=0.302),
    "foot": SegmentFractions(mass=0.0145, com_from_proximal=0.50, gyration=0.475),
}
"""Winter (2009) table 4.1 for the segments of a sagittal 7-link body (one thigh, leg, foot)."""


def segment_mass_kg(segment: str, body_mass_kg: float) -> float:
    """Mass [kg] of ``segment`` ("hat", "thigh", "leg", "foot") for a body of ``body_mass_kg``."""
    return WINTER_2009[segment].mass * body_mass_kg


def segment_inertia_kgm2(segment: str, body_mass_kg: float, length_m: float) -> float:
    """Sagittal-plane moment of inertia about the segment's centre of mass [kg·m²]."""
    f = WINTER_2009[segment]
    return f.mass * body_mass_kg * (f.gyration * length_m) ** 2


def total_fraction() -> float:
    """Σ mass fractions of HAT + 2 × (thigh + leg + foot): 1 for a partition of the body."""
    w = WINTER_2009
    return w["hat"].mass + 2.0 * (w["thigh"].mass + w["leg"].mass + w["foot"].mass)
