"""Disturbances of any robot description's PyBullet world (``multibody_bullet.BulletWorld``): a
horizontal push, and model errors in masses, inertias and friction. The controller is not told.

Push (``CorePush``): an impulse J [N·s] along world x on one link's centre of mass (the base link
by default: the child of the planar base's pitch joint, the body the base moves), applied as the
force J / dt over the single physics step dt that starts at run time ``time_s`` (the first step
at or after it). The world's total x momentum changes by J on that step, plus what the floor's
friction gives back (``tests/test_core_disturbances.py``: in the air, the centre of mass's x
velocity changes by J / m to 1e-9 of it).

When (``push_time_s``): after ``after_cycles`` periods T of the motion and at a phase φ of the
next, t = (k + φ) T of run time from the start. The run starts at the motion's first knot (phase
0 of its cycle), so φ is the motion's phase the run would be at if it kept the motion's pace; the
field itself never reads the time (the push is the world's event, not the controller's), and a
field that runs at its own pace reaches the push at the phase its own orbit has then, which can
differ from φ by the lag it accumulated over k cycles (its pace is ``WalkRun.speed_ratio``).

Model errors (``CoreModelError``): every link's mass and rotational inertia ×``mass_scale`` (a
uniform density error: the centre of mass stays where it is), the base link's alone
×``base_mass_scale`` on top (the centre of mass moves towards or away from the base link; a
generic description cannot tell a torso from a leg, so the base link is the one named), and every
link's lateral friction coefficient ×``friction_scale`` — with the floor's coefficient at 1 (the
world's product rule) that is the contact's μ × the scale; a roller's 0 stays 0, so the kinds are
kept. ``core_model_errors`` lists the six cases every trial runs: all masses ×(1 ∓ f), the base
link's ×(1 ∓ f), friction ×(1 ∓ g).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from pipeline.sim.multibody_bullet import BulletWorld

_MASS, _FRICTION, _INERTIA = 0, 1, 2   # fields of a getDynamicsInfo() row


@dataclass(frozen=True)
class CorePush:
    """An impulse ``impulse_ns`` [N·s] along world x on the centre of mass of ``link`` (a link
    name; "" the base link), over the physics step starting at run time ``time_s`` [s]."""

    impulse_ns: float
    time_s: float
    link: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.impulse_ns) and math.isfinite(self.time_s) and self.time_s >= 0.0):
            raise ValueError(f"{self}: needs a finite impulse and a time ≥ 0 s")


def push_time_s(after_cycles: int, phase: float, period_s: float) -> float:
    """Run time of a push ``after_cycles`` periods and ``phase`` of the next into a run [s]
    (module docstring)."""
    if not (after_cycles >= 0 and 0.0 <= phase < 1.0 and period_s > 0.0):
        raise ValueError(f"after_cycles = {after_cycles}, phase = {phase}, period = {period_s} s: "
                         f"needs after_cycles ≥ 0, phase in [0, 1), period > 0")
    return (after_cycles + phase) * period_s


class PushHook:
    """A ``simulate`` step hook applying one ``CorePush``; ``applied_time_s`` is the run time of
    the step it acted over [s] (NaN until then: the run fell first)."""

    def __init__(self, push: CorePush):
        self.push = push
        self.applied_time_s = math.nan

    def __call__(self, world: BulletWorld, n: int, t: float) -> None:
        if not math.isnan(self.applied_time_s) or t < self.push.time_s - 1e-12:
            return
        link = world.link_index(self.push.link) if self.push.link else world.base_link
        if link is None:
            raise ValueError(f"{world.multibody.name}: a fixed base has no base link to push; name a link")
        apply_impulse(world, link, self.push.impulse_ns)
        self.applied_time_s = t


def link_com(world: BulletWorld, link: int) -> np.ndarray:
    """World position of a link's centre of mass [m] (−1: the root link)."""
    if link == -1:
        return np.array(p.getBasePositionAndOrientation(world.body, physicsClientId=world.client)[0])
    return np.array(p.getLinkState(world.body, link, computeForwardKinematics=True,
                                   physicsClientId=world.client)[0])


def apply_impulse(world: BulletWorld, link: int, impulse_ns: float) -> None:
    """Load the force impulse / dt along world x [N] on ``link``'s centre of mass for the next
    physics step only (PyBullet clears external forces after each step)."""
    force = impulse_ns / world.settings.physics_step_s
    p.applyExternalForce(world.body, link, [force, 0.0, 0.0], link_com(world, link).tolist(),
                         p.WORLD_FRAME, physicsClientId=world.client)


@dataclass(frozen=True)
class CoreModelError:
    """Every link's mass and inertia ×``mass_scale``, the base link's ×``base_mass_scale`` on top,
    every link's lateral friction ×``friction_scale`` (module docstring)."""

    mass_scale: float = 1.0
    base_mass_scale: float = 1.0
    friction_scale: float = 1.0

    def __post_init__(self) -> None:
        for key in ("mass_scale", "base_mass_scale", "friction_scale"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"CoreModelError.{key} = {v!r}: must be a positive number")

    @property
    def label(self) -> str:
        """E.g. "masses ×0.9", "base link ×1.1", "friction ×0.7", "nominal"."""
        parts = []
        if self.mass_scale != 1.0:
            parts.append(f"masses ×{self.mass_scale:g}")
        if self.base_mass_scale != 1.0:
            parts.append(f"base link ×{self.base_mass_scale:g}")
        if self.friction_scale != 1.0:
            parts.append(f"friction ×{self.friction_scale:g}")
        return ", ".join(parts) or "nominal"


def core_model_errors(mass_fraction: float = 0.10, friction_fraction: float = 0.30) -> tuple[CoreModelError, ...]:
    """The six cases: all masses ×(1 ∓ f), the base link's ×(1 ∓ f), friction ×(1 ∓ g)."""
    if not (0.0 < mass_fraction < 1.0 and 0.0 < friction_fraction < 1.0):
        raise ValueError(f"fractions {mass_fraction}, {friction_fraction}: must be in (0, 1)")
    lo, hi = 1.0 - mass_fraction, 1.0 + mass_fraction
    return (CoreModelError(mass_scale=lo), CoreModelError(mass_scale=hi),
            CoreModelError(base_mass_scale=lo), CoreModelError(base_mass_scale=hi),
            CoreModelError(friction_scale=1.0 - friction_fraction),
            CoreModelError(friction_scale=1.0 + friction_fraction))


def _links(world: BulletWorld) -> list[int]:
    return sorted(world.link_names)


def world_mass(world: BulletWorld) -> float:
    """The robot's total mass in PyBullet [kg] (every link's)."""
    return sum(float(p.getDynamicsInfo(world.body, link, physicsClientId=world.client)[_MASS])
               for link in _links(world))


def apply_model_error(world: BulletWorld, error: CoreModelError) -> None:
    """Scale ``world``'s masses, inertias and friction in place (module docstring). Massless
    links (a planar base's slides) stay massless."""
    c, base = world.client, world.base_link
    for link in _links(world):
        info = p.getDynamicsInfo(world.body, link, physicsClientId=c)
        scale = error.mass_scale * (error.base_mass_scale if link == base else 1.0)
        kwargs = {}
        if scale != 1.0 and info[_MASS] > 0.0:
            kwargs["mass"] = float(info[_MASS]) * scale
            kwargs["localInertiaDiagonal"] = [float(i) * scale for i in info[_INERTIA]]
        if error.friction_scale != 1.0:
            kwargs["lateralFriction"] = float(info[_FRICTION]) * error.friction_scale
        if kwargs:
            p.changeDynamics(world.body, link, physicsClientId=c, **kwargs)
