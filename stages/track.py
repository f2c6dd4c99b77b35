"""Stage ``track``: the optimised motion tracked in PyBullet by its feed-forward torques plus joint
PD on a phase clock — the yardstick the clock-free field is judged against, for any robot
description.

The motion (``OptimiseOutput.optimised``, a core ``RobotTrajectory``) runs in a ``BulletWorld``
of its robot (``pipeline.sim.multibody_bullet``: the same URDF, contact kinds as friction, the
0.5 ms step) from its first knot, under ``pipeline.sim.tracking.TrackingController`` (clock
resynchronised at early touchdowns unless ``resync_at_touchdown`` is off), for ``cycles``
periods. The output keeps the logged run (every ``log_every``-th physics step) and the measured
cycles and per-cycle errors; the report shows them beside the field's runs, informational.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Any, Mapping

from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.params import NonNegative, PositiveFinite, stage_params
from pipeline.robots.registry import family_files
from pipeline.sim.multibody_bullet import BulletWorld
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
    """

    kp_nm_per_rad: PositiveFinite = 5.0
    kd_nm_s_per_rad: NonNegative = 0.1
    motor_gains: dict[str, tuple[NonNegative, NonNegative]] = field(default_factory=dict)
    cycles: Annotated[int, Field(ge=1, le=1000)] = 30
    resync_at_touchdown: bool = True
    log_every: Annotated[int, Field(ge=1)] = 10


@dataclass(frozen=True)
class TrackingOutput:
    """The tracking yardstick's run: the robot, the controller's gains, the cycles asked for and
    the measured run (``TrackingRun``: cycles completed, fall, per-cycle errors, the log)."""

    robot: str
    kp_nm_per_rad: float
    kd_nm_s_per_rad: float
    motor_gains: dict
    cycles_asked: int
    resync_at_touchdown: bool
    result: TrackingRun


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
    run_ = result.run
    ctx.log(f"track: {result.cycles} phase-clock cycles in {params.cycles} periods of run time"
            + (f", fell at {run_.fall_time_s:.2f} s ({run_.fall_reason})" if run_.fell else ", no fall")
            + (f"; motor RMS error ≤ {1e3 * result.motor_rms_rad.max():.1f} mrad per cycle"
               if result.motor_rms_rad.size else ""))
    return TrackingOutput(robot=motion.robot, kp_nm_per_rad=params.kp_nm_per_rad,
                          kd_nm_s_per_rad=params.kd_nm_s_per_rad,
                          motor_gains={k: list(v) for k, v in sorted(params.motor_gains.items())},
                          cycles_asked=params.cycles,
                          resync_at_touchdown=params.resync_at_touchdown, result=result)


def data_files(params: TrackParams) -> dict:
    """Every legged robot's URDF and description (the world reads collision shapes, contact kinds,
    the floor's μ and damping; the robot itself is named by the input, so all are declared)."""
    return family_files("legged")


STAGE = Stage(name="track", version=1, params=TrackParams, inputs=("optimise",),
              output=TrackingOutput, run=run, files=data_files)
