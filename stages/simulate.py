"""Stage ``simulate``: each fitted field u = h(x) drives the robot in PyBullet from several starts.

For the optimised field and the baseline (unoptimised human data) field alike, the robot starts
from the reference start and from perturbed starts (``pipeline.sim.starts``) and runs for a fixed
number of reference periods; each run records whether it kept stepping, its step period and its
distance to the reference orbit (``pipeline.sim.bullet``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError
from pipeline.field.attractor import AttractorField, FieldOutput
from pipeline.optimise.trajectory import OptimiseOutput, RobotTrajectory
from pipeline.robots.registry import robot_names, urdf_path
from pipeline.sim.bullet import BulletSettings, simulate_pybullet
from pipeline.sim.rollout import Rollout, SimulationOutput
from pipeline.sim.starts import CORNERS, initial_states

CONTROLLERS = (("optimised", "optimised"), ("baseline", "human-unoptimised"))
"""(field of FieldOutput / OptimiseOutput, the name its rollouts carry)."""


@dataclass(frozen=True)
class SimulateParams:
    """Parameters of the ``[simulate]`` table.

    Attributes:
        cycles: simulated duration in reference periods (34 → about 43 s for a 1.27 s cycle; the count needs ≥ 30 complete cycles).
        perturbations: perturbed starts per controller besides the reference start (0 … 16).
        perturbation_fraction: each coordinate's offset, as a fraction of its amplitude.
        seed: chooses the perturbations' sign patterns.
        substeps: physics steps per control period (6 → about 1 ms steps).
        solver_iterations: PyBullet constraint-solver iterations per step.
        tilt_limit_rad: |θ1| beyond which the body counts as fallen [rad].
        log_rate_hz: largest logging rate [Hz]; samples are every ⌈1 / (rate · step)⌉ physics steps.
    """

    cycles: int = 34
    perturbations: int = 5
    perturbation_fraction: float = 0.10
    seed: int = 0
    substeps: int = 6
    solver_iterations: int = 100
    tilt_limit_rad: float = 0.35
    log_rate_hz: float = 200.0

    TABLE = "simulate"  # the experiment-file table named in errors (not a field)

    def __post_init__(self) -> None:
        def integer(v: Any) -> bool:
            return isinstance(v, int) and not isinstance(v, bool)

        checks = [
            ("cycles", integer(self.cycles) and self.cycles >= 2, "an integer ≥ 2"),
            ("perturbations", integer(self.perturbations) and 0 <= self.perturbations <= CORNERS,
             f"an integer in [0, {CORNERS}] (the distinct sign patterns)"),
            ("perturbation_fraction", 0.0 < self.perturbation_fraction <= 1.0, "in (0, 1]"),
            ("seed", integer(self.seed) and self.seed >= 0, "an integer ≥ 0"),
            ("substeps", integer(self.substeps) and self.substeps >= 1, "an integer ≥ 1"),
            ("solver_iterations", integer(self.solver_iterations) and self.solver_iterations >= 1,
             "an integer ≥ 1"),
            ("tilt_limit_rad", 0.0 < self.tilt_limit_rad < math.pi / 2, "in (0, π/2) rad"),
            ("log_rate_hz", self.log_rate_hz > 0.0 and math.isfinite(self.log_rate_hz), "> 0 Hz"),
        ]
        for key, ok, rule in checks:
            if not ok:
                raise ParamError(f"[{self.TABLE}] {key} = {getattr(self, key)!r}: must be {rule}")


def bullet_settings(params: SimulateParams, trajectory: RobotTrajectory,
                    field: AttractorField) -> BulletSettings:
    """The PyBullet scenario of one controller: its control period is the field's step."""
    control_period = float(trajectory.period_s) / field.reference_x.shape[0]
    step = control_period / params.substeps
    return BulletSettings(duration_s=params.cycles * float(trajectory.period_s),
                          control_period_s=control_period, substeps=params.substeps,
                          solver_iterations=params.solver_iterations,
                          friction_mu=float(trajectory.friction_mu),
                          tilt_limit_rad=params.tilt_limit_rad,
                          log_every=max(1, math.ceil(1.0 / (params.log_rate_hz * step) - 1e-9)))


def _describe(r: Rollout) -> str:
    period = f"{r.period_s:.3f} s" if np.isfinite(r.period_s) else "—"
    rms = f"{r.orbit_rms_fraction:.3f}" if np.isfinite(r.orbit_rms_fraction) else "—"
    end = f"fell at {r.fall_time_s:.2f} s: {r.fall_reason}" if r.fell else "no fall"
    return (f"simulate {r.controller} {r.label}: {r.cycles} cycles, period {period}, "
            f"orbit RMS {rms} of amplitude, {end}")


def run(params: SimulateParams, inputs: Mapping[str, Any], ctx: StageContext) -> SimulationOutput:
    motions: OptimiseOutput = inputs["optimise"]
    fields: FieldOutput = inputs["fit_field"]
    rollouts: dict[str, tuple[Rollout, ...]] = {}
    settings: dict[str, Any] = {"engine": "pybullet", **dataclasses.asdict(params)}
    for key, name in CONTROLLERS:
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
                            reference_period_s=float(motions.optimised.period_s), settings=settings)


def data_files(params: SimulateParams) -> dict:
    """Every robot URDF (PyBullet reads collision shapes and limits the optimiser never sees; the
    robot itself is named by the input, so all are declared)."""
    return {f"robot {name}": urdf_path(name) for name in robot_names("tapdance")}


STAGE = Stage(name="simulate", version=1, params=SimulateParams, inputs=("optimise", "fit_field"),
              output=SimulationOutput, run=run, files=data_files)
