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
import math
from typing import Annotated, Any, Mapping

import numpy as np
from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.field.attractor import AttractorField
from pipeline.mapping.structure_runs import StructureMapSimulation, mapped_field
from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.params import Count, PositiveFinite, stage_params
from pipeline.robots.registry import description, robot_names, urdf_path
from pipeline.sim.bullet import BulletSettings, simulate_pybullet
from pipeline.sim.starts import CORNERS, initial_states


@stage_params("simulate_structure_map")
class SimulateStructureMapParams:
    """Parameters of the ``[simulate_structure_map]`` table: the PyBullet scenario of every run.

    Attributes:
        cycles: simulated duration in reference periods.
        perturbations: perturbed starts (box corners chosen by ``seed``, 0 … 16) of the source,
            mapped through T for the target.
        perturbation_fraction: half-width of the box of perturbed starts, as a fraction of each
            coordinate's amplitude (corners on it).
        seed: the corner choice's seed.
        substeps: physics steps per control period (6 → about 1 ms steps).
        solver_iterations: PyBullet constraint-solver iterations per step.
        tilt_limit_rad: |θ1| beyond which the body counts as fallen [rad].
        log_rate_hz: largest logging rate [Hz]; samples are every ⌈1 / (rate · step)⌉ physics steps.
    """

    cycles: Annotated[int, Field(ge=2)] = 34
    perturbations: Annotated[int, Field(ge=0, le=CORNERS)] = 3
    perturbation_fraction: Annotated[float, Field(gt=0, le=1)] = 0.10
    seed: Count = 0
    substeps: Annotated[int, Field(ge=1)] = 6
    solver_iterations: Annotated[int, Field(ge=1)] = 100
    tilt_limit_rad: Annotated[float, Field(gt=0, lt=math.pi / 2)] = 0.35
    log_rate_hz: PositiveFinite = 200.0


def bullet_settings(params: SimulateStructureMapParams, trajectory: RobotTrajectory,
                    field: AttractorField) -> BulletSettings:
    """The PyBullet scenario of one controller: its control period is the field's step; the floor's
    friction is the robot description's (the world's), not the μ the motion was optimised
    against (``[optimise] friction_mu``, which may keep a margin below it)."""
    control_period = float(trajectory.period_s) / field.reference_x.shape[0]
    step = control_period / params.substeps
    return BulletSettings(duration_s=params.cycles * float(trajectory.period_s),
                          control_period_s=control_period, substeps=params.substeps,
                          solver_iterations=params.solver_iterations,
                          friction_mu=float(description(trajectory.robot).friction_mu),
                          tilt_limit_rad=params.tilt_limit_rad,
                          log_every=max(1, math.ceil(1.0 / (params.log_rate_hz * step) - 1e-9)))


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
