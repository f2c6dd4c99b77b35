"""Stage ``reduce``: SVD/PCA of the human motion (thesis 4.2.2, 5.4.6)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError
from pipeline.mocap.motion import HumanMotion
from pipeline.reduce.basis import MotionBasis
from pipeline.reduce.svd import principal_basis

VARIABLE_SETS = {"angles": ("theta1", "theta2"),
                 "state": ("theta1", "theta2", "theta1_dot", "theta2_dot")}


@dataclass(frozen=True)
class ReduceParams:
    """variables: "angles" (θ1, θ2) or "state" (θ1, θ2, θ̇1, θ̇2, each scaled by its RMS);
    energy_threshold: fraction of Σσ² the kept directions must hold, in (0, 1]."""

    variables: str = "angles"
    energy_threshold: float = 0.99

    def __post_init__(self) -> None:
        if self.variables not in VARIABLE_SETS:
            raise ParamError(f"[reduce] variables = {self.variables!r}; valid: {', '.join(VARIABLE_SETS)}")
        if not 0.0 < self.energy_threshold <= 1.0:
            raise ParamError(f"[reduce] energy_threshold = {self.energy_threshold}; must be in (0, 1]")


def run(params: ReduceParams, inputs: Mapping[str, Any], ctx: StageContext) -> MotionBasis:
    human: HumanMotion = inputs["import"]
    names = VARIABLE_SETS[params.variables]
    x = human.theta_rad if params.variables == "angles" else np.hstack(
        [human.theta_rad, human.theta_dot_rad_s])
    scale = None if params.variables == "angles" else np.sqrt(np.mean((x - x.mean(0)) ** 2, axis=0))
    basis = principal_basis(x, names, params.energy_threshold, scale)
    ctx.log(f"reduce: singular values {np.array2string(basis.singular_values, precision=3)}, "
            f"rank {basis.rank} of {len(names)} at energy {params.energy_threshold}")
    return basis


STAGE = Stage(name="reduce", version=1, params=ReduceParams, inputs=("import",), output=MotionBasis,
              run=run)
