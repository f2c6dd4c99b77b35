"""The tap dance's report (the ``tapdance`` chain's ``report`` stage): its ``[report]`` params
and its ``ReportPart``, wiring ``criteria``, ``figures``, ``validation_files.key_figures``,
``recording`` and ``markdown`` (with the thesis' claims of ``claims``).

It reads ``import``, ``reduce``, ``optimise``, ``fit_field``, ``simulate`` and ``track``; only
``optimise`` and ``simulate`` must be there (the others are drawn or judged when present).
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Mapping, Sequence

from pydantic import Field

from pipeline.params import Count, Fraction, PositiveFinite, stage_params
from pipeline.report.claims import single_robot_claims
from pipeline.report.criteria import Criterion, evaluate
from pipeline.report.figures import all_figures
from pipeline.report.markdown import write_report
from pipeline.report.part import FigureList, Inputs, ReportPart
from pipeline.report.recording import RobotGeometry, write_recording
from pipeline.report.validation_files import key_figures
from pipeline.robots.model import LEFT, RIGHT, load_robot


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


def _criteria(params: ReportParams, inputs: Inputs) -> list[Criterion]:
    return evaluate(params, inputs.get("import"), inputs["optimise"], inputs.get("fit_field"),
                    inputs.get("simulate"), inputs.get("track"))


def _figures(params: ReportParams, inputs: Inputs, fig_dir: Path) -> FigureList:
    return all_figures(inputs.get("import"), inputs.get("reduce"), inputs["optimise"], inputs.get("simulate"),
                       fig_dir, params.torque_limit_nm)


def _key_figures(params: ReportParams, inputs: Inputs, criteria: Sequence[Criterion],
                 stage_seconds: Mapping[str, float | None]) -> dict:
    return key_figures(inputs.get("import"), inputs.get("reduce"), inputs["optimise"],
                       inputs.get("fit_field"), inputs.get("simulate"), criteria,
                       optimise_seconds=stage_seconds.get("optimise"))


def _recording(params: ReportParams, inputs: Inputs, path: Path) -> object:
    optimise_output = inputs["optimise"]
    return write_recording(path, inputs.get("import"), optimise_output, inputs.get("simulate"),
                           _geometry(optimise_output.optimised.robot), params.max_rate_hz)


def _markdown(params: ReportParams, inputs: Inputs, path: Path, experiment: str, created: str,
              criteria: Sequence[Criterion], figure_list: Sequence[tuple[str, str]], figures: dict) -> object:
    claims = single_robot_claims(inputs["optimise"].optimised, params.claim_switch_tolerance_s)
    return write_report(path, experiment, created, criteria, figure_list, figures, claims)


PART = ReportPart(params=ReportParams, inputs=("import", "reduce", "optimise", "fit_field", "simulate", "track"),
                  criteria=_criteria, figures=_figures, key_figures=_key_figures, recording=_recording,
                  markdown=_markdown)
