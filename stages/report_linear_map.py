"""Stage ``report_linear_map`` (sink): criteria, figures (thesis figs. 3.3, 3.4 / 3.6), the Rerun
recording and the Markdown report of a linear-map experiment.

Writes into ``ctx.report_dir``: ``report.md``, ``figures/*.png``, ``validation.json``,
``validation.xml`` and ``run.rrd``. A failed criterion does not fail the stage: the report says so.
"""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

from pipeline.engine.stage import FileManifest, Stage, StageContext
from pipeline.params import Count, PositiveFinite, stage_params
from pipeline.report.linear_map_criteria import evaluate_linear_map
from pipeline.report.linear_map_figures import linear_map_figures
from pipeline.report.linear_map_markdown import linear_map_key_figures, write_linear_map_report
from pipeline.report.linear_map_recording import write_linear_map_recording
from pipeline.report.markdown import FIGURES_DIR
from pipeline.report.publish import log_verdict, publish


@stage_params("report_linear_map")
class ReportLinearMapParams:
    """``[report_linear_map]`` thresholds.

    Attributes:
        map_residual_max: max residual of eqs. 3.7, 3.9, 3.10 and of the linear-model check (the
            issue's 1e-9).
        min_cycles: cycles a PyBullet run must complete.
        period_tolerance_fraction: allowed |period / source period − 1|.
        orbit_rms_max_fraction: max steady RMS distance to the orbit / amplitude.
        converged_distance: a perturbed start has converged when its mean distance to the orbit
            over the last period is below this (amplitude-normalised).
        min_perturbed_converged: perturbed starts (of each body) that must converge.
        max_rate_hz: sample rate cap of ``run.rrd`` [Hz].
    """

    map_residual_max: PositiveFinite = 1e-9
    min_cycles: Count = 30
    period_tolerance_fraction: PositiveFinite = 0.02
    orbit_rms_max_fraction: PositiveFinite = 0.05
    converged_distance: PositiveFinite = 0.05
    min_perturbed_converged: Count = 4
    max_rate_hz: PositiveFinite = 100.0


def run(params: ReportLinearMapParams, inputs: Mapping[str, Any], ctx: StageContext) -> FileManifest:
    models, motion = inputs["linear_models"], inputs["regulated_motion"]
    field, m, sim = inputs["fit_smooth_field"].field, inputs["map_linear"], inputs["simulate_linear_map"]
    out = Path(ctx.report_dir)
    created = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    criteria = evaluate_linear_map(params, m, sim)
    log_verdict("report_linear_map", criteria, ctx.log)
    figure_list = linear_map_figures(models, motion, m, sim, out / FIGURES_DIR)
    figures = linear_map_key_figures(models, motion, field, m, sim)
    manifest = publish(
        out, ctx.experiment, created, criteria, figure_list, figures,
        lambda path: write_linear_map_recording(path, models, motion, m, sim, params.max_rate_hz),
        lambda path: write_linear_map_report(path, ctx.experiment, created, criteria, figure_list, figures,
                                             models, params.orbit_rms_max_fraction))
    ctx.log(f"report_linear_map: wrote {len(manifest.files)} files into {out.name}/")
    return manifest


STAGE = Stage(name="report_linear_map", version=1, params=ReportLinearMapParams,
              inputs=("linear_models", "regulated_motion", "fit_smooth_field", "map_linear",
                      "simulate_linear_map"),
              output=FileManifest, run=run, sink=True)
