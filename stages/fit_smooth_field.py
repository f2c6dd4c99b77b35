"""Stage ``fit_smooth_field``: the trajectory-attractor field u = h(x) of thesis ch. 2 around the
source body's regulated motion — the same construction as the tap-dance robot's
(``pipeline.field.build.fit_field_on_cycle``) on the linear discrete model, whose cycle has no
impacts — with the degree chosen by closed-loop trials on that model."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError, StageFailure
from pipeline.field.build import FieldSettings
from pipeline.linear.cycle import linear_cycle
from pipeline.linear.field_selection import select_smooth_field
from pipeline.linear.regulated_motion import RegulatedMotion
from pipeline.linear.smooth_field import SmoothFieldOutput


@dataclass(frozen=True)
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

    m: int = FieldSettings.m
    j: int = 60
    degrees: tuple = (3, 4, 5)
    gradient_weights: tuple = (1.0,)
    spread: float = FieldSettings.spread
    pairs_per_sequence: int = FieldSettings.pairs_per_sequence
    input_ridge: float = 0.01
    velocity_weight: float = FieldSettings.velocity_weight
    fit_ridge: float = FieldSettings.fit_ridge
    seed: int = FieldSettings.seed
    selection_cycles: int = 20
    selection_perturbed_starts: int = 4
    selection_seed: int = 1

    def __post_init__(self) -> None:
        rules = [("m", self.m >= 1, "≥ 1"), ("j", self.j >= 1, "≥ 1"),
                 ("degrees", len(self.degrees) >= 1 and all(isinstance(d, int) and 1 <= d <= 7 for d in self.degrees),
                  "a non-empty list of integers in 1..7"),
                 ("gradient_weights", len(self.gradient_weights) >= 1 and all(w >= 0 for w in self.gradient_weights),
                  "a non-empty list of numbers ≥ 0"),
                 ("spread", 0.0 < self.spread <= 1.0, "in (0, 1]"),
                 ("pairs_per_sequence", self.pairs_per_sequence >= 1, "≥ 1"),
                 ("input_ridge", self.input_ridge > 0.0, "> 0"),
                 ("velocity_weight", self.velocity_weight > 0.0, "> 0"),
                 ("fit_ridge", self.fit_ridge >= 0.0, "≥ 0"),
                 ("selection_cycles", self.selection_cycles >= 2, "≥ 2"),
                 ("selection_perturbed_starts", 0 <= self.selection_perturbed_starts <= 16, "in 0..16")]
        for key, ok, rule in rules:
            if not ok:
                raise ParamError(f"[fit_smooth_field] {key} = {getattr(self, key)!r}: must be {rule}")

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
