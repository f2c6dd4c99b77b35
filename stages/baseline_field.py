"""Stage ``baseline_field``: the clock-free field built on the unoptimised baseline, in PyBullet
(thesis fig. 5.5: a controller built from the unoptimised human data is unstable; from the
optimised data it is stable).

The baseline (``OptimiseOutput.baseline``: the human's motion on the robot as it is, with the
least-squares inverse dynamics as its torques, which leave the equations of motion violated) is
linearised and its field built exactly as ``fit_core_field`` built the chosen candidate
(``pipeline.field.core_fit``: the same substeps, touchdown and coordinates; the horizon j, blend
width σ and ridge ε ``validate_field`` chose), and run in PyBullet as ``validate_field`` runs the
optimised motion's field (``pipeline.sim.field_runs``: sampled at the motion's mean interval, in a
world of its own per run) for ``cycles`` periods from two starts: the baseline's own first knot
and the optimised motion's (the start the optimised field is judged from). The report compares
them with the optimised field's run from its first knot (``validate_field``'s reference run).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.field.core_fit import core_field, core_linear_model
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.params import stage_params
from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import family_files
from pipeline.sim.field_runs import FieldLaw, WalkRun, run_law
from pipeline.sim.multibody_bullet import BulletWorld
from stages.fit_core_field import CoreFieldOutput
from stages.validate_field import FieldValidation

STARTS = ("baseline's first knot", "optimised first knot")
"""The two starts, in ``BaselineField.runs``' order."""


@stage_params("baseline_field")
class BaselineFieldParams:
    """cycles: periods of run time per run; log_every: physics steps per logged sample."""

    cycles: Annotated[int, Field(ge=1, le=1000)] = 10
    log_every: Annotated[int, Field(ge=1)] = 20


@dataclass(frozen=True)
class BaselineField:
    """The baseline's field and its runs: its settings (j, σ, ε), the baseline's equation-of-motion
    residual [N·m], the linearisation defect along it and along the optimised motion (how far each
    cycle's linear steps are from the next knot), the law's cycle multiplier on its linear model,
    and the runs from ``STARTS`` (``WalkRun``: cycles walked, the fall); the periods asked for."""

    robot: str
    horizon: int
    blend_width: float
    input_ridge: float
    eom_residual_max_nm: float
    defect_max: float
    optimised_defect_max: float
    multiplier: float
    runs: tuple[WalkRun, ...]
    cycles_asked: int


def run(params: BaselineFieldParams, ctx: StageContext, *, optimise: OptimiseOutput,
        fit_core_field: CoreFieldOutput, validate_field: FieldValidation) -> BaselineField:
    baseline, motion = optimise.baseline, optimise.optimised
    candidates = tuple(fit_core_field.candidates) or (fit_core_field.field,)
    chosen = candidates[validate_field.chosen]
    mb = load_multibody(baseline.robot)
    with ctx.progress(f"the field on the unoptimised baseline of {baseline.robot} (j {chosen.settings.j}, "
                      f"σ {chosen.blend_width:g}, ε {chosen.settings.input_ridge:g})", total=None):
        model = core_linear_model(mb, baseline, optimise.schedule, substeps=fit_core_field.substeps,
                                  touchdown=fit_core_field.touchdown, coordinates=fit_core_field.coordinates)
        field = core_field(mb, model, chosen.settings)
    control_s = float(baseline.period_s) / len(model.cycle.dt_s)        # as validate_field samples the field
    runs = []
    with ctx.progress(f"PyBullet, {baseline.robot}: the baseline's field from {len(STARTS)} starts, "
                      f"{params.cycles} periods each", total=None):
        for label, source in zip(STARTS, (baseline, motion)):
            with BulletWorld(baseline.robot) as world:
                runs.append(run_law(world, FieldLaw(field, control_s), label, np.asarray(source.q[0], float),
                                    np.asarray(source.v[0], float), float(params.cycles), float(baseline.period_s),
                                    float(baseline.travel_m), params.log_every, np.asarray(baseline.q)))
    residual = float(baseline.checks.get("eom_residual_max", float("nan")))
    ctx.log(f"baseline_field: EoM residual of the baseline {residual:.3g} N·m, linearisation defect ≤ "
            f"{model.cycle.defect.max():.3g} (optimised: {fit_core_field.cycle.defect.max():.3g}), cycle "
            f"multiplier {field.closed_loop_multiplier:.3g}; "
            + "; ".join(f"from the {r.label}: {r.cycles} cycles"
                        + (f", fell at {r.run.fall_time_s:.2f} s ({r.run.fall_reason})" if r.run.fell else ", no fall")
                        for r in runs))
    return BaselineField(robot=baseline.robot, horizon=int(chosen.settings.j), blend_width=float(chosen.blend_width),
                         input_ridge=float(chosen.settings.input_ridge), eom_residual_max_nm=residual,
                         defect_max=float(model.cycle.defect.max()),
                         optimised_defect_max=float(fit_core_field.cycle.defect.max()),
                         multiplier=float(field.closed_loop_multiplier), runs=tuple(runs),
                         cycles_asked=params.cycles)


def data_files(params: BaselineFieldParams) -> dict:
    """Every legged robot's URDF and description (the world loads the robot the input names)."""
    return family_files("legged")


STAGE = Stage.from_function(run, name="baseline_field", version=1, params=BaselineFieldParams,
                            output=BaselineField, files=data_files)
