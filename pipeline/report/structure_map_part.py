"""A nonlinear-map experiment's report (thesis 3.3; the ``tapdance-map`` chain's
``report_structure_map`` stage): its ``[report_structure_map]`` params and its ``ReportPart``,
wiring ``structure_map_criteria``, ``_figures`` (thesis figs. 3.8, 3.9), ``_markdown`` (key
figures and ``report.md``) and ``_recording``.

It reads ``fit_field`` (the source's optimised reference x), ``map_structure`` and
``simulate_structure_map``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from pipeline.params import Count, PositiveFinite, stage_params
from pipeline.report.criteria import Criterion
from pipeline.report.part import FigureList, Inputs, ReportPart
from pipeline.report.structure_map_criteria import evaluate_structure_map
from pipeline.report.structure_map_figures import structure_map_figures
from pipeline.report.structure_map_markdown import structure_map_key_figures, write_structure_map_report
from pipeline.report.structure_map_recording import write_structure_map_recording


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


def _reference_x(inputs: Inputs) -> np.ndarray:
    return inputs["fit_field"].optimised.reference_x


def _criteria(params: ReportStructureMapParams, inputs: Inputs) -> list[Criterion]:
    return evaluate_structure_map(params, inputs["map_structure"], inputs["simulate_structure_map"])


def _figures(params: ReportStructureMapParams, inputs: Inputs, fig_dir: Path) -> FigureList:
    return structure_map_figures(_reference_x(inputs), inputs["map_structure"], inputs["simulate_structure_map"],
                                 fig_dir)


def _key_figures(params: ReportStructureMapParams, inputs: Inputs, criteria: Sequence[Criterion],
                 stage_seconds: Mapping[str, float | None]) -> dict:
    return structure_map_key_figures(inputs["map_structure"], inputs["simulate_structure_map"])


def _recording(params: ReportStructureMapParams, inputs: Inputs, path: Path) -> object:
    return write_structure_map_recording(path, _reference_x(inputs), inputs["simulate_structure_map"],
                                         params.max_rate_hz)


def _markdown(params: ReportStructureMapParams, inputs: Inputs, path: Path, experiment: str, created: str,
              criteria: Sequence[Criterion], figure_list: Sequence[tuple[str, str]], figures: dict) -> object:
    return write_structure_map_report(path, experiment, created, criteria, figure_list, figures,
                                      params.claim_period_tolerance)


PART = ReportPart(params=ReportStructureMapParams,
                  inputs=("fit_field", "map_structure", "simulate_structure_map"),
                  criteria=_criteria, figures=_figures, key_figures=_key_figures, recording=_recording,
                  markdown=_markdown)
