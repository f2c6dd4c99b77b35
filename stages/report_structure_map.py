"""Stage ``report_structure_map`` (sink): criteria, figures (thesis figs. 3.8, 3.9), the Rerun
recording and the Markdown report of a nonlinear-map experiment. Writes ``report.md``,
``figures/*.png``, ``validation.json``, ``validation.xml`` and ``run.rrd`` into the report directory."""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

from pipeline.engine.stage import FileManifest, Stage, StageContext
from pipeline.params import Count, PositiveFinite, stage_params
from pipeline.report.markdown import FIGURES_DIR
from pipeline.report.structure_map_criteria import evaluate_structure_map
from pipeline.report.structure_map_figures import structure_map_figures
from pipeline.report.structure_map_markdown import structure_map_key_figures, write_structure_map_report
from pipeline.report.structure_map_recording import write_structure_map_recording
from pipeline.report.publish import log_verdict, publish


@stage_params("report_structure_map")
class ReportStructureMapParams:
    """``[report_structure_map]`` thresholds.

    Attributes:
        residual_max: max scaled RMS residual of eqs. 3.30–3.31, on the representative points and on
            the held-out ones (a fraction of the reference's ẋ amplitude; 0.01 is 1 %).
        min_residual_reduction: informational: the solved map's residual should be at least this
            many times below the identity map's.
        round_trip_max: max |T⁻¹(T(x)) − x| / amplitude at the held-out points.
        min_cycles: cycles a PyBullet run must complete.
        orbit_rms_max_fraction: max steady RMS distance to the orbit / amplitude.
        min_perturbed_survivors: perturbed starts on which the target must complete the cycles.
        claim_period_tolerance: "nearly the same period" of thesis 3.3.2, as |P_target / P_source − 1|.
        max_rate_hz: sample rate cap of ``run.rrd`` [Hz].
    """

    residual_max: PositiveFinite = 0.01
    min_residual_reduction: PositiveFinite = 10.0
    round_trip_max: PositiveFinite = 0.02
    min_cycles: Count = 30
    orbit_rms_max_fraction: PositiveFinite = 0.15
    min_perturbed_survivors: Count = 3
    claim_period_tolerance: PositiveFinite = 0.03
    max_rate_hz: PositiveFinite = 100.0


def run(params: ReportStructureMapParams, inputs: Mapping[str, Any], ctx: StageContext) -> FileManifest:
    out_map, sim = inputs["map_structure"], inputs["simulate_structure_map"]
    x_ref = inputs["fit_field"].optimised.reference_x
    out = Path(ctx.report_dir)
    created = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    criteria = evaluate_structure_map(params, out_map, sim)
    log_verdict("report_structure_map", criteria, ctx.log)
    figure_list = structure_map_figures(x_ref, out_map, sim, out / FIGURES_DIR)
    figures = structure_map_key_figures(out_map, sim)
    manifest = publish(
        out, ctx.experiment, created, criteria, figure_list, figures,
        lambda path: write_structure_map_recording(path, x_ref, sim, params.max_rate_hz),
        lambda path: write_structure_map_report(path, ctx.experiment, created, criteria, figure_list,
                                                figures, params.claim_period_tolerance))
    ctx.log(f"report_structure_map: wrote {len(manifest.files)} files into {out.name}/")
    return manifest


STAGE = Stage(name="report_structure_map", version=3, params=ReportStructureMapParams,
              inputs=("fit_field", "map_structure", "simulate_structure_map"), output=FileManifest,
              run=run, sink=True)
