"""Stage ``fit_field``: the trajectory-attractor field u = h(x) around the optimised cycle (thesis
ch. 2), the same for the unoptimised human data, and both checked in closed loop on the Pinocchio
hybrid model before PyBullet sees them."""
from __future__ import annotations

from dataclasses import fields, replace
from typing import Annotated, Any, Mapping

from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.field.attractor import FieldOutput
from pipeline.field.build import FieldSettings
from pipeline.field.selection import BasinTrials, select_field
from pipeline.params import Count, NonNegative, Positive, stage_params
from pipeline.sim.sweep import backend_from_environment
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.robots.model import load_robot


@stage_params("fit_field")
class FitFieldParams:
    """Field settings (see ``pipeline.field.build.FieldSettings`` for each) and the selection.

    Defaults, and why (measured on tapdance-small, N = 200):
        j = 60 steps (0.38 s, 30 % of a cycle): shorter horizons leave the rocking mode, an
            inverted pendulum about the stance foot, unstable (cycle multiplier of the pull-back
            law ≈ 100 at j = 20, 0.33 at j = 60); at j = 100 the gains grow past what a
            polynomial fits and every candidate fell within 1 s.
        degrees = (4, 5, 6), gradient_weights = (0.3, 1.0): the candidates tried on the hybrid
            model (``pipeline.field.selection``); degree 3 cannot carry the phase-dependent gains.
        m = 10 perturbed states × 20 pairs each per reference point: 40 000 pairs for 200 points.
        spread = 0.1: the ±10 % perturbations the simulate stage then applies.
        selection_cycles: cycles of each closed-loop trial on the hybrid model.
        selection_perturbed_starts, selection_seed: perturbed starts (±spread of the amplitude) of
            each trial besides the reference start, and the seed of their sign patterns (not the
            simulate stage's: PyBullet is then tried from starts the selection has not seen).
            Default 0: on tapdance-small every candidate lost the same one of 2 perturbed starts on
            the hybrid model (tilt past 0.35 rad at 0.49 s) while PyBullet kept all 5 of its own,
            so the extra trials did not discriminate and their tie-break picked a field whose
            PyBullet period was 7.7 % long (1.365 s) against 1.0 % for the reference-only choice.
        js, input_ridges, spreads: further candidate horizons j, input ridges ε and spreads (empty:
            the single ``j``, ``input_ridge``, ``spread``); every combination with the degrees and
            gain weights is fitted and tried.
        basin_starts, basin_seed, basin_fraction, basin_cycles: rank the candidates by their basin
            on the hybrid model first — the share of ``basin_starts`` random starts (uniform in
            ±``basin_fraction`` of each amplitude, from ``basin_seed``, not the simulate stage's
            seed) and the 16 box corners that run ``basin_cycles`` cycles without a fall (0: off).
    """

    # the field settings' defaults live in FieldSettings, in one place
    m: Annotated[int, Field(ge=1)] = FieldSettings.m
    j: Annotated[int, Field(ge=1)] = FieldSettings.j
    degrees: Annotated[tuple[Annotated[int, Field(ge=1, le=8)], ...], Field(min_length=1)] = (4, 5, 6)
    gradient_weights: Annotated[tuple[NonNegative, ...], Field(min_length=1)] = (0.3, 1.0)
    spread: Annotated[float, Field(gt=0, le=1)] = FieldSettings.spread
    pairs_per_sequence: Annotated[int, Field(ge=1)] = FieldSettings.pairs_per_sequence
    input_ridge: Positive = FieldSettings.input_ridge
    velocity_weight: Positive = FieldSettings.velocity_weight
    fit_ridge: NonNegative = FieldSettings.fit_ridge
    seed: int = FieldSettings.seed
    substeps: Annotated[int, Field(ge=1)] = FieldSettings.substeps
    selection_cycles: Annotated[int, Field(ge=1)] = 10
    selection_perturbed_starts: Annotated[int, Field(ge=0, le=15)] = 0
    selection_seed: int = 1
    hybrid_substeps: Annotated[int, Field(ge=1)] = 6
    js: tuple[Annotated[int, Field(ge=1)], ...] = ()
    input_ridges: tuple[Positive, ...] = ()
    spreads: tuple[Annotated[float, Field(gt=0, le=1)], ...] = ()
    basin_starts: Count = 0
    basin_seed: int = 2
    basin_fraction: Annotated[float, Field(gt=0, le=1)] = 0.1
    basin_cycles: Annotated[int, Field(ge=2)] = 10

    def field_settings(self) -> FieldSettings:
        names = {f.name for f in fields(FieldSettings)} - {"degree", "gradient_weight"}
        return FieldSettings(degree=self.degrees[0], gradient_weight=self.gradient_weights[0],
                             **{k: getattr(self, k) for k in names})


def run(params: FitFieldParams, inputs: Mapping[str, Any], ctx: StageContext) -> FieldOutput:
    out: OptimiseOutput = inputs["optimise"]
    robot = load_robot(out.optimised.robot)
    base = params.field_settings()
    fitted, checks = {}, []
    n_grid = len(params.degrees) * len(params.gradient_weights)
    n_designed = (n_grid * max(1, len(params.js)) * max(1, len(params.input_ridges))
                  * max(1, len(params.spreads)))
    basin = BasinTrials(basin_starts=params.basin_starts, basin_seed=params.basin_seed,
                        basin_fraction=params.basin_fraction, basin_cycles=params.basin_cycles,
                        backend=backend_from_environment())

    def designed(name: str) -> dict:
        """The basin-designed candidates are the optimised field's; the baseline (a
        counter-example that falls from every start) keeps the degree × gain-weight grid."""
        if name != "optimised":
            return {}
        return {"js": tuple(params.js), "input_ridges": tuple(params.input_ridges),
                "spreads": tuple(params.spreads), "basin": basin}

    for name, traj in (("optimised", out.optimised), ("baseline", out.baseline)):
        n_trials = n_designed if name == "optimised" else n_grid
        with ctx.progress(f"field ({name}): fit + hybrid trial per candidate", total=n_trials) as bar:
            def on_trial(t, bar=bar, name=name):
                s = t.summary()
                bar.advance(1, degree=t.degree, fell=s["fell"])
                ctx.log(f"fit_field {name}: degree {t.degree}, gradient weight {t.gradient_weight}, "
                        f"j {s['j']}, input ridge {s['input_ridge']:g}, spread {s['spread']:g}: basin "
                        f"share {s['basin_share']:.3f}, "
                        f"{'fell at %.2f s' % s['survived_s'] if s['fell'] else 'no fall'} "
                        f"({s['starts_fallen']} of {s['starts']} starts fell), "
                        f"period {s['period_s']:.3f} s (reference {traj.period_s:.3f} s), orbit RMS "
                        f"{s['orbit_rms_fraction']:.3f}, fit RMS {t.field.fit_rms_nm:.4f} N·m")
            best, trials = select_field(robot, traj, base, tuple(params.degrees),
                                        tuple(params.gradient_weights), params.selection_cycles,
                                        params.hybrid_substeps, name,
                                        perturbed_starts=params.selection_perturbed_starts,
                                        fraction=params.spread, seed=params.selection_seed,
                                        on_trial=on_trial, **designed(name))
        settings = dict(best.field.settings)
        settings["selection"] = [t.summary() for t in trials]
        settings["selected"] = {"degree": best.degree, "gradient_weight": best.gradient_weight,
                                "j": best.field.settings["j"],
                                "input_ridge": best.field.settings["input_ridge"],
                                "spread": best.field.settings["spread"],
                                "basin_share": best.basin_share}
        fitted[name] = replace(best.field, settings=settings)
        checks.extend(best.rollouts)
        ctx.log(f"fit_field {name}: selected degree {best.degree}, gradient weight "
                f"{best.gradient_weight}, j {best.field.settings['j']}, input ridge "
                f"{best.field.settings['input_ridge']:g}, spread {best.field.settings['spread']:g}, "
                f"basin share {best.basin_share:.3f} ({best.field.n_pairs} pairs)")
    return FieldOutput(optimised=fitted["optimised"], baseline=fitted["baseline"],
                       hybrid_check=tuple(checks))


STAGE = Stage(name="fit_field", version=4, params=FitFieldParams, inputs=("optimise",),
              output=FieldOutput, run=run)
