"""A recorded walk's report on any legged robot (the ``biped`` chain's ``report`` stage): its
``[report]`` params and its ``ReportPart``, wiring ``recorded_walk_criteria``, ``_figures``,
``_markdown`` (key figures and ``report.md``) and ``_recording``.

It reads ``import_markers``, ``reduce``, ``gait_schedule``, ``optimise``, ``validate_field``,
``hybrid_basin`` and ``track``: the optimised motion checked against the robot's description and
the gait schedule, the clock-free field's PyBullet runs (``validate_field``) and its random starts
on the hybrid model (``hybrid_basin``), and the tracking yardstick (``track``).

``CLIP_PART`` is the same report for a core motion retargeted from a clip (the ``tapdance``
chain: ``import``, ``contact_schedule`` in place of ``import_markers``, ``gait_schedule``). The
schedule is then the one the motion was optimised under (``OptimiseOutput.schedule``), and the
rows and figures that compare with a recorded stride's retargeting (tracking RMS per motion joint,
the human's landmarks) are left out: a clip's human angles are the thesis' two-link (θ1, θ2), not
the robot's joints.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated, Mapping, Sequence

from pydantic import Field

from pipeline.params import Count, Fraction, PositiveFinite, stage_params
from pipeline.report.claims import baseline_field_claim, single_robot_claims
from pipeline.report.criteria import Criterion
from pipeline.report.figures import fig_convergence, fig_svd
from pipeline.report.part import FigureList, Inputs, ReportPart
from pipeline.report.recorded_walk_criteria import evaluate_recorded_walk
from pipeline.report.recorded_walk_figures import recorded_walk_figures
from pipeline.report.recorded_walk_markdown import recorded_walk_key_figures, write_recorded_walk_report
from pipeline.report.recorded_walk_recording import write_recorded_walk_recording


@stage_params("report")
class RecordedReportParams:
    """Thresholds of a recorded walk's report (the ``biped`` chain's ``[report]`` table).

    Attributes:
        eom_residual_max: max equation-of-motion residual, every coordinate including the base's
            rows [N, N·m].
        periodicity_tolerance: max |x(T⁺) − x(0)| modulo the forward travel, and max jump at a
            switch against the impact map [m, rad, m/s, rad/s].
        normal_force_tolerance_n: how far below f_min (``[optimise] min_normal_force_n``) an active
            point's normal force may be, and the largest force on an inactive point [N].
        friction_tolerance_n: max |f_t| − μ f_n of an active point [N].
        torque_slack_nm: allowed excess over each motor's limit in the robot's description [N·m].
        joint_limit_tolerance_rad: max excess past a URDF position limit [rad].
        hold_tolerance_m: max drift of a held contact coordinate (a sticking point's x from its
            touchdown, an active point's height) [m].
        hold_speed_tolerance_m_s: max speed of a held contact coordinate [m/s].
        clearance_min_m: min height of an inactive contact point [m] (≤ 0: a tolerance).
        switch_time_tolerance_s: max |switch instant − the schedule's| and |period − the
            schedule's| [s].
        max_tracking_rms_deg: RMS of robot − human per motion joint [deg] (informational rows).
        clip_tracking_rms_deg: for a clip (``CLIP_PART``), the bound on the RMS of robot − the
            clip's angle per motion joint in the description's order [deg] (gating; the tap
            dance's (θ1, θ2) bounds; ``clip_criteria``).
        min_stance_agreement: for a clip, the smallest fraction of its frames where θ1's sign names
            the weight-bearing foot (gating; the import's own refusal bound is ``[import]``'s).
        period_tolerance_fraction: for a clip, how far the field's PyBullet period from the
            reference start may be from the clip's, as a fraction of it.
        pace_gating: whether that period row decides the run (the tap dance's report gates it).
        robustness_gating: whether the random starts' survivor rows (PyBullet and the hybrid
            model), the pushes and the model errors decide the run (false only where the counts are
            too small to judge a basin, as in the quick test experiment).
        claim_switch_tolerance_s: for a clip, how close the robot's own θ1 zero crossings must come
            to the clip's switch instants for the thesis' fig. 5.1 claim to count as confirmed [s]
            (``claims``; the report's "Thesis claims" section).
        yardstick_min_cycles: cycles the PyBullet tracking yardstick should complete [cycles].
        min_perturbed_survivors: perturbed yardstick starts that should complete
            ``yardstick_min_cycles`` [runs].
        yardstick_gating: whether the yardstick's rows decide the run (false: informational; the
            project's controller is the clock-free field).
        field_min_cycles: cycles the clock-free field must complete in PyBullet [cycles] (gating).
        min_push_ns: the horizontal impulse the field must recover from at every push phase, each
            direction [N·s] (gating, when ``validate_field`` ran pushes; the project's robustness
            target, as the two-link report's).
        min_hybrid_fraction: the fraction of ``hybrid_basin``'s random starts that must complete its
            cycles on the hybrid model (gating, when the stage ran starts; the project's target
            95 of 100).
        sliding_height_max_m: max height y_m of a sliding (roller) heel while it slides [m]; a row
            of a schedule travelling backward (the moonwalk; thesis eqs. 5.37–5.38).
        max_rate_hz: max sample rate of the series in ``run.rrd`` [Hz].
    """

    eom_residual_max: PositiveFinite = 1e-6
    periodicity_tolerance: PositiveFinite = 1e-6
    normal_force_tolerance_n: PositiveFinite = 1e-6
    friction_tolerance_n: PositiveFinite = 1e-6
    torque_slack_nm: Annotated[float, Field(ge=0, le=1e-6)] = 1e-9
    joint_limit_tolerance_rad: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    hold_tolerance_m: PositiveFinite = 1e-9
    hold_speed_tolerance_m_s: PositiveFinite = 1e-6
    clearance_min_m: Annotated[float, Field(allow_inf_nan=False)] = -1e-9
    switch_time_tolerance_s: PositiveFinite = 1e-9
    max_tracking_rms_deg: PositiveFinite = 5.0
    clip_tracking_rms_deg: tuple[PositiveFinite, ...] = (3.0, 8.0)
    min_stance_agreement: Fraction = 0.7
    period_tolerance_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.05
    pace_gating: bool = False
    robustness_gating: bool = True
    claim_switch_tolerance_s: PositiveFinite = 1e-3
    yardstick_min_cycles: Annotated[int, Field(ge=1)] = 10
    min_perturbed_survivors: Count = 4
    yardstick_gating: bool = False
    field_min_cycles: Annotated[int, Field(ge=1)] = 10
    min_push_ns: PositiveFinite = 0.2
    min_hybrid_fraction: Annotated[float, Field(ge=0, le=1)] = 0.95
    sliding_height_max_m: PositiveFinite = 1e-6
    max_rate_hz: PositiveFinite = 200.0


def _stride(inputs: Inputs):
    """The recorded stride (``import_markers``), or None for a clip's chain."""
    return inputs.get("import_markers")


def _schedule(inputs: Inputs):
    """The gait schedule, or the one the motion was optimised under."""
    schedule = inputs.get("gait_schedule")
    return schedule if schedule is not None else inputs["optimise"].schedule


def _criteria(params: RecordedReportParams, inputs: Inputs) -> list[Criterion]:
    return evaluate_recorded_walk(params, _stride(inputs), _schedule(inputs), inputs["optimise"],
                                  inputs.get("track"), inputs.get("validate_field"), inputs.get("hybrid_basin"),
                                  clip=inputs.get("import"))


def _figures(params: RecordedReportParams, inputs: Inputs, fig_dir: Path) -> FigureList:
    out = recorded_walk_figures(_stride(inputs), _schedule(inputs), inputs["optimise"],
                                inputs.get("track"), fig_dir, validation=inputs.get("validate_field"),
                                min_cycles=params.field_min_cycles, min_push_ns=params.min_push_ns,
                                clip=inputs.get("import"), hybrid=inputs.get("hybrid_basin"),
                                baseline=inputs.get("baseline_field"))
    out += fig_convergence(inputs["optimise"], fig_dir)     # the optimiser's iterations (fig. 4.6)
    if inputs.get("reduce") is not None:
        out += fig_svd(inputs["reduce"], fig_dir)           # the motion's SVD (§4.2.2)
    return out


def _key_figures(params: RecordedReportParams, inputs: Inputs, criteria: Sequence[Criterion],
                 stage_seconds: Mapping[str, float | None]) -> dict:
    figures = recorded_walk_key_figures(_stride(inputs), inputs.get("reduce"), _schedule(inputs),
                                        inputs["optimise"], inputs.get("track"), criteria,
                                        optimise_seconds=stage_seconds.get("optimise"),
                                        validation=inputs.get("validate_field"))
    clip = inputs.get("import")
    if clip is not None:   # a clip's chain: its file, period and stance agreement
        figures["clip"] = {"source": Path(clip.source).name, "period_s": float(clip.period_s),
                           "stance_agreement": float(clip.stance_agreement)}
    return figures


def _recording(params: RecordedReportParams, inputs: Inputs, path: Path) -> object:
    validation = inputs.get("validate_field")
    return write_recorded_walk_recording(
        path, _stride(inputs), inputs["optimise"], inputs.get("track"), params.max_rate_hz,
        field_run=validation.runs["field"][0].run if validation is not None else None)


def _markdown(params: RecordedReportParams, inputs: Inputs, path: Path, experiment: str, created: str,
              criteria: Sequence[Criterion], figure_list: Sequence[tuple[str, str]], figures: dict) -> object:
    claims = (single_robot_claims(inputs["optimise"].optimised, params.claim_switch_tolerance_s)
              + baseline_field_claim(inputs.get("baseline_field"), inputs.get("validate_field"),
                                     params.field_min_cycles)
              if inputs.get("import") is not None else None)   # the thesis' claims concern its clips
    return write_recorded_walk_report(path, experiment, created, criteria, figure_list, figures, claims)


PART = ReportPart(params=RecordedReportParams,
                  inputs=("import_markers", "reduce", "gait_schedule", "optimise", "validate_field", "hybrid_basin",
                          "track"),
                  criteria=_criteria, figures=_figures, key_figures=_key_figures, recording=_recording,
                  markdown=_markdown)

CLIP_PART = replace(PART, inputs=("import", "reduce", "contact_schedule", "optimise", "validate_field",
                                  "baseline_field", "hybrid_basin", "track"))
