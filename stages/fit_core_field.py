"""Stage ``fit_core_field``: the clock-free attractor field of any robot description around its
optimised motion (thesis ch. 2 in the state of a floating-base robot with several contacts).

The motion's hybrid dynamics are linearised along it under its contact schedule
(``pipeline.field.core_linearise``), the base's forward position dropped from the state (on a flat
floor nothing depends on where the robot stands; checked, ``core_linearise.without``), the
pull-back law of eq. 2.21 built at every reference point, and its local affine pieces blended by the state's distance to the cycle
(``pipeline.field.local_affine``: why not the thesis' polynomial is said there, measured).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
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
        blend_widths, input_ridges: further candidates (empty: the single ``blend_width``,
            ``input_ridge``); every combination is built, the first being (``blend_width``,
            ``input_ridge``), and ``validate_field`` chooses among them on starts of its own.
    """

    j: Annotated[int, Field(ge=1, le=200)] = 20
    input_ridge: Positive = 1.0
    velocity_weight: Positive = 0.3
    blend_width: NonNegative = 0.3
    substeps: Annotated[int, Field(ge=1, le=200)] = 16
    blend_widths: tuple[NonNegative, ...] = ()
    input_ridges: tuple[Positive, ...] = ()


@dataclass(frozen=True)
class CoreFieldOutput:
    """The field (the first candidate), every candidate, and the linearised cycle they were built
    on (in full coordinates)."""

    robot: str
    field: LocalAffineField
    cycle: CoreLinearisedCycle
    candidates: tuple = ()


def run(params: CoreFieldParams, ctx: StageContext, *, optimise: OptimiseOutput,
        gait_schedule: ContactSchedule) -> CoreFieldOutput:
    motion = optimise.optimised
    mb = load_multibody(motion.robot)
    with ctx.progress(f"linearise {motion.robot}'s hybrid dynamics along the motion", total=None):
        cycle = linearise_core_cycle(mb, motion, gait_schedule, substeps=params.substeps)
    drop, lin = None, cycle
    if mb.base_index:
        try:                          # on a flat floor nothing depends on where the robot stands
            lin, drop = without(cycle, mb.base_index[0]), mb.base_index[0]
        except ValueError as exc:
            ctx.log(f"fit_core_field: the base's x stays in the field's state ({exc})")
    index = tuple(c for c in range(mb.nq + mb.nv) if c != drop)
    widths = (params.blend_width,) + tuple(w for w in params.blend_widths if w != params.blend_width)
    ridges = (params.input_ridge,) + tuple(r for r in params.input_ridges if r != params.input_ridge)
    candidates, by_ridge = [], {}
    for ridge in ridges:
        for width in widths:
            settings = LocalFieldSettings(j=params.j, input_ridge=ridge,
                                          velocity_weight=params.velocity_weight, blend_width=width)
            if ridge not in by_ridge:                 # the gains depend on ε, not on σ
                by_ridge[ridge] = fit_local_field(lin, index, mb.nq - (drop is not None), mb.torque_limit,
                                                  settings)
            candidates.append(replace(by_ridge[ridge], blend_width=float(width), settings=settings))
    for f in by_ridge.values():
        ctx.log(f"fit_core_field: {lin.size} reference points, {len(index)} state coordinates, "
                f"{mb.nu} motors; linearisation defect ≤ {cycle.defect.max():.3g}; pull-back law (j "
                f"{params.j}, ε {f.settings.input_ridge:g}) cycle multiplier {f.closed_loop_multiplier:.3g} "
                f"on the linear model; |K| ≤ {abs(f.gains).max():.3g}")
    return CoreFieldOutput(robot=motion.robot, field=candidates[0], cycle=cycle,
                           candidates=tuple(candidates))


STAGE = Stage.from_function(run, name="fit_core_field", version=2, params=CoreFieldParams,
                            output=CoreFieldOutput)
