"""Validation criteria of a nonlinear-map experiment (thesis 3.3): the map's equations on and off
the representative points, its inverse, and the PyBullet runs.

Groups: ``"structure map"`` and ``"pybullet"`` gate the run; ``"thesis claim"`` (informational)
holds the step-period comparison of thesis 3.3.2 — the mapped controller gives the target nearly
the source's period, the source's controller unchanged does not — judged from the numbers.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from pipeline.mapping.structure_map_output import StructureMapOutput
from pipeline.mapping.structure_runs import StructureMapSimulation
from pipeline.report.criteria import Criterion, criterion
from pipeline.sim.rollout import Rollout

GROUP_MAP = "structure map"
GROUP_PYBULLET = "pybullet"
GROUP_CLAIM = "thesis claim"


def _reference(runs: Sequence[Rollout]) -> Rollout | None:
    return next((r for r in runs if r.label == "reference"), None)


def period_error(run: Rollout | None, period_s: float) -> float:
    """|run period / period − 1| (NaN when the run has no period)."""
    if run is None or not np.isfinite(run.period_s) or not np.isfinite(period_s):
        return float("nan")
    return abs(run.period_s / period_s - 1.0)


def evaluate_structure_map(params: Any, out: StructureMapOutput, sim: StructureMapSimulation) -> list[Criterion]:
    m = out.map
    crit = [
        criterion("map.solved_exactly", "eqs. 3.30–3.31 solved to the tolerance at the representative "
                  "points (with more equations than coefficients there is in general no exact solution)",
                  bool(m.solved), True, ">=", "", GROUP_MAP, gating=False),
        criterion("map.residual_rms", f"scaled RMS residual of eqs. 3.30–3.31 at the {len(m.points)} "
                  "representative points (fraction of the reference's ẋ amplitude)",
                  float(m.history[-1]), params.residual_max, "<=", "", GROUP_MAP),
        criterion("map.held_out_drift_rms", f"scaled RMS residual of eq. 3.30 at {len(m.held_out)} held-out "
                  "points near the orbit", m.held_out_drift_rms, params.residual_max, "<=", "", GROUP_MAP),
        criterion("map.held_out_input_rms", "scaled RMS residual of eq. 3.31 at the held-out points",
                  m.held_out_input_rms, params.residual_max, "<=", "", GROUP_MAP),
        criterion("map.residual_reduction", "scaled RMS residual at the points for T = identity (how far "
                  "the two bodies' dynamics are apart to start with) / the same for the solved map",
                  float(m.history[0]) / max(float(m.history[-1]), 1e-300), params.min_residual_reduction,
                  ">=", "", GROUP_MAP, gating=False),
        criterion("map.inverse_round_trip_max", "max |T⁻¹(T(x)) − x| / amplitude at the held-out points",
                  m.round_trip_max, params.round_trip_max, "<=", "", GROUP_MAP),
    ]
    own, mapped, unchanged = _reference(sim.own), _reference(sim.mapped), _reference(sim.unchanged)
    for who, run, body in (("source", own, sim.source), ("target", mapped, sim.target)):
        if run is None:
            continue
        crit += [
            criterion(f"{who}.reference.cycles", f"complete cycles of {body} ({run.controller} controller) "
                      "from the reference start", run.cycles,
                      params.min_cycles, ">=", "cycles", GROUP_PYBULLET),
            criterion(f"{who}.reference.no_fall", f"{body} ({run.controller} controller) does not fall",
                      not run.fell, True, ">=", "", GROUP_PYBULLET),
            criterion(f"{who}.reference.orbit_rms", "steady RMS distance to its orbit (X_r, or T(X_r) for "
                      "the target) / amplitude", run.orbit_rms_fraction, params.orbit_rms_max_fraction,
                      "<=", "", GROUP_PYBULLET),
        ]
    perturbed = [r for r in sim.mapped if r.label != "reference"]
    if perturbed:
        ok = sum((not r.fell) and r.cycles >= params.min_cycles for r in perturbed)
        crit.append(criterion("target.perturbed.survivors", f"perturbed starts (images T(x0)) on which "
                              f"{sim.target} completes the cycles (of {len(perturbed)})", ok,
                              min(params.min_perturbed_survivors, len(perturbed)), ">=", "runs", GROUP_PYBULLET))
    small_period = own.period_s if own is not None else float("nan")
    e_mapped, e_unchanged = period_error(mapped, small_period), period_error(unchanged, small_period)
    crit += [
        criterion("claim.mapped_period_error", f"|period of {sim.target} under the mapped controller / "
                  f"period of {sim.source} under its own − 1| (thesis: nearly equal)", e_mapped,
                  params.claim_period_tolerance, "<=", "", GROUP_CLAIM, gating=False),
        criterion("claim.unchanged_period_error", f"|period of {sim.target} under {sim.source}'s controller "
                  f"unchanged / period of {sim.source} − 1| (thesis: it differs)", e_unchanged,
                  params.claim_period_tolerance, ">=", "", GROUP_CLAIM, gating=False),
        criterion("claim.unchanged_runs", f"{sim.target} under {sim.source}'s controller unchanged completes "
                  "the cycles (the thesis found it stable)", (unchanged is not None and not unchanged.fell),
                  True, ">=", "", GROUP_CLAIM, gating=False),
    ]
    return crit
