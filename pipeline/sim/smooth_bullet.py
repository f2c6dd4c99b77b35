"""Closed-loop simulation of the smooth bodies (cart-poles, two-mass chain) in PyBullet.

The robot's URDF (the file Pinocchio loads) hangs from a fixed base in an empty world: no plane,
and the links have no collision shapes, so nothing touches. The joint forces
τ = S u − D v − K q (``pipeline.robots.smooth_system.generalised_force``) are applied by
TORQUE_CONTROL at every physics step, from the state at the start of the step; PyBullet's own
link and joint damping are zeroed and its velocity motors disabled, so those forces are the only
ones besides gravity (−9.81 m/s² along z).

Timing and input (shared with the Pinocchio simulator ``pipeline.sim.smooth_model``, which runs the
same loop, ``run_sampled``, with an RK4 step instead of PyBullet's):
    - ``field(x)`` is evaluated every control period, at t = k·control_period_s, and held (zero-order
      hold), as a discrete-time controller would be;
    - ``continuous(x)`` (optional) is evaluated at every physics step and added, so that e.g. a
      mapped controller's linear feedback part acts continuously;
    - the sum is clipped to ±input_limit; the clipped value is what is applied and logged.

A run stops as diverged when the state is not finite, a revolute coordinate leaves ±angle_limit_rad,
a coordinate reaches its URDF position limit, or the field returns a non-finite input; the reason
says which, and the state that diverged is logged as the last sample.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pybullet as p

from pipeline.native_output import native_stdout_silenced
from pipeline.robots.registry import urdf_path
from pipeline.robots.smooth_system import SmoothSystem, generalised_force, load_smooth_system
from pipeline.sim.timing import SampledTiming

ENGINE = "pybullet"
GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class SmoothBulletSettings(SampledTiming):
    """One smooth-body scenario's numbers (for PyBullet and the Pinocchio model alike).

    Attributes:
        duration_s: simulated time [s], rounded up to whole control periods.
        control_period_s: period of the held ``field`` input [s].
        substeps: physics steps per control period; the physics step is
            control_period_s / substeps [s] (10 → 1 ms at a 10 ms control period).
        log_every: physics steps between logged samples.
        angle_limit_rad: a run diverges when a revolute coordinate (unit "rad", e.g. the
            cart-pole's θ) leaves ±angle_limit_rad [rad]: past 1 rad a pole is falling, far outside
            any linearisation.
    """

    duration_s: float
    control_period_s: float
    substeps: int = 10
    log_every: int = 1
    angle_limit_rad: float = 1.0

    def __post_init__(self) -> None:
        checks = [("duration_s", math.isfinite(self.duration_s) and self.duration_s > 0.0, "> 0 s"),
                  ("control_period_s", math.isfinite(self.control_period_s)
                   and self.control_period_s > 0.0, "> 0 s"),
                  ("substeps", isinstance(self.substeps, (int, np.integer)) and self.substeps >= 1, "an integer ≥ 1"),
                  ("log_every", isinstance(self.log_every, (int, np.integer)) and self.log_every >= 1, "an integer ≥ 1"),
                  ("angle_limit_rad", 0.0 < self.angle_limit_rad <= math.pi, "in (0, π] rad")]
        for key, ok, rule in checks:
            if not ok:
                raise ValueError(f"SmoothBulletSettings.{key} = {getattr(self, key)!r}: must be {rule}")


@dataclass(frozen=True)
class SmoothRollout:
    """A run of a smooth body: n logged samples, each the state at the start of a physics step and
    the input applied over it.

    Attributes:
        t_s: (n,) sample times [s].
        x: (n, n_states) state (q, v) in the system's ``state_names`` / ``state_units``.
        u: (n,) applied (clipped) input [N]; NaN on a diverged run's last sample (none applied).
        diverged: whether the run stopped early; reason: why ("" when it did not).
        engine: "pybullet" or "pinocchio".
    """

    t_s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    diverged: bool
    reason: str
    engine: str = ENGINE

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if np.ndim(self.x) != 2 or len(self.x) != n or len(self.u) != n:
            raise ValueError(f"SmoothRollout: t_s {np.shape(self.t_s)}, x {np.shape(self.x)} and "
                             f"u {np.shape(self.u)} must hold the same number of samples")
        if self.diverged != bool(self.reason):
            raise ValueError(f"SmoothRollout: diverged = {self.diverged} but reason = {self.reason!r}")
        if self.engine not in ("pybullet", "pinocchio"):
            raise ValueError(f"SmoothRollout.engine = {self.engine!r}: must be 'pybullet' or 'pinocchio'")


def divergence_reason(system: SmoothSystem, x: np.ndarray, settings: SmoothBulletSettings) -> str:
    """Why state x counts as diverged ("" when it does not): not finite, a revolute coordinate past
    ±angle_limit_rad, or a coordinate at or beyond its position limit."""
    if not np.all(np.isfinite(x)):
        return f"state not finite (x = {x})"
    nq = system.model.nq
    for i in range(nq):
        name, unit, qi = system.state_names[i], system.state_units[i], float(x[i])
        if unit == "rad" and abs(qi) > settings.angle_limit_rad:
            return f"|{name}| = {abs(qi):.3f} rad past {settings.angle_limit_rad} rad"
        lower, upper = system.position_limits[i]
        if not lower < qi < upper:
            return f"{name} = {qi:.4g} {unit} reached its limit [{lower:.4g}, {upper:.4g}] {unit}"
    return ""


def initial_state(system: SmoothSystem, x0: np.ndarray) -> np.ndarray:
    """x0 as a float (n_states,) copy; a wrong shape or a non-finite entry is refused by name."""
    x = np.array(x0, dtype=float)
    if x.shape != (system.n_states,):
        raise ValueError(f"x0 for {system.name!r} has shape {x.shape}, expected ({system.n_states},) "
                         f"= {system.state_names}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"x0 for {system.name!r} is not finite: {x}")
    return x


def run_sampled(system: SmoothSystem, field: Callable[[np.ndarray], float], x0: np.ndarray,
                settings: SmoothBulletSettings, continuous: Callable[[np.ndarray], float] | None,
                step: Callable[[np.ndarray, float], np.ndarray], engine: str) -> SmoothRollout:
    """The loop both engines share: sample, hold and clip the input, log, check divergence, and call
    ``step(x, u)`` → the state one physics step later (u [N] held over the step)."""
    x = initial_state(system, x0)
    limit = system.input_limit
    dt = settings.physics_step_s
    n_steps = settings.control_steps * settings.substeps
    n_log = n_steps // settings.log_every + 2
    ts, us = np.full(n_log, np.nan), np.full(n_log, np.nan)
    xs = np.full((n_log, system.n_states), np.nan)
    logged, reason, held = 0, "", 0.0
    for n in range(n_steps):
        reason = divergence_reason(system, x, settings)
        u = 0.0
        if not reason:
            if n % settings.substeps == 0:
                held = float(field(x))
                if not math.isfinite(held):
                    reason = f"field returned {held} N at x = {x}"
            extra = 0.0 if continuous is None else float(continuous(x))
            if not reason and not math.isfinite(extra):
                reason = f"continuous part returned {extra} N at x = {x}"
            if not reason:
                u = min(max(held + extra, -limit), limit)
        if reason or n % settings.log_every == 0:
            ts[logged], xs[logged], us[logged] = n * dt, x, (np.nan if reason else u)
            logged += 1
        if reason:
            break
        x = step(x, u)
    return SmoothRollout(t_s=ts[:logged], x=xs[:logged], u=us[:logged], diverged=bool(reason),
                         reason=reason, engine=engine)


def _build_world(client: int, robot_name: str, settings: SmoothBulletSettings) -> tuple[int, tuple]:
    """Reset the world and load the robot with the settings' physics; (body id, joint indices in
    the Pinocchio model's q order)."""
    p.resetSimulation(physicsClientId=client)
    p.setGravity(0.0, 0.0, -GRAVITY_M_S2, physicsClientId=client)
    p.setPhysicsEngineParameter(fixedTimeStep=settings.physics_step_s,
                                deterministicOverlappingPairs=1, physicsClientId=client)
    # Without URDF_USE_INERTIA_FROM_FILE PyBullet would recompute inertias from collision shapes.
    with native_stdout_silenced():
        robot = p.loadURDF(str(urdf_path(robot_name)), useFixedBase=True,
                           flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    by_name = {p.getJointInfo(robot, j, physicsClientId=client)[1].decode(): j
               for j in range(p.getNumJoints(robot, physicsClientId=client))}
    system = load_smooth_system(robot_name)
    joints = tuple(by_name[n] for n in list(system.model.names)[1:])
    for link in range(-1, p.getNumJoints(robot, physicsClientId=client)):
        p.changeDynamics(robot, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                         physicsClientId=client)
    for j in joints:
        p.setJointMotorControl2(robot, j, p.VELOCITY_CONTROL, force=0.0, physicsClientId=client)
    return robot, joints


def simulate_smooth_pybullet(robot_name: str, field: Callable[[np.ndarray], float], x0: np.ndarray,
                             settings: SmoothBulletSettings,
                             continuous: Callable[[np.ndarray], float] | None = None) -> SmoothRollout:
    """Run u = clip(field(x_k) + continuous(x), ±input_limit) from x0 in PyBullet.

    Args:
        robot_name: a smooth robot of ``assets/robots`` ("cartpole_small", "cartpole_large",
            "two_mass_spring").
        field: called on the state (q, v) at t = k·control_period_s; returns the input [N], held.
        x0: (n_states,) initial state, set by resetJointState.
        settings: the scenario.
        continuous: optional, called at every physics step; its input [N] is added to the held one.

    The world is rebuilt on each call (a fresh DIRECT client), so runs are deterministic.
    """
    system = load_smooth_system(robot_name)
    nv = system.model.nv
    x0 = initial_state(system, x0)
    client = p.connect(p.DIRECT)
    try:
        robot, joints = _build_world(client, robot_name, settings)
        for j, qj, vj in zip(joints, x0[:nv], x0[nv:]):
            p.resetJointState(robot, j, float(qj), float(vj), physicsClientId=client)

        def step(x: np.ndarray, u: float) -> np.ndarray:
            tau = generalised_force(system, x[:nv], x[nv:], u)
            p.setJointMotorControlArray(robot, joints, p.TORQUE_CONTROL, forces=tau.tolist(),
                                        physicsClientId=client)
            p.stepSimulation(physicsClientId=client)
            states = p.getJointStates(robot, joints, physicsClientId=client)
            return np.array([s[0] for s in states] + [s[1] for s in states])

        first = p.getJointStates(robot, joints, physicsClientId=client)
        start = np.array([s[0] for s in first] + [s[1] for s in first])
        return run_sampled(system, field, start, settings, continuous, step, ENGINE)
    finally:
        p.disconnect(physicsClientId=client)
