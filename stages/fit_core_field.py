"""Stage ``fit_core_field``: the clock-free attractor field of any robot description around its
optimised motion (thesis ch. 2 in the state of a floating-base robot with several contacts).

The motion's hybrid dynamics are linearised along it under its contact schedule
(``pipeline.field.core_linearise``), the base's forward position dropped from the state (a flat
floor does not care where the robot is), the pull-back law of eq. 2.21 built at every reference
point, and its local affine pieces blended by the state's distance to the cycle
(``pipeline.field.local_affine``: why not the thesis' polynomial is said there, measured).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from pydantic import Field

from pipeline.contact.schedule import ContactSchedule
from pipeline.engine.stage import Stage, StageContext
from pipeline.field.core_linearise import CoreLinearisedCycle, linearise_core_cycle, without
from pipeline.field.local_affine import LocalAffineField, LocalFieldSettings, fit_local_field
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.params import NonNegative, Positive, stage_params
from pipeline.robots.multibody import load_multibody


@stage_params("fit_core_field")
class CoreFieldParams:
    """Parameters of the ``[fit_core_field]`` table.

    Attributes:
        j: pull-back horizon [steps of the motion's grid] (20 on biped7's 40-interval walk: half
            a cycle; at 40 the stacked products reach 1e11 and the law's solve loses its digits).
        input_ridge: ε of eq. 2.21 [1/(N·m)²] against amplitude-normalised state errors.
        velocity_weight: the rates' weight against the positions', in the law and the blend.
        blend_width: σ of the blend of the local pieces (0: the nearest point's alone).
        substeps: semi-implicit Euler substeps per interval of the linearisation.
    """

    j: Annotated[int, Field(ge=1, le=200)] = 20
    input_ridge: Positive = 1.0
    velocity_weight: Positive = 0.3
    blend_width: NonNegative = 0.3
    substeps: Annotated[int, Field(ge=1, le=200)] = 16


@dataclass(frozen=True)
class CoreFieldOutput:
    """The field and the linearised cycle it was built on (the latter in full coordinates)."""

    robot: str
    field: LocalAffineField
    cycle: CoreLinearisedCycle


def run(params: CoreFieldParams, ctx: StageContext, *, optimise: OptimiseOutput,
        gait_schedule: ContactSchedule) -> CoreFieldOutput:
    motion = optimise.optimised
    mb = load_multibody(motion.robot)
    with ctx.progress(f"linearise {motion.robot}'s hybrid dynamics along the motion", total=None):
        cycle = linearise_core_cycle(mb, motion, gait_schedule, substeps=params.substeps)
    drop = mb.base_index[0] if mb.base_index and motion.travel_m else None
    lin = without(cycle, drop) if drop is not None else cycle
    index = tuple(c for c in range(mb.nq + mb.nv) if c != drop)
    settings = LocalFieldSettings(j=params.j, input_ridge=params.input_ridge,
                                  velocity_weight=params.velocity_weight, blend_width=params.blend_width)
    field = fit_local_field(lin, index, mb.nq - (drop is not None), mb.torque_limit, settings)
    ctx.log(f"fit_core_field: {lin.size} reference points, {len(index)} state coordinates, "
            f"{mb.nu} motors; linearisation defect ≤ {cycle.defect.max():.3g}; pull-back law (j "
            f"{params.j}, ε {params.input_ridge:g}) cycle multiplier {field.closed_loop_multiplier:.3g} on "
            f"the linear model; |K| ≤ {abs(field.gains).max():.3g}")
    return CoreFieldOutput(robot=motion.robot, field=field, cycle=cycle)


STAGE = Stage.from_function(run, name="fit_core_field", version=1, params=CoreFieldParams,
                            output=CoreFieldOutput)
