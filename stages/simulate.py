"""Stage ``simulate``: each fitted field u = h(x) drives the robot in PyBullet from several starts,
and the optimised field's robustness is measured.

The optimised field runs from the reference start and from ``pybullet_starts`` random starts in
PyBullet and from ``hybrid_starts`` random starts on the Pinocchio hybrid model (uniform in the
box x_ref[0] ± ``perturbation_fraction`` × amplitude, drawn from ``seed``), plus the box's 16
corners on both; it is pushed, run with masses and friction off, and mapped on basin slices
(``pipeline.sim.robustness``). The baseline (unoptimised human data) field runs from the reference
start and ``perturbations`` corner starts in PyBullet. Each run records whether it kept stepping,
its step period and its distance to the reference orbit. The trials run in parallel
(``pipeline.sim.sweep``; the backend is chosen by environment variables, not here, since it does
not change the results).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Any, Mapping

import numpy as np
from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.field.attractor import AttractorField, FieldOutput
from pipeline.optimise.trajectory import OptimiseOutput, RobotTrajectory
from pipeline.params import Check, Count, PositiveFinite, stage_params
from pipeline.robots.registry import description, family_files
from pipeline.sim.bullet import BulletSettings, simulate_pybullet
from pipeline.sim.robustness import RobustnessPlan, measure
from pipeline.sim.rollout import Rollout, SimulationOutput
from pipeline.sim.starts import CORNERS, initial_states
from pipeline.sim.sweep import backend_from_environment

CONTROLLERS = (("optimised", "optimised"), ("baseline", "human-unoptimised"))
"""(field of FieldOutput / OptimiseOutput, the name its rollouts carry)."""


@stage_params("simulate")
class SimulateParams:
    """Parameters of the ``[simulate]`` table.

    Attributes:
        cycles: simulated duration in reference periods (34 → about 43 s for a 1.27 s cycle; the count needs ≥ 30 complete cycles).
        perturbations: the baseline controller's perturbed starts (box corners chosen by ``seed``,
            0 … 16).
        perturbation_fraction: half-width of the box of perturbed starts, as a fraction of each
            coordinate's amplitude (random starts uniform in it; corners on it).
        seed: the random starts' seed (and the baseline's corner choice).
        hybrid_starts: random starts of the optimised field on the Pinocchio hybrid model.
        pybullet_starts: random starts of the optimised field in PyBullet (the first of them in
            the hybrid sweep too: the same states).
        corners: also run the box's 16 corners on both models.
        hybrid_substeps: RK4 steps per control period on the hybrid model (3 → about 2 ms).
        push_phases: phases of the pushes, fractions of the cycle after a left → right switch
            (0.25, 0.75: mid right and mid left stance).
        push_max_ns, push_iterations: bisection of the impulse on [0, push_max_ns] N·s.
        push_after_switch: cycles run before the push; push_recovery_cycles: cycles after it.
        mass_fraction, friction_fraction: the model errors (masses ±, friction ±).
        map_points: grid points per axis of each basin slice (0: no slices); map_fraction: the
            slices' half-width / amplitude; map_cycles: periods each grid start is run for.
        substeps: physics steps per control period (6 → about 1 ms steps).
        solver_iterations: PyBullet constraint-solver iterations per step.
        tilt_limit_rad: |θ1| beyond which the body counts as fallen [rad].
        log_rate_hz: largest logging rate [Hz]; samples are every ⌈1 / (rate · step)⌉ physics steps.
    """

    cycles: Annotated[int, Field(ge=2)] = 34
    perturbations: Annotated[int, Field(ge=0, le=CORNERS)] = 5
    perturbation_fraction: Annotated[float, Field(gt=0, le=1)] = 0.10
    seed: Count = 0
    hybrid_starts: Count = 100
    pybullet_starts: Count = 20
    corners: bool = True
    hybrid_substeps: Annotated[int, Field(ge=1)] = 3
    push_phases: tuple[Annotated[float, Field(ge=0, lt=1)], ...] = (0.1, 0.25, 0.4, 0.75)
    push_max_ns: PositiveFinite = 0.5
    push_iterations: Count = 6
    push_after_switch: Annotated[int, Field(ge=1)] = 3
    push_recovery_cycles: Annotated[int, Field(ge=1)] = 10
    mass_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.10
    friction_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.30
    map_points: Annotated[int, Check("0 or an integer ≥ 2", lambda n: n == 0 or n >= 2)] = 21
    map_fraction: Annotated[float, Field(gt=0, le=2)] = 0.3
    map_cycles: Annotated[int, Field(ge=2)] = 10
    substeps: Annotated[int, Field(ge=1)] = 6
    solver_iterations: Annotated[int, Field(ge=1)] = 100
    tilt_limit_rad: Annotated[float, Field(gt=0, lt=math.pi / 2)] = 0.35
    log_rate_hz: PositiveFinite = 200.0


def bullet_settings(params: SimulateParams, trajectory: RobotTrajectory,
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


def _describe(r: Rollout) -> str:
    period = f"{r.period_s:.3f} s" if np.isfinite(r.period_s) else "—"
    rms = f"{r.orbit_rms_fraction:.3f}" if np.isfinite(r.orbit_rms_fraction) else "—"
    end = f"fell at {r.fall_time_s:.2f} s: {r.fall_reason}" if r.fell else "no fall"
    return (f"simulate {r.controller} {r.label}: {r.cycles} cycles, period {period}, "
            f"orbit RMS {rms} of amplitude, {end}")


def robustness_plan(params: SimulateParams, trajectory: RobotTrajectory,
                    field: AttractorField) -> RobustnessPlan:
    """The robustness trials of the optimised field, from the ``[simulate]`` table."""
    control_period = float(trajectory.period_s) / field.reference_x.shape[0]
    return RobustnessPlan(
        seed=params.seed, fraction=params.perturbation_fraction, hybrid_starts=params.hybrid_starts,
        pybullet_starts=params.pybullet_starts, corners=params.corners, cycles=params.cycles,
        hybrid_step_s=control_period / params.hybrid_substeps, control_period_s=control_period,
        push_phases=tuple(float(v) for v in params.push_phases), push_max_ns=params.push_max_ns,
        push_iterations=params.push_iterations, push_after_switch=params.push_after_switch,
        push_recovery_cycles=params.push_recovery_cycles, mass_fraction=params.mass_fraction,
        friction_fraction=params.friction_fraction, map_points=params.map_points,
        map_fraction=params.map_fraction, map_cycles=params.map_cycles)


def run(params: SimulateParams, inputs: Mapping[str, Any], ctx: StageContext) -> SimulationOutput:
    motions: OptimiseOutput = inputs["optimise"]
    fields: FieldOutput = inputs["fit_field"]
    rollouts: dict[str, tuple[Rollout, ...]] = {}
    settings: dict[str, Any] = {"engine": "pybullet", **dataclasses.asdict(params)}
    settings["push_phases"] = list(params.push_phases)
    backend = backend_from_environment()
    trajectory, field = motions.optimised, fields.optimised
    scenario = bullet_settings(params, trajectory, field)
    settings["optimised"] = dataclasses.asdict(scenario)
    plan = robustness_plan(params, trajectory, field)
    with ctx.progress(f"robustness of the optimised field, {trajectory.robot} ({backend.kind}, "
                      f"{backend.processes} workers)", total=None):
        robustness, logged = measure(trajectory.robot, field, field.reference_x,
                                     float(trajectory.period_s), scenario, plan, backend, ctx.log)
    for r in logged:
        ctx.log(_describe(r))
    rollouts["optimised"] = tuple(logged)
    for key, name in CONTROLLERS[1:]:
        trajectory: RobotTrajectory = getattr(motions, key)
        field: AttractorField = getattr(fields, key)
        scenario = bullet_settings(params, trajectory, field)
        settings[key] = dataclasses.asdict(scenario)
        starts = initial_states(field.reference_x, params.perturbations,
                                params.perturbation_fraction, params.seed)
        runs = []
        with ctx.progress(f"PyBullet {name} field, {trajectory.robot}, {params.cycles} cycles",
                          total=len(starts)) as bar:
            for label, x0 in starts:
                r = simulate_pybullet(trajectory.robot, field, x0, scenario, label=label,
                                      controller_name=name, x_ref=field.reference_x)
                runs.append(r)
                bar.advance(1, start=label, cycles=r.cycles, fell=r.fell)
                ctx.log(_describe(r))
        rollouts[key] = tuple(runs)
    return SimulationOutput(optimised=rollouts["optimised"], baseline=rollouts["baseline"],
                            reference_period_s=float(motions.optimised.period_s), settings=settings,
                            robustness=robustness)


def data_files(params: SimulateParams) -> dict:
    """Every legged robot's URDF and description (PyBullet reads collision shapes and limits the
    optimiser never sees; the robot itself is named by the input, so all are declared)."""
    return family_files("legged")


STAGE = Stage(name="simulate", version=2, params=SimulateParams, inputs=("optimise", "fit_field"),
              output=SimulationOutput, run=run, files=data_files)
