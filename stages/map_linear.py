"""Stage ``map_linear``: the linear state-space map ξ = T x from the source body to the target
(thesis 3.2.1): pole placement K on the source so that eig(A − B Kᵀ) = eig(α), then the unique T
with T Ã = α T and T B = β (``pipeline.mapping.linear_map``). Mismatched dimensions, an
uncontrollable body or an unplaceable spectrum fail the stage with a ``MappingError`` that names
the body and the figures."""
from __future__ import annotations

from typing import Annotated, Any, Mapping

import numpy as np
from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.linear.models import LinearModels
from pipeline.mapping.linear_map import LinearMap, linear_map
from pipeline.params import stage_params


@stage_params("map_linear")
class MapLinearParams:
    """``[map_linear]``: repeated_tolerance — below this relative eigenvalue separation the map is
    computed through the controllability matrices instead of the eigenvectors (a repeated
    eigenvalue has no eigenbasis in a single-input controllable system)."""

    repeated_tolerance: Annotated[float, Field(gt=0, lt=1)] = 1e-6


def run(params: MapLinearParams, inputs: Mapping[str, Any], ctx: StageContext) -> LinearMap:
    models: LinearModels = inputs["linear_models"]
    s, t = models.source, models.target
    m = linear_map(s.A, s.B, t.A, t.B, repeated_tolerance=params.repeated_tolerance)
    ctx.log(f"map_linear {s.name} → {t.name}: route {m.route}, K = {np.round(m.K, 4).tolist()}, "
            f"max|TÃ − αT| = {m.similarity_residual:.2e}, max|TB − β| = {m.input_residual:.2e}, "
            f"cond(T) = {m.condition_number:.3g}")
    return m


STAGE = Stage(name="map_linear", version=1, params=MapLinearParams, inputs=("linear_models",),
              output=LinearMap, run=run)
