"""Stage ``track``: the optimised motion tracked in PyBullet by its feed-forward torques plus joint
PD on a phase clock — the yardstick the clock-free field is judged against, for any robot
description.

The motion (``OptimiseOutput.optimised``, a core ``RobotTrajectory``) runs in a ``BulletWorld``
of its robot (``pipeline.sim.multibody_bullet``: the same URDF, contact kinds as friction, the
0.5 ms step) from its first knot, under ``pipeline.sim.tracking.TrackingController`` (clock
resynchronised at early touchdowns unless ``resync_at_touchdown`` is off), for ``cycles``
periods. The output keeps the logged run (every ``log_every``-th physics step) and the measured
cycles and per-cycle errors; the report shows them beside the field's runs, informational.

With ``perturbed_starts`` > 0 the same controller also runs from that many random starts around
the first knot, or a later knot of the first phase (``start_phase_fraction``; the phase clock then
starts at that knot's time), as ``pipeline.sim.perturbed_starts`` draws them (uniform within
± ``perturbation_fraction`` of each coordinate's amplitude, from ``perturbation_seed``, put back
on the active contacts), in parallel on the sweep backend (``pipeline.sim.sweep``); the output
keeps every run and the count of draws discarded as starting inside the floor.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Any, Mapping

from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.params import Count, NonNegative, PositiveFinite, stage_params
from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import family_files
from pipeline.sim.multibody_bullet import BulletWorld
from pipeline.sim.perturbed_starts import PerturbedStart, draw_perturbed_starts, start_knot
from pipeline.sim.sweep import backend_from_environment, run_tasks
from pipeline.sim.tracking import PDGains, TrackingRun, track


@stage_params("track")
class TrackParams:
    """Parameters of the ``[track]`` table.

    Attributes:
        kp_nm_per_rad: joint PD stiffness on every motor [N·m/rad].
        kd_nm_s_per_rad: joint PD damping [N·m·s/rad] (the biped's 0.1 kg feet bound it: about
            0.19 N·m·s/rad at the 0.5 ms step, ``pipeline.sim.multibody_bullet``).
        cycles: periods simulated [cycles of the motion].
        motor_gains: per-motor (kp, kd) overriding the two above, by motor name (the biped's
            ankles: their 0.1 kg feet want about a tenth of the thighs' gains).
        resync_at_touchdown: restart the next phase at an early touchdown (the default clock,
            ``pipeline.sim.tracking``); false: plain time.
        log_every: physics steps between logged samples.
        perturbed_starts: random perturbed starts run besides the first knot (0: none).
        perturbation_fraction: each coordinate's draw bound, as a fraction of its amplitude.
        perturbation_seed: the seed of the draws (``numpy.random.default_rng``).
        discard_resting: redraw a draw that comes to rest on a point the first phase leaves
            inactive (``pipeline.sim.perturbed_starts``).
        start_phase_fraction: where in the first phase the perturbed starts are drawn (0: its
            first knot, 0.5: its middle; ``perturbed_starts.start_knot``); the phase clock of a
            perturbed run starts at that knot's time.
    """

    kp_nm_per_rad: PositiveFinite = 5.0
    kd_nm_s_per_rad: NonNegative = 0.1
    motor_gains: dict[str, tuple[NonNegative, NonNegative]] = field(default_factory=dict)
    cycles: Annotated[int, Field(ge=1, le=1000)] = 30
    resync_at_touchdown: bool = True
    log_every: Annotated[int, Field(ge=1)] = 10
    perturbed_starts: Count = 0
    perturbation_fraction: Annotated[float, Field(gt=0, le=1)] = 0.1
    perturbation_seed: int = 0
    discard_resting: bool = False
    start_phase_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.0


@dataclass(frozen=True)
class TrackingOutput:
    """The tracking yardstick's run: the robot, the controller's gains, the cycles asked for and
    the measured run (``TrackingRun``: cycles completed, fall, per-cycle errors, the log); then
    the perturbed starts (``PerturbedRun``: start and run, in draw order), their seed and
    fraction, the draws discarded as starting inside the floor, the starts asked for and the
    draws whose contacts could not be put back (``pipeline.sim.perturbed_starts``)."""

    robot: str
    kp_nm_per_rad: float
    kd_nm_s_per_rad: float
    motor_gains: dict
    cycles_asked: int
    resync_at_touchdown: bool
    result: TrackingRun
    perturbed: tuple = ()
    perturbation_seed: int = 0
    perturbation_fraction: float = 0.0
    perturbation_discarded: int = 0
    perturbation_requested: int = 0
    perturbation_unprojected: int = 0
    perturbation_knot: int = 0

    def perturbed_survivors(self, min_cycles: int) -> int:
        """How many perturbed starts completed ``min_cycles`` phase-clock cycles."""
        return sum(int(p.result.cycles >= min_cycles) for p in self.perturbed)


@dataclass(frozen=True)
class PerturbedRun:
    """One perturbed start and the tracking run from it."""

    start: PerturbedStart
    result: TrackingRun


@dataclass(frozen=True)
class _Task:
    robot: str
    motion: Any
    gains: PDGains
    cycles: float
    resync: bool
    log_every: int
    start: PerturbedStart
    clock_start_s: float = 0.0


def _run_perturbed(task: _Task) -> PerturbedRun:
    """One perturbed start in its own world (a sweep task: module level, picklable)."""
    with BulletWorld(task.robot) as world:
        result = track(world, task.motion, task.gains, task.cycles, resync_at_touchdown=task.resync,
                       log_every=task.log_every, start=(task.start.q0, task.start.v0),
                       clock_start_s=task.clock_start_s)
    return PerturbedRun(start=task.start, result=result)


def run(params: TrackParams, inputs: Mapping[str, Any], ctx: StageContext) -> TrackingOutput:
    optimised: OptimiseOutput = inputs["optimise"]
    motion = optimised.optimised
    gains = PDGains(kp=params.kp_nm_per_rad, kd=params.kd_nm_s_per_rad,
                    per_motor=tuple((name, kp, kd) for name, (kp, kd) in sorted(params.motor_gains.items())))
    with ctx.progress(f"PyBullet tracking of the optimised motion, {motion.robot}, {params.cycles} cycles",
                      total=None):
        with BulletWorld(motion.robot) as world:
            mb = world.multibody
            motors = tuple(mb.joint_names[i] for i in mb.motor_index)
            unknown = sorted(set(params.motor_gains) - set(motors))
            if unknown:
                raise ParamError(f"[track] motor_gains names {', '.join(map(repr, unknown))}, not a motor "
                                 f"of {motion.robot}; its motors: {', '.join(motors)}")
            result = track(world, motion, gains, float(params.cycles),
                           resync_at_touchdown=params.resync_at_touchdown, log_every=params.log_every)
    knot = start_knot(motion, params.start_phase_fraction)
    drawn = draw_perturbed_starts(load_multibody(motion.robot), motion, params.perturbed_starts,
                                  params.perturbation_fraction, params.perturbation_seed,
                                  discard_resting=params.discard_resting, knot=knot)
    tasks = [_Task(motion.robot, motion, gains, float(params.cycles), params.resync_at_touchdown,
                   params.log_every, start, float(motion.t_s[knot] - motion.t_s[0])) for start in drawn.starts]
    perturbed: tuple = ()
    if tasks:
        with ctx.progress(f"PyBullet tracking from {len(tasks)} perturbed starts (seed "
                          f"{params.perturbation_seed}, ±{params.perturbation_fraction:g} of the "
                          f"amplitudes)", total=len(tasks)) as bar:
            perturbed = tuple(run_tasks(_run_perturbed, tasks, backend_from_environment(),
                                        on_result=lambda i, r: bar.advance(1)))
        cycles = [p.result.cycles for p in perturbed]
        ctx.log(f"track: perturbed starts (seed {params.perturbation_seed}, ±"
                f"{params.perturbation_fraction:g} of the amplitudes, {drawn.discarded} draws "
                f"discarded inside the floor, {drawn.unprojected} whose contacts could not be put "
                f"back): cycles {cycles}, "
                f"{sum(not p.result.run.fell for p in perturbed)} of {len(perturbed)} without a fall")
    run_ = result.run
    ctx.log(f"track: {result.cycles} phase-clock cycles in {params.cycles} periods of run time"
            + (f", fell at {run_.fall_time_s:.2f} s ({run_.fall_reason})" if run_.fell else ", no fall")
            + (f"; motor RMS error ≤ {1e3 * result.motor_rms_rad.max():.1f} mrad per cycle"
               if result.motor_rms_rad.size else ""))
    return TrackingOutput(robot=motion.robot, kp_nm_per_rad=params.kp_nm_per_rad,
                          kd_nm_s_per_rad=params.kd_nm_s_per_rad,
                          motor_gains={k: list(v) for k, v in sorted(params.motor_gains.items())},
                          cycles_asked=params.cycles,
                          resync_at_touchdown=params.resync_at_touchdown, result=result,
                          perturbed=perturbed, perturbation_seed=params.perturbation_seed,
                          perturbation_fraction=params.perturbation_fraction,
                          perturbation_discarded=drawn.discarded,
                          perturbation_requested=params.perturbed_starts,
                          perturbation_unprojected=drawn.unprojected, perturbation_knot=knot)


def data_files(params: TrackParams) -> dict:
    """Every legged robot's URDF and description (the world reads collision shapes, contact kinds,
    the floor's μ and damping; the robot itself is named by the input, so all are declared)."""
    return family_files("legged")


STAGE = Stage(name="track", version=3, params=TrackParams, inputs=("optimise",),
              output=TrackingOutput, run=run, files=data_files)
