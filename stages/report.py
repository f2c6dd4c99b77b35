"""The report stage (sink): validation criteria, figures, Rerun recording and Markdown report.

Writes into ``ctx.report_dir``: ``report.md``, ``figures/*.png``, ``validation.json``,
``validation.xml`` and ``run.rrd``, and returns their sha256 digests as a ``FileManifest``.
A failed criterion does not fail the stage: the report records it.
"""
from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field, fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

from pipeline.engine.stage import FileManifest, Stage, StageContext
from pipeline.errors import ParamError
from pipeline.report.criteria import all_gating_passed, evaluate
from pipeline.report.figures import all_figures
from pipeline.report.markdown import FIGURES_DIR, write_report
from pipeline.report.recording import RobotGeometry, write_recording
from pipeline.report.validation_files import key_figures, write_validation_json, write_validation_xml

REPORT_FILES = ("report.md", "validation.json", "validation.xml", "run.rrd")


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
        robot_geometry: robot lengths used to draw the robot in ``run.rrd`` — for drawing only,
            the dynamics come from the robot model (a table ``[report.robot_geometry]`` with
            ``foot_spacing_m``, ``leg_length_m``, ``head_com_m`` is accepted).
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
    robot_geometry: RobotGeometry = field(default_factory=RobotGeometry)

    def __post_init__(self) -> None:
        def bad(key: str, why: str) -> ParamError:
            return ParamError(f"[report] {key} = {getattr(self, key)!r}: {why}")

        geometry = self.robot_geometry
        if isinstance(geometry, Mapping):
            valid = {f.name for f in fields(RobotGeometry)}
            unknown = set(geometry) - valid
            if unknown:
                raise ParamError(f"[report.robot_geometry] unknown key(s) {', '.join(sorted(unknown))}; "
                                 f"valid choices: {', '.join(sorted(valid))}")
            object.__setattr__(self, "robot_geometry", RobotGeometry(**{k: float(v) for k, v in geometry.items()}))
        elif not isinstance(geometry, RobotGeometry):
            raise bad("robot_geometry", "must be a table of foot_spacing_m, leg_length_m, head_com_m")
        for f in fields(RobotGeometry):
            v = getattr(self.robot_geometry, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParamError(f"[report.robot_geometry] {f.name} = {v!r}: must be a positive length [m]")

        for key in ("eom_residual_max", "torque_limit_nm", "switch_time_tolerance_s",
                    "periodicity_tolerance", "stance_drift_tolerance_m", "orbit_rms_max_fraction",
                    "period_tolerance_fraction", "max_rate_hz"):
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


def _geometry(params: ReportParams, inputs: Mapping[str, Any]) -> RobotGeometry:
    """The drawing geometry: from an input carrying ``foot_spacing_m``, ``leg_length_m`` and
    ``head_com_m`` (itself or its ``params``, under "robot" or "robot_geometry"), else the params'."""
    names = [f.name for f in fields(RobotGeometry)]
    for key in ("robot", "robot_geometry"):
        source = inputs.get(key) if hasattr(inputs, "get") else None
        for candidate in (source, getattr(source, "params", None)):
            if candidate is not None and all(hasattr(candidate, n) for n in names):
                return RobotGeometry(**{n: float(getattr(candidate, n)) for n in names})
    return params.robot_geometry


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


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
    gating = [c for c in criteria if c.gating]
    ctx.log(f"report: {sum(c.passed for c in gating)}/{len(gating)} gating criteria met"
            f" ({'PASS' if all_gating_passed(criteria) else 'FAIL'})")
    for c in gating:
        if not c.passed:
            ctx.log(f"report: failed {c.id} = {c.value!r} (required {c.comparison} {c.threshold!r})")

    with ctx.progress("report figures", total=None) as bar:
        figure_list = all_figures(human, basis, optimise_output, simulation_output, fig_dir,
                                  params.torque_limit_nm)
        bar.advance(len(figure_list))
    # figures/ belongs to this stage: drop PNGs an earlier run wrote that this run did not.
    produced = {name for name, _ in figure_list}
    for stale in fig_dir.glob("*.png"):
        if stale.name not in produced:
            stale.unlink()

    figures = key_figures(human, basis, optimise_output, field_output, simulation_output, criteria)
    write_validation_json(out / "validation.json", ctx.experiment, criteria, figures, created)
    write_validation_xml(out / "validation.xml", ctx.experiment, criteria)

    tmp_rrd = out / ".run.rrd.tmp"
    write_recording(tmp_rrd, human, optimise_output, simulation_output, _geometry(params, inputs),
                    params.max_rate_hz)
    os.replace(tmp_rrd, out / "run.rrd")

    write_report(out / "report.md", ctx.experiment, created, criteria, figure_list, figures)

    names = list(REPORT_FILES) + [f"{FIGURES_DIR}/{name}" for name, _ in figure_list]
    manifest = {name: _sha256(out / name) for name in names}
    ctx.log(f"report: wrote {len(manifest)} files into {out.name}/")
    return FileManifest(files=manifest)


STAGE = Stage(name="report", version=1, params=ReportParams,
              inputs=("import", "reduce", "optimise", "fit_field", "simulate"),
              output=FileManifest, run=run, sink=True)
