"""A linear-map experiment's report (thesis 3.2; the ``linear-map`` chain's ``report_linear_map``
stage): its ``[report_linear_map]`` params and its ``ReportPart``, wiring ``linear_map_criteria``,
``_figures`` (thesis figs. 3.3, 3.4 / 3.6), ``_markdown`` (key figures and ``report.md``) and
``_recording``.

It reads ``linear_models``, ``regulated_motion``, ``fit_smooth_field``, ``map_linear`` and
``simulate_linear_map``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

from pipeline.params import Count, PositiveFinite, stage_params
from pipeline.report.criteria import Criterion
from pipeline.report.linear_map_criteria import evaluate_linear_map
from pipeline.report.linear_map_figures import linear_map_figures
from pipeline.report.linear_map_markdown import linear_map_key_figures, write_linear_map_report
from pipeline.report.linear_map_recording import write_linear_map_recording
from pipeline.report.part import FigureList, Inputs, ReportPart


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


def _criteria(params: ReportLinearMapParams, inputs: Inputs) -> list[Criterion]:
    return evaluate_linear_map(params, inputs["map_linear"], inputs["simulate_linear_map"])


def _figures(params: ReportLinearMapParams, inputs: Inputs, fig_dir: Path) -> FigureList:
    return linear_map_figures(inputs["linear_models"], inputs["regulated_motion"], inputs["map_linear"],
                              inputs["simulate_linear_map"], fig_dir)


def _key_figures(params: ReportLinearMapParams, inputs: Inputs, criteria: Sequence[Criterion],
                 stage_seconds: Mapping[str, float | None]) -> dict:
    return linear_map_key_figures(inputs["linear_models"], inputs["regulated_motion"],
                                  inputs["fit_smooth_field"].field, inputs["map_linear"],
                                  inputs["simulate_linear_map"])


def _recording(params: ReportLinearMapParams, inputs: Inputs, path: Path) -> object:
    return write_linear_map_recording(path, inputs["linear_models"], inputs["regulated_motion"],
                                      inputs["map_linear"], inputs["simulate_linear_map"], params.max_rate_hz)


def _markdown(params: ReportLinearMapParams, inputs: Inputs, path: Path, experiment: str, created: str,
              criteria: Sequence[Criterion], figure_list: Sequence[tuple[str, str]], figures: dict) -> object:
    return write_linear_map_report(path, experiment, created, criteria, figure_list, figures,
                                   inputs["linear_models"], params.orbit_rms_max_fraction)


PART = ReportPart(params=ReportLinearMapParams,
                  inputs=("linear_models", "regulated_motion", "fit_smooth_field", "map_linear",
                          "simulate_linear_map"),
                  criteria=_criteria, figures=_figures, key_figures=_key_figures, recording=_recording,
                  markdown=_markdown)
