"""The report stage (sink): validation criteria, figures, Rerun recording and Markdown report.

Two stages share the name (and the ``[report]`` table), one per chain, each with its own params:
``STAGE`` reports the tap dance (``tapdance`` chain: the field, the closed loops, the baseline);
``RECORDED_STAGE`` a recorded walk on any legged robot (``biped`` chain: the optimised motion
against its robot's description and its gait schedule, the PyBullet tracking yardstick; its parts
are ``pipeline.report.recorded_walk_criteria``, ``_figures``, ``_recording`` and ``_markdown``).

Writes into ``ctx.report_dir``: ``report.md``, ``figures/*.png``, ``validation.json``,
``validation.xml`` and ``run.rrd``, and returns their sha256 digests as a ``FileManifest``.
A failed criterion does not fail the stage: the report records it.
"""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path
from typing import Annotated, Any, Mapping

from pydantic import Field

from pipeline.engine.stage import FileManifest, Stage, StageContext
from pipeline.params import Count, Fraction, PositiveFinite, stage_params
from pipeline.report.criteria import evaluate
from pipeline.report.figures import all_figures
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.report.claims import single_robot_claims
from pipeline.report.markdown import FIGURES_DIR, write_report
from pipeline.report.recording import RobotGeometry, write_recording
from pipeline.report.publish import log_verdict, publish
from pipeline.report.recorded_walk_criteria import evaluate_recorded_walk
from pipeline.report.recorded_walk_figures import recorded_walk_figures
from pipeline.report.recorded_walk_markdown import recorded_walk_key_figures, write_recorded_walk_report
from pipeline.report.recorded_walk_recording import write_recorded_walk_recording
from pipeline.report.validation_files import key_figures

@stage_params("report")
class ReportParams:
    """Thresholds of the validation criteria (``[report]`` table of an experiment file).

    Attributes:
        eom_residual_max: max equation-of-motion residual of the optimised motion [N·m].
        torque_limit_nm: head motor torque limit [N·m].
        torque_slack_nm: allowed excess over the torque limit, 0 ≤ slack ≤ 1e-9 [N·m].
        switch_time_tolerance_s: max |robot − human| switch instant, and |robot − human| period [s]
            (the transcription puts the switches exactly at the human's instants).
        periodicity_tolerance: max |x(T⁺) − x(0)| after the impact map [rad, rad/s].
        stance_drift_tolerance_m: max stance-foot pivot displacement [m].
        swing_clearance_min_m: min swing-foot height above the floor [m] (≤ 0: a tolerance).
        joint_limit_tolerance_rad: max joint-limit violation [rad].
        min_cycles: cycles a PyBullet run must complete without falling.
        min_perturbed_survivors: perturbed starts that must complete ``min_cycles``.
        orbit_rms_max_fraction: max steady orbit RMS distance / amplitude, reference start.
        period_tolerance_fraction: allowed relative deviation of the simulated step period from
            the human's.
        max_rate_hz: max sample rate of the series in ``run.rrd`` [Hz].
        claim_switch_tolerance_s: how close the robot's own θ1 zero crossings must come to the
            human's switch instants for the thesis' fig. 5.1 claim to count as confirmed [s].
        min_survival_fraction: smallest share of the random starts (hybrid model and PyBullet) that
            must complete ``min_cycles`` (0.95: 95 of 100, 19 of 20).
        min_push_ns: smallest horizontal impulse on the leg [N·s] that must be recovered at mid
            stance, outward and inward.
        robustness_gating: whether the robustness criteria decide the run (false only where the
            counts are too small to judge a basin, as in the quick test experiment).
        max_tracking_rms_deg: (θ1, θ2) largest RMS of robot − human angle over the cycle [deg].
        min_stance_agreement: smallest fraction of the human's frames where θ1's sign names the
            weight-bearing foot (the import's stance rule; its own refusal bound is [import]'s).
    The robot is drawn in ``run.rrd`` with the lengths of the robot the motion was made for.
    """

    eom_residual_max: PositiveFinite = 1e-6
    torque_limit_nm: PositiveFinite = 1.5
    torque_slack_nm: Annotated[float, Field(ge=0, le=1e-9)] = 1e-9
    switch_time_tolerance_s: PositiveFinite = 1e-9
    periodicity_tolerance: PositiveFinite = 1e-6
    stance_drift_tolerance_m: PositiveFinite = 1e-9
    swing_clearance_min_m: Annotated[float, Field(allow_inf_nan=False)] = -1e-9
    joint_limit_tolerance_rad: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    min_cycles: Annotated[int, Field(ge=1)] = 30
    min_perturbed_survivors: Count = 4
    orbit_rms_max_fraction: PositiveFinite = 0.15
    period_tolerance_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.05
    max_rate_hz: PositiveFinite = 200.0
    claim_switch_tolerance_s: PositiveFinite = 1e-3
    min_survival_fraction: PositiveFinite = 0.95
    min_push_ns: PositiveFinite = 0.2
    robustness_gating: bool = True
    max_tracking_rms_deg: tuple[PositiveFinite, PositiveFinite] = (3.0, 8.0)
    min_stance_agreement: Fraction = 0.7


def _geometry(robot_name: str) -> RobotGeometry:
    """The drawing geometry of the robot the motion was made for, read off its model: feet
    spacing, feet midpoint → head joint, head joint → head centre of mass [m]."""
    robot = load_robot(robot_name)
    head = robot.model.getJointId("head_joint")
    spacing = float(abs(robot.foot_local[RIGHT][0] - robot.foot_local[LEFT][0]))
    return RobotGeometry(foot_spacing_m=spacing,
                         leg_length_m=float(robot.model.jointPlacements[head].translation[2]),
                         head_com_m=float(robot.model.inertias[head].lever[2]))


def run(params: ReportParams, inputs: Mapping[str, Any], ctx: StageContext) -> FileManifest:
    """Evaluate the criteria and write the report files into ``ctx.report_dir``."""
    human = inputs.get("import")
    basis = inputs.get("reduce")
    optimise_output = inputs["optimise"]
    field_output = inputs.get("fit_field")
    simulation_output = inputs.get("simulate")
    tracking_output = inputs.get("track")
    out = Path(ctx.report_dir)
    fig_dir = out / FIGURES_DIR
    fig_dir.mkdir(parents=True, exist_ok=True)
    created = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")

    criteria = evaluate(params, human, optimise_output, field_output, simulation_output, tracking_output)
    log_verdict("report", criteria, ctx.log)

    with ctx.progress("report figures", total=None) as bar:
        figure_list = all_figures(human, basis, optimise_output, simulation_output, fig_dir,
                                  params.torque_limit_nm)
        bar.advance(len(figure_list))
    seconds = getattr(ctx, "stage_seconds", {}) or {}
    figures = key_figures(human, basis, optimise_output, field_output, simulation_output, criteria,
                          optimise_seconds=seconds.get("optimise"))
    claims = single_robot_claims(optimise_output.optimised, params.claim_switch_tolerance_s)
    geometry = _geometry(optimise_output.optimised.robot)
    manifest = publish(
        out, ctx.experiment, created, criteria, figure_list, figures,
        lambda path: write_recording(path, human, optimise_output, simulation_output, geometry,
                                     params.max_rate_hz),
        lambda path: write_report(path, ctx.experiment, created, criteria, figure_list, figures, claims))
    ctx.log(f"report: wrote {len(manifest.files)} files into {out.name}/")
    return manifest


STAGE = Stage(name="report", version=2, params=ReportParams,
              inputs=("import", "reduce", "optimise", "fit_field", "simulate", "track"),
              output=FileManifest, run=run, sink=True)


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
        yardstick_min_cycles: cycles the PyBullet tracking yardstick should complete [cycles].
        min_perturbed_survivors: perturbed yardstick starts that should complete
            ``yardstick_min_cycles`` [runs].
        yardstick_gating: whether the yardstick's rows decide the run (false: informational; the
            project's controller is the clock-free field).
        field_min_cycles: cycles the clock-free field must complete in PyBullet [cycles] (gating).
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
    yardstick_min_cycles: Annotated[int, Field(ge=1)] = 10
    min_perturbed_survivors: Count = 4
    yardstick_gating: bool = False
    field_min_cycles: Annotated[int, Field(ge=1)] = 10
    sliding_height_max_m: PositiveFinite = 1e-6
    max_rate_hz: PositiveFinite = 200.0


def run_recorded(params: RecordedReportParams, inputs: Mapping[str, Any], ctx: StageContext) -> FileManifest:
    """The ``biped`` chain's report: a recorded walk on any legged robot (its criteria, figures,
    recording and report are ``pipeline.report.recorded_walk_*``)."""
    cycle = inputs["import_markers"]
    schedule = inputs["gait_schedule"]
    optimise_output = inputs["optimise"]
    tracking_output = inputs.get("track")
    validation = inputs.get("validate_field")
    out = Path(ctx.report_dir)
    fig_dir = out / FIGURES_DIR
    fig_dir.mkdir(parents=True, exist_ok=True)
    created = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")

    criteria = evaluate_recorded_walk(params, cycle, schedule, optimise_output, tracking_output,
                                      validation)
    log_verdict("report", criteria, ctx.log)
    with ctx.progress("report figures", total=None) as bar:
        figure_list = recorded_walk_figures(cycle, schedule, optimise_output, tracking_output, fig_dir,
                                            validation=validation, min_cycles=params.field_min_cycles)
        bar.advance(len(figure_list))
    seconds = getattr(ctx, "stage_seconds", {}) or {}
    figures = recorded_walk_key_figures(cycle, inputs.get("reduce"), schedule, optimise_output,
                                        tracking_output, criteria, optimise_seconds=seconds.get("optimise"),
                                        validation=validation)
    manifest = publish(
        out, ctx.experiment, created, criteria, figure_list, figures,
        lambda path: write_recorded_walk_recording(
            path, cycle, optimise_output, tracking_output, params.max_rate_hz,
            field_run=validation.runs["field"][0].run if validation is not None else None),
        lambda path: write_recorded_walk_report(path, ctx.experiment, created, criteria, figure_list,
                                                figures))
    ctx.log(f"report: wrote {len(manifest.files)} files into {out.name}/")
    return manifest


RECORDED_STAGE = Stage(name="report", version=2, params=RecordedReportParams,
                       inputs=("import_markers", "reduce", "gait_schedule", "optimise", "validate_field",
                               "track"),
                       output=FileManifest, run=run_recorded, sink=True)
