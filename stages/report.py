"""The report stage (sink): validation criteria, figures, Rerun recording and Markdown report.

Writes into ``ctx.report_dir``: ``report.md``, ``figures/*.png``, ``validation.json``,
``validation.xml`` and ``run.rrd``, and returns their sha256 digests as a ``FileManifest``.
A failed criterion does not fail the stage: the report records it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

from pipeline.engine.stage import FileManifest, Stage, StageContext
from pipeline.errors import ParamError
from pipeline.report.criteria import evaluate
from pipeline.report.figures import all_figures
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.report.claims import single_robot_claims
from pipeline.report.markdown import FIGURES_DIR, write_report
from pipeline.report.recording import RobotGeometry, write_recording
from pipeline.report.publish import log_verdict, publish
from pipeline.report.validation_files import key_figures

@dataclass(frozen=True)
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

    eom_residual_max: float = 1e-6
    torque_limit_nm: float = 1.5
    torque_slack_nm: float = 1e-9
    switch_time_tolerance_s: float = 1e-9
    periodicity_tolerance: float = 1e-6
    stance_drift_tolerance_m: float = 1e-9
    swing_clearance_min_m: float = -1e-9
    joint_limit_tolerance_rad: float = 0.0
    min_cycles: int = 30
    min_perturbed_survivors: int = 4
    orbit_rms_max_fraction: float = 0.15
    period_tolerance_fraction: float = 0.05
    max_rate_hz: float = 200.0
    claim_switch_tolerance_s: float = 1e-3
    min_survival_fraction: float = 0.95
    min_push_ns: float = 0.2
    robustness_gating: bool = True
    max_tracking_rms_deg: tuple[float, float] = (3.0, 8.0)
    min_stance_agreement: float = 0.7

    def __post_init__(self) -> None:
        def bad(key: str, why: str) -> ParamError:
            return ParamError(f"[report] {key} = {getattr(self, key)!r}: {why}")

        for key in ("eom_residual_max", "torque_limit_nm", "switch_time_tolerance_s",
                    "periodicity_tolerance", "stance_drift_tolerance_m", "orbit_rms_max_fraction",
                    "period_tolerance_fraction", "max_rate_hz", "claim_switch_tolerance_s",
                    "min_survival_fraction", "min_push_ns"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise bad(key, "must be a positive finite number")
        for key in ("torque_slack_nm", "joint_limit_tolerance_rad"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise bad(key, "must be a finite number ≥ 0")
        if self.torque_slack_nm > 1e-9:
            raise bad("torque_slack_nm", "the slack over the torque limit is at most 1e-9 N·m")
        v = self.swing_clearance_min_m
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise bad("swing_clearance_min_m", "must be a finite number")
        if self.period_tolerance_fraction >= 1:
            raise bad("period_tolerance_fraction", "must be below 1 (a fraction of the period)")
        for key in ("min_cycles", "min_perturbed_survivors"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise bad(key, "must be an integer ≥ 0")
        if self.min_cycles < 1:
            raise bad("min_cycles", "must be at least 1")
        if not isinstance(self.robustness_gating, bool):
            raise bad("robustness_gating", "must be true or false")
        if len(self.max_tracking_rms_deg) != 2 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
                for v in self.max_tracking_rms_deg):
            raise bad("max_tracking_rms_deg", "must be two positive numbers [deg] (θ1, θ2)")
        a = self.min_stance_agreement
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not 0.0 <= a <= 1.0:
            raise bad("min_stance_agreement", "must be a fraction in [0, 1]")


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
    out = Path(ctx.report_dir)
    fig_dir = out / FIGURES_DIR
    fig_dir.mkdir(parents=True, exist_ok=True)
    created = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")

    criteria = evaluate(params, human, optimise_output, field_output, simulation_output)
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
              inputs=("import", "reduce", "optimise", "fit_field", "simulate"),
              output=FileManifest, run=run, sink=True)
