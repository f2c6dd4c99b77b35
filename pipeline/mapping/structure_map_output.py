"""The map_structure stage's output: which bodies the nonlinear map joins, and the map."""
from __future__ import annotations

from dataclasses import dataclass

from pipeline.mapping.nonlinear_map import StructureMap


@dataclass(frozen=True)
class StructureMapOutput:
    """source: Small's robot name (the body whose motion and field are carried); target: Large's;
    map: T, T⁻¹ and the residuals of eqs. 3.30–3.31 (``StructureMap``); wall_time_s: the solve's [s]."""

    source: str
    target: str
    map: StructureMap
    wall_time_s: float
