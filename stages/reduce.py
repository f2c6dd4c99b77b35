"""Stage ``reduce``: SVD/PCA of the human motion (thesis 4.2.2, 5.4.6).

Two stages share the name (and the ``[reduce]`` table): ``STAGE`` reduces the tap-dance import's
(θ1, θ2); ``RECORDED_STAGE`` (the ``biped`` chain) the recorded stride's motion joints, the
thesis' θ1…θ5 → Θ = Q1 Θ̃ (§5.4.6: five angles, three kept). On the recorded walk retargeted
onto biped7 the cumulative energies are 0.384, 0.714, 0.9957, 0.9997, 1: at the default 0.99,
rank 3.
"""
from __future__ import annotations

from typing import Annotated, Any, Literal, Mapping

import numpy as np
from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError
from pipeline.mocap.motion import HumanMotion
from pipeline.mocap.walk_cycle import RecordedCycle
from pipeline.params import stage_params
from pipeline.reduce.basis import MotionBasis
from pipeline.reduce.svd import principal_basis

VARIABLE_SETS = {"angles": ("theta1", "theta2"),
                 "state": ("theta1", "theta2", "theta1_dot", "theta2_dot")}
VARIABLES = tuple(VARIABLE_SETS)
"""The names of the variable sets."""


@stage_params("reduce")
class ReduceParams:
    """variables: "angles" (θ1, θ2) or "state" (θ1, θ2, θ̇1, θ̇2, each scaled by its RMS);
    energy_threshold: fraction of Σσ² the kept directions must hold, in (0, 1]."""

    variables: Literal[VARIABLES] = "angles"
    energy_threshold: Annotated[float, Field(gt=0, le=1)] = 0.99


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


def run_recorded(params: ReduceParams, inputs: Mapping[str, Any], ctx: StageContext) -> MotionBasis:
    """PCA of a recorded stride's motion joints (``import_markers``), on its uniform samples."""
    cycle: RecordedCycle = inputs["import_markers"]
    if params.variables != "angles":
        raise ParamError(f"[reduce] variables = {params.variables!r}: a recorded stride is reduced in "
                         f"its joint angles (\"angles\")")
    basis = principal_basis(cycle.theta_rad, tuple(cycle.joints), params.energy_threshold)
    ctx.log(f"reduce: {', '.join(cycle.joints)}: singular values "
            f"{np.array2string(basis.singular_values, precision=3)}, cumulative energy "
            f"{np.array2string(basis.energy, precision=4)}; rank {basis.rank} of {len(cycle.joints)} "
            f"at energy {params.energy_threshold}")
    return basis


STAGE = Stage(name="reduce", version=1, params=ReduceParams, inputs=("import",), output=MotionBasis,
              run=run)
RECORDED_STAGE = Stage(name="reduce", version=1, params=ReduceParams, inputs=("import_markers",),
                       output=MotionBasis, run=run_recorded)
