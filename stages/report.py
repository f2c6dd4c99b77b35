"""The report stages (sinks): validation criteria, figures, Rerun recording and Markdown report.

Every chain ends with one, made by ``report_stage`` from that chain's ``ReportPart``
(``pipeline.report.part``), which names the params, the inputs and the functions that make the
report's pieces; the stage's run (``ReportRun``) is the same for all:

- ``RECORDED_STAGE``: ``report`` of a recorded walk on any legged robot (``biped`` chain: the
  optimised motion against its robot's description and its gait schedule, the field's PyBullet
  runs, the tracking yardstick; ``pipeline.report.recorded_walk_part``);
- ``CLIP_CORE_STAGE``: the same report of a core motion retargeted from a clip (``tapdance``
  chain; ``recorded_walk_part.CLIP_PART``);
- ``LINEAR_MAP_STAGE``: ``report_linear_map`` (``linear-map`` chain, thesis 3.2;
  ``pipeline.report.linear_map_part``);
- ``STRUCTURE_MAP_STAGE``: ``report_structure_map`` (``tapdance-map`` chain, thesis 3.3;
  ``pipeline.report.structure_map_part``).

``RECORDED_STAGE`` and ``CLIP_CORE_STAGE`` share the name, the ``[report]`` table and its params
(``recorded_walk_part.RecordedReportParams``).
Each writes into ``ctx.report_dir``: ``report.md``, ``figures/*.png``, ``validation.json``,
``validation.xml`` and ``run.rrd``, and returns their sha256 digests as a ``FileManifest``.
A failed criterion does not fail the stage: the report records it.
"""
from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

from pipeline.engine.stage import FileManifest, Stage, StageContext
from pipeline.report import linear_map_part, recorded_walk_part, structure_map_part
from pipeline.report.markdown import FIGURES_DIR
from pipeline.report.part import ReportPart
from pipeline.report.publish import log_verdict, publish


@dataclass(frozen=True)
class ReportRun:
    """The run function of the report stage ``name`` made from ``part``:
    ``run(params, inputs, ctx) -> FileManifest``."""

    name: str
    part: ReportPart

    def __call__(self, params: Any, inputs: Mapping[str, Any], ctx: StageContext) -> FileManifest:
        """Evaluate the criteria, log the verdict, make the figures and key figures and write the
        report files into ``ctx.report_dir``."""
        part = self.part
        out = Path(ctx.report_dir)
        fig_dir = out / FIGURES_DIR
        fig_dir.mkdir(parents=True, exist_ok=True)
        created = datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")

        criteria = part.criteria(params, inputs)
        log_verdict(self.name, criteria, ctx.log)
        with ctx.progress(f"{self.name} figures", total=None) as bar:
            figure_list = part.figures(params, inputs, fig_dir)
            bar.advance(len(figure_list))
        seconds = getattr(ctx, "stage_seconds", {}) or {}
        figures = part.key_figures(params, inputs, criteria, seconds)
        manifest = publish(
            out, ctx.experiment, created, criteria, figure_list, figures,
            lambda path: part.recording(params, inputs, path),
            lambda path: part.markdown(params, inputs, path, ctx.experiment, created, criteria, figure_list,
                                       figures))
        ctx.log(f"{self.name}: wrote {len(manifest.files)} files into {out.name}/")
        return manifest


def report_stage(part: ReportPart, *, name: str, version: int) -> Stage:
    """The sink stage ``name`` that reports with ``part``: its params and inputs are the part's.
    ``name`` must be the table of the part's params (``@stage_params(name)``)."""
    table = getattr(part.params, "params_table", name)
    if table != name:
        raise ValueError(f"report stage {name!r}: its params {part.params.__qualname__} read table [{table}]")
    return Stage(name=name, version=version, params=part.params, inputs=part.inputs, output=FileManifest,
                 run=ReportRun(name, part), sink=True)


def part_of(stage: Stage) -> ReportPart | None:
    """The part a report stage was made from (``report_stage``), or None for any other stage."""
    return stage.run.part if isinstance(stage.run, ReportRun) else None


RECORDED_STAGE = report_stage(recorded_walk_part.PART, name="report", version=2)
CLIP_CORE_STAGE = report_stage(recorded_walk_part.CLIP_PART, name="report", version=2)
LINEAR_MAP_STAGE = report_stage(linear_map_part.PART, name="report_linear_map", version=1)
STRUCTURE_MAP_STAGE = report_stage(structure_map_part.PART, name="report_structure_map", version=3)
