"""Stage ``fit_smooth_field``: the trajectory-attractor field u = h(x) of thesis ch. 2 around the
source body's regulated motion — the same construction as the tap-dance robot's
(``pipeline.field.build.fit_field_on_cycle``) on the linear discrete model, whose cycle has no
impacts — with the degree chosen by closed-loop trials on that model."""
from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Any, Mapping

from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import StageFailure
from pipeline.field.build import FieldSettings
from pipeline.linear.cycle import linear_cycle
from pipeline.linear.field_selection import select_smooth_field
from pipeline.linear.regulated_motion import RegulatedMotion
from pipeline.linear.smooth_field import SmoothFieldOutput
from pipeline.params import NonNegative, Positive, stage_params


@stage_params("fit_smooth_field")
class FitSmoothFieldParams:
    """``[fit_smooth_field]``: the field settings (``FieldSettings``) and the selection trials.

    Defaults that differ from the tap-dance robot's, measured on cartpole_small swaying ±0.2 m
    (2 s, N = 200; closed loop on the discrete model from the reference and 2 perturbed starts):
        input_ridge = 0.01 [1/N²]: with the tap-dance value 10 (for inputs of 0.2 N·m) the
            pull-back law barely pushes, the pendulum's unstable mode (5.6 1/s) wins, and all 12
            candidates tried (degrees 3–5, j = 20 and 60, gain weights 0.3 and 1) diverged; at 0.01
            the degree-3 and degree-5 fields (gain weight 1, j = 60) came back to within 1–3 % of the orbit.
        j = 60 steps (0.6 s): at j = 20 the degree-5 field diverged from one of the three starts.
        degrees = (3, 4, 5), gradient_weights = (1.0,): the candidates of the trials.
    selection_cycles: reference periods per trial; selection_perturbed_starts: starts besides the
    reference one (±spread of the amplitude, ``pipeline.sim.starts``); selection_seed: their signs.
    """

    m: Annotated[int, Field(ge=1)] = FieldSettings.m
    j: Annotated[int, Field(ge=1)] = 60
    degrees: Annotated[tuple[Annotated[int, Field(ge=1, le=7)], ...], Field(min_length=1)] = (3, 4, 5)
    gradient_weights: Annotated[tuple[NonNegative, ...], Field(min_length=1)] = (1.0,)
    spread: Annotated[float, Field(gt=0, le=1)] = FieldSettings.spread
    pairs_per_sequence: Annotated[int, Field(ge=1)] = FieldSettings.pairs_per_sequence
    input_ridge: Positive = 0.01
    velocity_weight: Positive = FieldSettings.velocity_weight
    fit_ridge: NonNegative = FieldSettings.fit_ridge
    seed: int = FieldSettings.seed
    selection_cycles: Annotated[int, Field(ge=2)] = 20
    selection_perturbed_starts: Annotated[int, Field(ge=0, le=16)] = 4
    selection_seed: int = 1

    def field_settings(self) -> FieldSettings:
        return FieldSettings(m=self.m, j=self.j, degree=self.degrees[0],
                             spread=self.spread, pairs_per_sequence=self.pairs_per_sequence,
                             input_ridge=self.input_ridge, velocity_weight=self.velocity_weight,
                             gradient_weight=self.gradient_weights[0], fit_ridge=self.fit_ridge,
                             seed=self.seed)


def run(params: FitSmoothFieldParams, inputs: Mapping[str, Any], ctx: StageContext) -> SmoothFieldOutput:
    motion: RegulatedMotion = inputs["regulated_motion"]
    lin = linear_cycle(motion)
    total = len(params.degrees) * len(params.gradient_weights)
    with ctx.progress(f"field ({motion.body}): fit + trial per candidate", total=total) as bar:
        def on_trial(t):
            s = t.summary()
            bar.advance(1, degree=t.degree, diverged=s["diverged"])
            ctx.log(f"fit_smooth_field: degree {t.degree}, gradient weight {t.gradient_weight}: "
                    f"{s['diverged']} of {s['starts']} starts diverged, final orbit distance "
                    + ", ".join(f"{d:.3g}" for d in s["final_distance"])
                    + f"; fit RMS {t.field.fit_rms_nm:.3g} N")
        best, trials = select_smooth_field(
            motion, lin, params.field_settings(), tuple(params.degrees), tuple(params.gradient_weights),
            params.selection_cycles, params.selection_perturbed_starts, params.spread,
            params.selection_seed, on_trial)
    summaries = tuple(t.summary() for t in trials)
    if any(r.diverged for r in best.runs):
        raise StageFailure("no candidate field keeps the source body on its motion in the trials on "
                           "its own model", {"trials": list(summaries)})
    selected = {"degree": best.degree, "gradient_weight": best.gradient_weight}
    settings = dict(best.field.settings)
    settings["selected"] = selected
    ctx.log(f"fit_smooth_field: selected degree {best.degree}, gradient weight {best.gradient_weight}")
    return SmoothFieldOutput(field=replace(best.field, settings=settings), selection=summaries,
                             selected=selected)


STAGE = Stage(name="fit_smooth_field", version=1, params=FitSmoothFieldParams,
              inputs=("regulated_motion",), output=SmoothFieldOutput, run=run)
