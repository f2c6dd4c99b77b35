"""Stage ``simulate_structure_map``: PyBullet runs of the source robot under its own field, the
target under the mapped controller μ = h(T⁻¹(ξ)) (eq. 3.33) and, as the thesis' comparison, the
target under the source's field used unchanged (``pipeline.mapping.structure_runs``).

The unchanged controller starts twice: from the image T(x0) of the source's reference start (label
"reference": the same start as the mapped controller's, so only the controller differs) and from
the source's own start x0 (label "source-start").

T and T⁻¹ are the map stage's callables: one map for both stances, or one per stance
(``pipeline.mapping.stance_maps.StanceMaps``), which maps each state — the reference's knots, each
start, each state the target's controller sees — by the map of that state's stance."""
from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Mapping

import numpy as np
from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.mapping.structure_runs import StructureMapSimulation, mapped_field
from pipeline.params import stage_params
from pipeline.robots.registry import robot_names, urdf_path
from pipeline.sim.bullet import simulate_pybullet
from pipeline.sim.starts import CORNERS, initial_states
from stages.simulate import SimulateParams, bullet_settings


@stage_params("simulate_structure_map")
class SimulateStructureMapParams(SimulateParams):
    """``[simulate_structure_map]``: the ``[simulate]`` scenario (``stages.simulate.SimulateParams``:
    cycles, perturbations — here mapped through T for the target —, perturbation_fraction, seed,
    substeps, solver_iterations, tilt_limit_rad, log_rate_hz), with 3 perturbed starts by default."""

    perturbations: Annotated[int, Field(ge=0, le=CORNERS)] = 3


def run(params: SimulateStructureMapParams, inputs: Mapping[str, Any], ctx: StageContext) -> StructureMapSimulation:
    traj = inputs["optimise"].optimised
    field = inputs["fit_field"].optimised
    out = inputs["map_structure"]
    T = out.map
    x_ref = field.reference_x
    settings = bullet_settings(params, traj, field)
    image = T.forward(x_ref)
    starts = initial_states(x_ref, params.perturbations, params.perturbation_fraction, params.seed)
    controller = mapped_field(field, T.inverse)
    plan = ([("own", out.source, field, label, x0, x_ref) for label, x0 in starts]
            + [("mapped", out.target, controller, label, T.forward(x0), image) for label, x0 in starts]
            + [("unchanged", out.target, field, "reference", T.forward(x_ref[0]), image),
               ("unchanged", out.target, field, "source-start", x_ref[0], image)])
    runs: dict[str, list] = {"own": [], "mapped": [], "unchanged": []}
    with ctx.progress("PyBullet runs", total=len(plan)) as bar:
        for kind, robot, h, label, x0, ref in plan:
            r = simulate_pybullet(robot, h, np.asarray(x0, dtype=float), settings, label=label,
                                  controller_name=kind, x_ref=ref)
            runs[kind].append(r)
            bar.advance(1)
            period = f"{r.period_s:.3f} s" if np.isfinite(r.period_s) else "—"
            ctx.log(f"simulate_structure_map {robot} ({kind}, {label}): {r.cycles} cycles, period {period} "
                    f"(source reference {traj.period_s:.3f} s), orbit RMS {r.orbit_rms_fraction:.3f}, "
                    + (f"fell at {r.fall_time_s:.2f} s: {r.fall_reason}" if r.fell else "no fall"))
    return StructureMapSimulation(own=tuple(runs["own"]), mapped=tuple(runs["mapped"]),
                                  unchanged=tuple(runs["unchanged"]), source=out.source, target=out.target,
                                  reference_period_s=float(traj.period_s), mapped_reference=image,
                                  settings={"engine": "pybullet", **dataclasses.asdict(params),
                                            "bullet": dataclasses.asdict(settings)})


def _files(params: SimulateStructureMapParams) -> dict:
    return {f"robot {name}": urdf_path(name) for name in robot_names("tapdance")}


STAGE = Stage(name="simulate_structure_map", version=2, params=SimulateStructureMapParams,
              inputs=("optimise", "fit_field", "map_structure"), output=StructureMapSimulation,
              run=run, files=_files)
