"""Validation criteria of a linear-map experiment (thesis 3.2): the map's equations, the map on
the linear models, and the PyBullet runs of the source, the mapped target and the control case.

Groups: ``"linear map"`` and ``"pybullet"`` gate the run; ``"control"`` (the source's controller
used unchanged on the target) is informational: the thesis' point is that it is *not* the
converted motion, so it has no threshold to meet, only figures to show.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from pipeline.linear.map_runs import LinearMapSimulation, MappedRun
from pipeline.mapping.linear_map import LinearMap
from pipeline.report.criteria import Criterion, criterion

GROUP_MAP = "linear map"
GROUP_PYBULLET = "pybullet"
GROUP_CONTROL = "control"


def runs_of(sim: LinearMapSimulation, controller: str) -> list[MappedRun]:
    return [r for r in sim.runs if r.controller == controller]


def _reference(runs: Sequence[MappedRun]) -> MappedRun | None:
    return next((r for r in runs if r.label == "reference"), None)


def _run_criteria(params: Any, runs: Sequence[MappedRun], who: str, period_s: float) -> list[Criterion]:
    ref = _reference(runs)
    nan = float("nan")
    out = []
    if ref is not None:
        f = ref.figures
        out += [
            criterion(f"{who}.reference.bounded", f"{ref.body} ({ref.controller} controller) stays "
                      "bounded from the reference start", not ref.rollout.diverged, True, ">=", "",
                      GROUP_PYBULLET),
            criterion(f"{who}.reference.cycles", f"complete cycles of {ref.body} from the reference start",
                      f.cycles, params.min_cycles, ">=", "cycles", GROUP_PYBULLET),
            criterion(f"{who}.reference.period_error", "|period / source period − 1| over the steady cycles",
                      abs(f.period_s / period_s - 1.0) if np.isfinite(f.period_s) else nan,
                      params.period_tolerance_fraction, "<=", "", GROUP_PYBULLET),
            criterion(f"{who}.reference.orbit_rms", "steady RMS distance to its reference orbit "
                      "(X_r, or T·X_r for the target) / amplitude", f.orbit_rms_fraction,
                      params.orbit_rms_max_fraction, "<=", "", GROUP_PYBULLET),
        ]
    perturbed = [r for r in runs if r.label != "reference"]
    if perturbed:
        converged = sum((not r.rollout.diverged) and r.figures.cycles >= params.min_cycles
                        and r.figures.final_distance <= params.converged_distance for r in perturbed)
        out.append(criterion(f"{who}.perturbed.converged", f"perturbed starts of {perturbed[0].body} that "
                             f"stay bounded for the cycles and end within the converged distance of the orbit "
                             f"(of {len(perturbed)})", converged, min(params.min_perturbed_converged, len(perturbed)),
                             ">=", "runs", GROUP_PYBULLET))
    return out


def evaluate_linear_map(params: Any, m: LinearMap, sim: LinearMapSimulation) -> list[Criterion]:
    """Every criterion of the report, in report order."""
    out = [
        criterion("map.similarity_residual", "max |T Ã − α T| (eq. 3.9)", m.similarity_residual,
                  params.map_residual_max, "<=", "1/s", GROUP_MAP),
        criterion("map.input_residual", "max |T B − β| (eq. 3.10)", m.input_residual,
                  params.map_residual_max, "<=", "", GROUP_MAP),
        criterion("map.characteristic_polynomial_error", "scaled coefficient error between "
                  "det(sI − Ã) and det(sI − α) after pole placement (eq. 3.7)",
                  m.characteristic_polynomial_error, params.map_residual_max, "<=", "", GROUP_MAP),
        criterion("map.linear_models_relative_error", "max |ξ_k − T x_k| / max |T X_r|: the target's "
                  "linear model under the mapped controller against the image of the source's, "
                  f"{sim.model_check['cycles']} periods", sim.model_check["max_relative_error"],
                  params.map_residual_max, "<=", "", GROUP_MAP),
    ]
    period = sim.reference_period_s
    out += _run_criteria(params, runs_of(sim, "own"), "source", period)
    out += _run_criteria(params, runs_of(sim, "mapped"), "target", period)
    control = _reference(runs_of(sim, "unchanged"))
    if control is not None:
        f = control.figures
        out += [
            criterion("control.bounded", f"{control.body} under the source's controller unchanged stays bounded",
                      not control.rollout.diverged, True, ">=", "", GROUP_CONTROL, gating=False),
            criterion("control.period_error", "|period / source period − 1| under the unchanged controller",
                      abs(f.period_s / period - 1.0) if np.isfinite(f.period_s) else float("nan"),
                      params.period_tolerance_fraction, "<=", "", GROUP_CONTROL, gating=False),
            criterion("control.orbit_rms", "steady RMS distance to T·X_r / amplitude under the "
                      "unchanged controller", f.orbit_rms_fraction, params.orbit_rms_max_fraction, "<=", "",
                      GROUP_CONTROL, gating=False),
        ]
    return out
