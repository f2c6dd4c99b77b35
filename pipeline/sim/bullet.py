"""Closed-loop simulation in PyBullet: an engine independent of the model the orbit was built on.

The robot's URDF (the same file Pinocchio loads) stands on ``pybullet_data``'s plane. Nothing of
the hybrid model is imposed: feet are small spheres (2 mm radius on the tap-dance robots) that
roll, slide and leave the floor as the contact solver decides, touchdowns are whatever inelastic
collision PyBullet computes, and the head stops at its URDF joint limits. Only the
minimal state x = (θ1, θ2, θ̇1, θ̇2) is read, from the tilt and head joints, as a real robot's
encoders would give it.

Timing: the controller is a discrete-time law fitted on steps of exactly ``control_period_s``; it
is sampled every ``substeps`` physics steps of ``control_period_s / substeps`` (zero-order hold),
so its sampling instants are exact multiples of the control period. The head joint's viscous
damping D2 (from the URDF) is applied explicitly as −D2·θ̇2 each physics step, because PyBullet's
own joint and link damping are zeroed (its default link damping of 0.04 would add losses the
model does not have).

Robustness trials (``pipeline.sim.disturbances``) may scale the leg's and head's masses and
inertias and the friction coefficient (``ModelScale``), and push the leg's centre of mass
horizontally (``Push``: a force of impulse / step over one physics step, at its world position),
the push timed from the stance switches the run itself detects.

A run stops as fallen when a robot link other than the two feet touches the floor, when
|θ1| > ``tilt_limit_rad``, or when the state or the controller's torque is not finite; the
reason says which.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pybullet as p
import pybullet_data

from pipeline.native_output import native_stdout_silenced
from pipeline.robots import stance
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.robots.registry import urdf_path
from pipeline.sim.disturbances import ModelScale, Push
from pipeline.sim.metrics import cycles_and_period, orbit_rms_fraction, rising_crossings
from pipeline.sim.timing import SampledTiming
from pipeline.sim.rollout import Rollout

ENGINE = "pybullet"
JOINTS = (0, 1, 2, 3)
"""slide_x, slide_z, tilt (θ1), head_joint (θ2): the URDF's movable joints, in q order."""
TILT, HEAD = 2, 3
LEG_LINK, HEAD_LINK = 2, 3
RIGHT_FOOT_LINK, LEFT_FOOT_LINK = 4, 5
LINK_NAMES = {-1: "world", 0: "base_x", 1: "base_z", 2: "leg", 3: "head", 4: "right_foot",
              5: "left_foot"}
_NORMAL_FORCE = 9  # field of a getContactPoints() row: normal force [N]
_LINK_A = 3        # field of a getContactPoints() row: link index on body A
_DISTANCE = 8      # field of a getContactPoints() row: signed distance [m] (negative: penetration)


@dataclass(frozen=True)
class BulletSettings(SampledTiming):
    """One PyBullet scenario's numbers.

    Attributes:
        duration_s: simulated time [s] (the simulate stage uses cycles × the reference period).
        control_period_s: controller sampling period [s]; the field's step (period / N), exact.
        substeps: physics steps per control period; the physics step is control_period_s / substeps
            (6 → about 1 ms for the tap-dance robots' cycles).
        solver_iterations: PyBullet's constraint-solver iterations per step.
        friction_mu: lateral (Coulomb) friction of the floor and the feet.
        restitution: floor and feet restitution (0: inelastic touchdowns, as the impact map).
        tilt_limit_rad: |θ1| beyond which the body counts as fallen [rad].
        log_every: physics steps between logged samples (keep logs ≤ about 200 Hz).
        contact_slop_m: penetration PyBullet lets a contact take before it pushes back [m]. Its
            default lets a foot placed exactly on the floor fall freely for about 1 ms (measured:
            no normal force for the first 4 steps of 0.26 ms, then a 110 N spike); 0 loads the
            stance foot from the first step.
        switch_deadband_rad: a left → right switch counts only when θ1 goes from below −deadband
            to above +deadband [rad] (see ``stance_switches``). At 0.005 rad the swing foot lifts
            0.005 × the foot spacing (0.25 mm for feet 0.05 m apart), far below a stepping
            cycle's rocking of several hundredths of a radian.
    """

    duration_s: float
    control_period_s: float
    substeps: int = 6
    solver_iterations: int = 100
    friction_mu: float = 0.8
    restitution: float = 0.0
    tilt_limit_rad: float = 0.35
    log_every: int = 5
    contact_slop_m: float = 0.0
    switch_deadband_rad: float = 0.005

    def __post_init__(self) -> None:
        checks = [("duration_s", self.duration_s > 0.0, "> 0 s"),
                  ("control_period_s", self.control_period_s > 0.0, "> 0 s"),
                  ("substeps", self.substeps >= 1, "≥ 1"),
                  ("solver_iterations", self.solver_iterations >= 1, "≥ 1"),
                  ("friction_mu", self.friction_mu > 0.0, "> 0"),
                  ("restitution", 0.0 <= self.restitution <= 1.0, "in [0, 1]"),
                  ("tilt_limit_rad", 0.0 < self.tilt_limit_rad < np.pi / 2, "in (0, π/2) rad"),
                  ("log_every", self.log_every >= 1, "≥ 1"),
                  ("contact_slop_m", self.contact_slop_m >= 0.0, "≥ 0 m"),
                  ("switch_deadband_rad", self.switch_deadband_rad >= 0.0, "≥ 0 rad")]
        for key, ok, rule in checks:
            if not ok:
                raise ValueError(f"BulletSettings.{key} = {getattr(self, key)!r}: must be {rule}")


def initial_side(x0: np.ndarray) -> int:
    """Stance foot for a start: the sign of θ1; at θ1 = 0, right when θ̇1 ≥ 0."""
    if x0[0] != 0.0:
        return RIGHT if x0[0] > 0.0 else LEFT
    return RIGHT if x0[2] >= 0.0 else LEFT


def _build_world(client: int, robot_name: str, settings: BulletSettings,
                 scale: ModelScale | None = None) -> tuple[int, int]:
    """Reset the world; load the plane and the robot with the settings' physics, masses and
    friction scaled by ``scale``. (robot, plane) ids."""
    p.resetSimulation(physicsClientId=client)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    p.setPhysicsEngineParameter(fixedTimeStep=settings.physics_step_s,
                                numSolverIterations=settings.solver_iterations,
                                contactSlop=settings.contact_slop_m,
                                deterministicOverlappingPairs=1, physicsClientId=client)
    plane = p.loadURDF(str(pybullet_data.getDataPath() + "/plane.urdf"), physicsClientId=client)
    # Without URDF_USE_INERTIA_FROM_FILE PyBullet recomputes inertias from the collision boxes.
    with native_stdout_silenced():
        body = p.loadURDF(str(urdf_path(robot_name)), useFixedBase=True,
                          flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    scale = scale or ModelScale()
    # PyBullet's contact friction is the product of the two bodies' coefficients: the plane holds
    # 1 and the robot's links μ, so the feet meet the floor at μ (both at μ gave μ², measured
    # 0.64 for μ = 0.8, and a friction scale s acted as s²)
    contact = dict(restitution=settings.restitution, rollingFriction=0.0, spinningFriction=0.0,
                   physicsClientId=client)
    p.changeDynamics(plane, -1, lateralFriction=1.0, **contact)
    for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
        p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                         lateralFriction=settings.friction_mu * scale.friction, **contact)
    for link, factor in ((LEG_LINK, scale.leg_mass), (HEAD_LINK, scale.head_mass)):
        if factor != 1.0:
            info = p.getDynamicsInfo(body, link, physicsClientId=client)
            p.changeDynamics(body, link, mass=info[0] * factor,
                             localInertiaDiagonal=[i * factor for i in info[2]],
                             physicsClientId=client)
    for j in JOINTS:
        p.setJointMotorControl2(body, j, p.VELOCITY_CONTROL, force=0.0, physicsClientId=client)
    return body, plane


def stance_switches(t: np.ndarray, theta1: np.ndarray, deadband_rad: float) -> np.ndarray:
    """Times [s] of left → right switches: rising zero crossings of θ1 that go from θ1 < −deadband
    to θ1 > +deadband (the last crossing between the two counts).

    PyBullet lets a body come to rest on both feet with θ1 jittering around 0 by about 1e-7 rad;
    counted by ``metrics.rising_crossings`` alone, that standing still would read as hundreds of
    cycles (measured: 227 in 40 s). The deadband keeps only swings that really rock onto a foot.
    """
    if t.size < 2:
        return np.zeros(0)
    band = np.where(theta1 > deadband_rad, 1, np.where(theta1 < -deadband_rad, -1, 0))
    idx = np.nonzero(band)[0]
    rise = np.nonzero((band[idx[:-1]] < 0) & (band[idx[1:]] > 0))[0]
    out = []
    for a, b in zip(idx[rise], idx[rise + 1]):
        out.append(rising_crossings(t[a:b + 1], theta1[a:b + 1])[-1])
    return np.array(out)


def simulate_pybullet(robot_name: str, controller: Callable[[np.ndarray], float], x0: np.ndarray,
                      settings: BulletSettings, *, label: str, controller_name: str,
                      x_ref: np.ndarray, progress: Callable[[float], None] | None = None,
                      scale: ModelScale | None = None, push: Push | None = None,
                      events: dict | None = None) -> Rollout:
    """Run u = clip(h(x), ±τ_max) from x0 in PyBullet; returns the logged ``Rollout``.

    Args:
        robot_name: a robot of ``assets/robots``.
        controller: h, called on the (4,) state [rad, rad, rad/s, rad/s] at t = k·control_period_s,
            k = 0, 1, …; returns the head torque [N·m], held until the next call.
        x0: (4,) initial minimal state; the stance foot is ``initial_side(x0)``, placed on the floor.
        settings: the scenario.
        label, controller_name: copied into the rollout.
        x_ref: (M, 4) the reference cycle, for the orbit distance.
        progress: called with the simulated time [s] every 1000 physics steps.
        scale: masses and friction of this run (default: the URDF's and the settings').
        push: an impulse on the leg's centre of mass, timed from the run's own switches.
        events: when given, receives "push_time_s" [s] (NaN when the push never came).

    Logged samples are every ``log_every`` physics steps (state at the start of the step, the torque
    applied over it); a fall's state is logged too, as the last sample.
    """
    robot = load_robot(robot_name)
    limit = robot.torque_limit_nm
    head_damping = float(robot.damping[HEAD])
    x0 = np.asarray(x0, dtype=float)
    q0, v0, _ = stance.pinned_state(robot, initial_side(x0), x0[:2], x0[2:])
    dt = settings.physics_step_s
    n_steps = settings.control_steps * settings.substeps
    n_log = n_steps // settings.log_every + 2
    ts, us = np.full(n_log, np.nan), np.full(n_log, np.nan)
    xs, qs, fs = np.full((n_log, 4), np.nan), np.full((n_log, 4), np.nan), np.zeros((n_log, 2))
    fell, fall_t, reason = False, float("nan"), ""
    logged = 0
    feet = (RIGHT_FOOT_LINK, LEFT_FOOT_LINK)

    client = p.connect(p.DIRECT)
    try:
        body, plane = _build_world(client, robot_name, settings, scale)
        for j in JOINTS:
            p.resetJointState(body, j, float(q0[j]), float(v0[j]), physicsClientId=client)
        u = 0.0
        band, switches, push_at, pushed_at = 0, 0, math.inf, float("nan")
        for n in range(n_steps):
            (th1, th1d, _, _), (th2, th2d, _, _) = p.getJointStates(body, (TILT, HEAD),
                                                                      physicsClientId=client)
            x = np.array([th1, th2, th1d, th2d])
            contacts = p.getContactPoints(body, plane, physicsClientId=client)
            if not math.isfinite(th1 + th2 + th1d + th2d):  # NaN or ±inf anywhere
                fell, reason = True, f"state not finite (x = {x})"
            elif abs(th1) > settings.tilt_limit_rad:
                fell = True
                reason = f"tilt |θ1| = {abs(th1):.3f} rad past {settings.tilt_limit_rad} rad"
            else:
                # PyBullet also reports points a little apart (within its contact margin): only
                # touching or penetrating ones count.
                other = sorted({c[_LINK_A] for c in contacts if c[_DISTANCE] <= 0.0} - set(feet))
                if other:
                    fell = True
                    reason = ("link " + ", ".join(LINK_NAMES.get(k, str(k)) for k in other)
                              + f" touched the floor (θ1 = {th1:.3f} rad, θ2 = {th2:.3f} rad)")
            if not fell and n % settings.substeps == 0:
                raw = float(controller(x))
                if not math.isfinite(raw):
                    fell, reason = True, f"controller returned {raw} N·m at x = {x}"
                else:
                    u = min(max(raw, -limit), limit)
            if fell or n % settings.log_every == 0:
                states = p.getJointStates(body, JOINTS, physicsClientId=client)
                ts[logged], xs[logged], us[logged] = n * dt, x, u
                qs[logged] = [st[0] for st in states]
                for c in contacts:
                    if c[_LINK_A] in feet:
                        fs[logged, feet.index(c[_LINK_A])] += c[_NORMAL_FORCE]
                logged += 1
            if fell:
                fall_t = n * dt
                break
            p.setJointMotorControlArray(body, JOINTS, p.TORQUE_CONTROL,
                                        forces=(0.0, 0.0, 0.0, u - head_damping * th2d),
                                        physicsClientId=client)
            if push is not None and math.isnan(pushed_at):
                now = 1 if th1 > settings.switch_deadband_rad else (
                    -1 if th1 < -settings.switch_deadband_rad else 0)
                if now and band < 0 < now:
                    switches += 1
                    if switches == push.after_switch:
                        push_at = n * dt + push.phase * push.period_s
                band = now or band
                if n * dt >= push_at:
                    com = p.getLinkState(body, LEG_LINK, physicsClientId=client)[0]
                    p.applyExternalForce(body, LEG_LINK, (push.impulse_ns / dt, 0.0, 0.0), com,
                                         p.WORLD_FRAME, physicsClientId=client)
                    pushed_at = n * dt
            p.stepSimulation(physicsClientId=client)
            if progress is not None and n % 1000 == 0:
                progress(n * dt)
    finally:
        p.disconnect(physicsClientId=client)

    if events is not None:
        events["push_time_s"] = pushed_at
    t_arr, x_arr = ts[:logged], xs[:logged]
    sw = stance_switches(t_arr, x_arr[:, 0], settings.switch_deadband_rad)
    cycles, period = cycles_and_period(sw)
    steady = t_arr >= 0.5 * t_arr[-1] if logged else np.zeros(0, dtype=bool)
    rms = orbit_rms_fraction(x_arr[steady], x_ref) if (not fell and steady.any()) else float("nan")
    return Rollout(label=label, controller=controller_name, engine=ENGINE, x0=x0, t_s=t_arr,
                   x=x_arr, u_nm=us[:logged], q=qs[:logged], normal_force_n=fs[:logged], fell=fell,
                   fall_time_s=fall_t, fall_reason=reason, cycles=cycles, period_s=period,
                   orbit_rms_fraction=rms, switch_times_s=sw)
