"""The PyBullet world of a robot description: any ``assets/robots/<name>.urdf`` + ``.toml`` on a floor.

``BulletWorld(name)`` loads the URDF Pinocchio loads (``pipeline.robots.multibody``) into a
PyBullet DIRECT client beside ``pybullet_data``'s plane, and speaks Pinocchio's conventions:
q, v in Pinocchio's order, u in the description's motor order. Nothing of the core's contact
model is imposed: contact points stick, slip, lift off and touch down as PyBullet's solver decides.

Base: the URDF's root link is ``world`` and a planar base is two prismatic joints (world x, world
z) and a revolute pitch joint about y, so loading it with a fixed base keeps every motion in the
sagittal x–z plane with no added constraint (the lateral y, roll and yaw have no joint to move;
``tests/test_multibody_bullet.py`` measures y and the link orientations staying at 0). A fixed
base (``[base] kind = "fixed"``) is loaded the same way.

Joints are mapped by name, never by position: Pinocchio orders a URDF's branches differently
from PyBullet (biped7: Pinocchio has the left leg first, PyBullet the right).

Contacts: each contact point's frame names a PyBullet link (the frame's link, or the fixed joint
whose child it is) that must carry a collision shape (the shipped bodies: a small sphere whose
bottom is the frame). Its lateral friction follows its kind (``pipeline.contact.kinds``):

    point   the floor's μ (it sticks or slips as Coulomb friction allows)
    roller  0 (it rolls freely: normal force only)
    slide   the floor's μ (Coulomb sliding; which way is decided by the motion, not imposed)

PyBullet multiplies the two bodies' coefficients, so the plane holds 1 and a link holds its
contact's coefficient: the product is the description's μ. Every other link holds μ too (touching
the floor with one is a fall anyway). Rolling and spinning friction are 0, restitution 0
(inelastic touchdowns, as the core's impact map).

Forces: every joint is torque-controlled (PyBullet's default velocity motors are switched off).
Each physics step applies S·clip(u, ±limit) − D·v: the motors' commands clipped at the
description's torque limits, and the URDF's viscous damping D applied explicitly, because
PyBullet's own joint damping and its default link damping (0.04) are zeroed.

Falls (``BulletWorld.fall_reason``): a link that is not a contact link touches the floor (signed
distance ≤ 0), the base pitch leaves ±``pitch_limit_rad``, or the state is not finite; a run
(``simulate``) also stops when the controller returns a non-finite command. The reason says which.

Physics step: 0.5 ms (``PHYSICS_STEP_S``) with a contact slop of 0.1 mm, chosen from
``benchmarks/bullet_physics_rate.py``: the 7-link biped at rest on both flat feet (its zero pose),
placed on the floor or dropped from 20 mm (a 0.63 m/s touchdown), joint PD holding the pose
(kp = 20 N·m/rad, kd as listed [N·m·s/rad]), 3 s. Each cell: "up" standing (no fall, no contact
point drifting 1 mm, joints settled below 1 rad/s), "no" up but not standing, "fell" and when;
then the contact points' largest drift / the deepest floor penetration [mm]::

    slop mm  drop mm  kd     1/240 s         1/500 s         1/1000 s        1/2000 s
    0        0        0.05   fell 0.17 s     fell 2.39 s     up 0.051/0.072  up 0.014/0.018
    0        0        0.1    fell 0.15 s     fell 0.97 s     no 0.76/2.05    up 0.003/0.003
    0        20       0.05   fell 0.99 s     no  140/7.7     up 0.041/0.40   up 0.015/0.25
    0        20       0.1    fell 0.20 s     fell 1.24 s     no 0.50/2.01    up 0.013/0.25
    0.1      0        0.05   up 0/0.10       up 0/0.10       up 0/0.10       up 0/0.10
    0.1      0        0.1    up 0/0.10       up 0/0.10       up 0/0.10       up 0/0.10
    0.1      20       0.05   up 0.0001/0.50  up 0/0.72       up 0/0.40       up 0/0.25
    0.1      20       0.1    fell 0.20 s     up 0.002/8.2    up 0/0.41       up 0/0.25

0.5 ms is the one step at which the biped stands in every case. The feet set the limit: a PD
torque applied explicitly over a step dt is stable on a joint of inertia I only for kd·dt/I ≲ 2,
and a biped7 foot has I = 4.9e-5 kg·m² about its ankle, so kd ≤ 0.098 N·m·s/rad at 1 ms and
≤ 0.196 at 0.5 ms. A zero slop leaves the resting feet chattering (joint speeds of 0.14–0.27
rad/s after 3 s, against 2e-11 rad/s with 0.1 mm). On the tap dancer the step matters too: its
tracked motion (``pipeline.sim.tracking``, 15 gain pairs, 10 cycles) keeps rocking in 15 of 15
runs at 0.5 ms and 13 of 15 at 1 ms. A 3 s biped run at 0.5 ms takes about 0.9 s of wall time.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import pybullet as p
import pybullet_data

from pipeline.contact.kinds import kind as contact_kind
from pipeline.native_output import native_stdout_silenced
from pipeline.robots.description import RobotDescriptionError
from pipeline.robots.multibody import Multibody, load_multibody

ENGINE = "pybullet"
GRAVITY_M_S2 = 9.81
PHYSICS_STEP_S = 1.0 / 2000.0
"""The physics step the biped measurements chose [s] (see the module docstring)."""
FLOOR_LINK = -1
_LINK_A, _DISTANCE, _NORMAL_FORCE = 3, 8, 9   # fields of a getContactPoints() row
_FRICTION_1, _DIR_1, _FRICTION_2, _DIR_2 = 10, 11, 12, 13


@dataclass(frozen=True)
class WorldSettings:
    """One PyBullet world's numbers.

    Attributes:
        physics_step_s: fixed physics step [s].
        solver_iterations: PyBullet's constraint-solver iterations per step.
        restitution: floor and link restitution (0: inelastic touchdowns).
        contact_slop_m: penetration PyBullet allows before it pushes back [m] (module docstring:
            0 leaves resting contacts chattering; 0.1 mm lets a body placed exactly on the floor
            sink 0.1 mm, about 5 ms of free fall, then rest).
        pitch_limit_rad: |base pitch| beyond which the body counts as fallen [rad] (planar base).
        friction_mu: the floor's μ; None: the description's ``[floor] friction_mu``.
        contact_kinds: contact name → kind, overriding the description's kinds (a heel used as a
            ``roller``, say); unnamed contacts keep theirs.
    """

    physics_step_s: float = PHYSICS_STEP_S
    solver_iterations: int = 100
    restitution: float = 0.0
    contact_slop_m: float = 1e-4
    pitch_limit_rad: float = 0.8
    friction_mu: float | None = None
    contact_kinds: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        checks = [("physics_step_s", 0.0 < self.physics_step_s <= 0.02, "in (0, 0.02] s"),
                  ("solver_iterations", self.solver_iterations >= 1, "≥ 1"),
                  ("restitution", 0.0 <= self.restitution <= 1.0, "in [0, 1]"),
                  ("contact_slop_m", self.contact_slop_m >= 0.0, "≥ 0 m"),
                  ("pitch_limit_rad", 0.0 < self.pitch_limit_rad < math.pi, "in (0, π) rad"),
                  ("friction_mu", self.friction_mu is None or self.friction_mu >= 0.0, "≥ 0 or None")]
        for key, ok, rule in checks:
            if not ok:
                raise ValueError(f"WorldSettings.{key} = {getattr(self, key)!r}: must be {rule}")
        for k in self.contact_kinds.values():
            contact_kind(k)  # an unknown kind lists the valid ones


@dataclass(frozen=True)
class ContactReading:
    """The floor contacts at one instant.

    Attributes:
        normal_force_n: (C,) floor normal force on each contact point, description order [N].
        tangential_force_n: (C,) world-x friction force of the floor on each contact point [N]
            (opposing its sliding: negative while it slides towards +x).
        penetration_m: deepest penetration of any robot link into the floor (≥ 0) [m].
        other_links: names of the non-contact links touching the floor (signed distance ≤ 0).
    """

    normal_force_n: np.ndarray
    tangential_force_n: np.ndarray
    penetration_m: float
    other_links: tuple[str, ...]


@dataclass(frozen=True)
class BulletRun:
    """A closed-loop run in a ``BulletWorld``: n logged samples, each the state at the start of a
    physics step, the command applied over it and the contacts then.

    Attributes:
        robot: robot name; contact_names: (C,) the description's contact points.
        physics_step_s: the world's step [s].
        t_s: (n,) [s]; q: (n, nq) [m, rad]; v: (n, nv) [m/s, rad/s] (Pinocchio order).
        u: (n, nu) applied motor commands after clipping [N·m or N] (NaN on a fall's sample).
        normal_force_n: (n, C) floor normal force per contact point [N].
        max_penetration_m: deepest floor penetration over the run [m].
        fell: whether the run stopped early; fall_time_s: when [s] (NaN if not); fall_reason: why.
        duration_s: the time simulated [s] (the fall time when it fell).
    """

    robot: str
    contact_names: tuple[str, ...]
    physics_step_s: float
    t_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    normal_force_n: np.ndarray
    max_penetration_m: float
    fell: bool
    fall_time_s: float
    fall_reason: str
    duration_s: float


class BulletWorld:
    """A PyBullet DIRECT client holding the floor and one robot (see the module docstring).

    Attributes:
        multibody: the robot's Pinocchio model and description.
        settings: the world's numbers; friction_mu: the floor's μ in use.
        joint_index: (nv,) PyBullet joint index of each Pinocchio velocity coordinate.
        contact_link: {contact name: PyBullet link index}; contact_kinds: {contact name: kind}.
        link_names: {PyBullet link index: link name} (−1: the root link).

    Use as a context manager, or call ``close()``.
    """

    def __init__(self, robot: str | Multibody, settings: WorldSettings | None = None):
        self.multibody = load_multibody(robot) if isinstance(robot, str) else robot
        self.settings = settings or WorldSettings()
        desc = self.multibody.description
        mu = self.settings.friction_mu
        self.friction_mu = desc.friction_mu if mu is None else mu
        unknown = set(self.settings.contact_kinds) - set(desc.contact_names)
        if unknown:
            desc.contact(min(unknown))  # raises, listing the valid contact names
        self.contact_kinds = {c.name: self.settings.contact_kinds.get(c.name, c.kind)
                              for c in desc.contacts}
        self._data = self.multibody.new_data()
        self.client = p.connect(p.DIRECT)
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    # -- construction -----------------------------------------------------------------------
    def _build(self) -> None:
        c, s, mb = self.client, self.settings, self.multibody
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0.0, 0.0, -GRAVITY_M_S2, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=s.physics_step_s,
                                    numSolverIterations=s.solver_iterations,
                                    contactSlop=s.contact_slop_m,
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        self.plane = p.loadURDF(pybullet_data.getDataPath() + "/plane.urdf", physicsClientId=c)
        # Without URDF_USE_INERTIA_FROM_FILE PyBullet recomputes inertias from the collision shapes.
        with native_stdout_silenced():
            self.body = p.loadURDF(str(mb.description.urdf), useFixedBase=True,
                                   flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        n = p.getNumJoints(self.body, physicsClientId=c)
        infos = [p.getJointInfo(self.body, j, physicsClientId=c) for j in range(n)]
        by_joint = {info[1].decode(): j for j, info in enumerate(infos)}
        by_link = {info[12].decode(): j for j, info in enumerate(infos)}
        root = p.getBodyInfo(self.body, physicsClientId=c)[0].decode()
        by_link[root] = -1
        self.link_names = {-1: root, **{j: infos[j][12].decode() for j in range(n)}}
        missing = [name for name in mb.joint_names if name not in by_joint]
        if missing:
            raise RobotDescriptionError(mb.description.urdf, "PyBullet joints",
                                        f"PyBullet has no joint {missing[0]!r}")
        self.joint_index = tuple(by_joint[name] for name in mb.joint_names)
        self._motor_joints = tuple(self.joint_index[i] for i in mb.motor_index)
        self.contact_link = {}
        for cp in mb.description.contacts:
            link = by_link.get(cp.frame, by_joint.get(cp.frame))
            where = f"[contacts.{cp.name}] frame"
            if link is None:
                raise RobotDescriptionError(mb.description.file, where, f"{cp.frame!r} is neither a "
                                            "link nor a joint PyBullet knows")
            if not p.getCollisionShapeData(self.body, link, physicsClientId=c):
                raise RobotDescriptionError(mb.description.file, where, f"link {self.link_names[link]!r} "
                                            "has no collision shape: PyBullet cannot touch the floor with it")
            self.contact_link[cp.name] = link
        friction = {}
        for name, link in self.contact_link.items():
            mu = 0.0 if self.contact_kinds[name] == "roller" else self.friction_mu
            if friction.setdefault(link, mu) != mu:
                raise RobotDescriptionError(mb.description.file, f"[contacts.{name}]",
                                            f"link {self.link_names[link]!r} carries contacts of "
                                            "kinds with different friction")
        common = {"restitution": s.restitution, "rollingFriction": 0.0, "spinningFriction": 0.0,
                  "physicsClientId": c}
        p.changeDynamics(self.plane, FLOOR_LINK, lateralFriction=1.0, **common)
        for link in range(-1, n):
            p.changeDynamics(self.body, link, lateralFriction=friction.get(link, self.friction_mu),
                             linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, **common)
        for j in range(n):
            p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, force=0.0, physicsClientId=c)
        self._contact_of_link = {link: i for i, link in enumerate(self.contact_link.values())}
        self._applied = np.zeros(mb.nu)

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if getattr(self, "client", None) is not None:
            p.disconnect(physicsClientId=self.client)
            self.client = None

    def __enter__(self) -> BulletWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- state ------------------------------------------------------------------------------
    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the robot at q [m, rad], v [m/s, rad/s] (Pinocchio order), its contacts detected
        there: PyBullet otherwise reports the last step's contacts until the next step, so a world
        reused after a fall would read the fall's contacts at the new start."""
        for i, j in enumerate(self.joint_index):
            p.resetJointState(self.body, j, float(q[i]), float(v[i]), physicsClientId=self.client)
        p.performCollisionDetection(physicsClientId=self.client)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) in Pinocchio's order [m, rad], [m/s, rad/s]."""
        states = p.getJointStates(self.body, self.joint_index, physicsClientId=self.client)
        return (np.array([st[0] for st in states]), np.array([st[1] for st in states]))

    @property
    def base_link(self) -> int | None:
        """PyBullet index of the base link (the child of the planar base's pitch joint: the body
        the base's x, z and pitch move); None for a fixed base."""
        mb = self.multibody
        return self.joint_index[mb.base_index[2]] if mb.base_index else None

    def link_index(self, name: str) -> int:
        """PyBullet index of the link called ``name`` (−1: the root link); an unknown name lists
        the valid ones."""
        for link, n in self.link_names.items():
            if n == name:
                return link
        raise ValueError(f"{self.multibody.name}: no link {name!r}; links: "
                         + ", ".join(sorted(self.link_names.values())))

    def lateral_friction(self, contact: str) -> float:
        """The lateral friction coefficient PyBullet holds for a contact point's link."""
        return float(p.getDynamicsInfo(self.body, self.contact_link[contact],
                                       physicsClientId=self.client)[1])

    @property
    def floor_friction(self) -> float:
        """The plane's lateral friction coefficient (1: a link's own coefficient is the product)."""
        return float(p.getDynamicsInfo(self.plane, FLOOR_LINK, physicsClientId=self.client)[1])

    def link_position(self, link: int) -> np.ndarray:
        """World position [m] of a PyBullet link's URDF frame (−1: the root link)."""
        if link == -1:
            return np.array(p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)[0])
        return np.array(p.getLinkState(self.body, link, computeForwardKinematics=True,
                                       physicsClientId=self.client)[4])

    def link_orientation(self, link: int) -> np.ndarray:
        """World orientation of a PyBullet link's URDF frame, quaternion (x, y, z, w)."""
        if link == -1:
            return np.array(p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)[1])
        return np.array(p.getLinkState(self.body, link, computeForwardKinematics=True,
                                       physicsClientId=self.client)[5])

    def contacts(self) -> ContactReading:
        """The robot's floor contacts now (only touching or penetrating points count as touching;
        PyBullet also reports points within its contact margin)."""
        names = self.multibody.description.contact_names
        fn, ft = np.zeros(len(names)), np.zeros(len(names))
        depth, other = 0.0, set()
        for row in p.getContactPoints(self.body, self.plane, physicsClientId=self.client):
            link, dist = row[_LINK_A], row[_DISTANCE]
            depth = max(depth, -dist)
            i = self._contact_of_link.get(link)
            if i is None:
                if dist <= 0.0:
                    other.add(self.link_names[link])
                continue
            fn[i] += row[_NORMAL_FORCE]
            # PyBullet reports the friction along its directions as acting on the floor (body B)
            ft[i] -= row[_FRICTION_1] * row[_DIR_1][0] + row[_FRICTION_2] * row[_DIR_2][0]
        return ContactReading(fn, ft, depth, tuple(sorted(other)))

    def fall_reason(self, q: np.ndarray, v: np.ndarray, reading: ContactReading) -> str:
        """Why the state counts as a fall ("" when it does not): not finite, base pitch past the
        limit, or a non-contact link on the floor."""
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            return f"state not finite (q = {q}, v = {v})"
        base = self.multibody.base_index
        if base:
            pitch = float(q[base[2]])
            if abs(pitch) > self.settings.pitch_limit_rad:
                return (f"base pitch |{self.multibody.joint_names[base[2]]}| = {abs(pitch):.3f} rad "
                        f"past {self.settings.pitch_limit_rad} rad")
        if reading.other_links:
            return "link " + ", ".join(reading.other_links) + " touched the floor"
        return ""

    # -- stepping ---------------------------------------------------------------------------
    def clip(self, u: np.ndarray) -> np.ndarray:
        """u clipped at the motors' limits ±torque_limit [N·m or N]."""
        lim = self.multibody.torque_limit
        return np.clip(np.asarray(u, dtype=float), -lim, lim)

    def step(self, u: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
        """One physics step with the motors at clip(u) and the damping −D v (v: the current
        velocity, read when not given); returns the applied (clipped) u."""
        mb = self.multibody
        if v is None:
            v = self.state()[1]
        applied = self.clip(u)
        tau = mb.S @ applied - mb.damping * v
        p.setJointMotorControlArray(self.body, self.joint_index, p.TORQUE_CONTROL,
                                    forces=tau.tolist(), physicsClientId=self.client)
        p.stepSimulation(physicsClientId=self.client)
        return applied

    # -- placement --------------------------------------------------------------------------
    def contact_heights(self, q: np.ndarray) -> np.ndarray:
        """(C,) world z [m] of each contact frame at q, by Pinocchio's kinematics."""
        mb = self.multibody
        pin.framesForwardKinematics(mb.model, self._data, np.asarray(q, dtype=float))
        return np.array([self._data.oMf[f].translation[2] for f in mb.contact_frame.values()])

    def on_floor(self, q: np.ndarray) -> np.ndarray:
        """q with the base's z slide moved so that the lowest contact frame is at z = 0 [m]
        (unchanged for a fixed base or a robot without contacts)."""
        q = np.array(q, dtype=float)
        mb = self.multibody
        if mb.base_index and mb.contact_frame:
            q[mb.base_index[1]] -= self.contact_heights(q).min()
        return q

    def rest_configuration(self) -> np.ndarray:
        """The zero configuration clipped into the joint limits, placed on the floor (the 7-link
        biped: straight legs, both feet flat; the tap dancer: upright on both feet)."""
        mb = self.multibody
        return self.on_floor(np.clip(np.zeros(mb.nq), mb.lower, mb.upper))


Controller = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""u = controller(t [s], q, v): motor commands (nu,) [N·m or N], called every physics step."""


StepHook = Callable[["BulletWorld", int, float], None]
"""hook(world, n, t [s]): called just before physics step n (at run time t = n·physics_step_s) is
taken, after the controller; what it applies to the world (``p.applyExternalForce``) acts over
that one step (``pipeline.sim.core_disturbances``: a push)."""


def simulate(world: BulletWorld, controller: Controller, q0: np.ndarray, v0: np.ndarray,
             duration_s: float, *, log_every: int = 1, before_step: StepHook | None = None) -> BulletRun:
    """Run ``controller`` in ``world`` from (q0, v0) for ``duration_s`` [s] (rounded to whole
    physics steps), or until a fall.

    Every physics step: read q, v and the contacts, check for a fall, call the controller at
    t = n·physics_step_s, clip, call ``before_step`` (if given), apply with the damping, step.
    Samples are logged every ``log_every`` steps, and the fall's state as the last one.
    """
    if log_every < 1:
        raise ValueError(f"log_every = {log_every}: must be ≥ 1")
    mb = world.multibody
    dt = world.settings.physics_step_s
    n_steps = round(duration_s / dt)
    n_log = n_steps // log_every + 2
    ts = np.full(n_log, np.nan)
    qs, vs = np.full((n_log, mb.nq), np.nan), np.full((n_log, mb.nv), np.nan)
    us = np.full((n_log, mb.nu), np.nan)
    fs = np.zeros((n_log, len(mb.description.contacts)))
    world.set_state(q0, v0)
    logged, reason, depth, t = 0, "", 0.0, 0.0
    for n in range(n_steps + 1):
        t = n * dt
        q, v = world.state()
        reading = world.contacts()
        depth = max(depth, reading.penetration_m)
        reason = world.fall_reason(q, v, reading)
        u = None
        if not reason and n < n_steps:
            raw = np.asarray(controller(t, q, v), dtype=float)
            if raw.shape != (mb.nu,) or not np.all(np.isfinite(raw)):
                reason = f"controller returned {raw} at t = {t:.4f} s"
            else:
                u = world.clip(raw)
        if reason or n % log_every == 0 or n == n_steps:
            ts[logged], qs[logged], vs[logged] = t, q, v
            us[logged] = np.nan if u is None else u
            fs[logged] = reading.normal_force_n
            logged += 1
        if reason or n == n_steps:
            break
        if before_step is not None:
            before_step(world, n, t)
        world.step(u, v)
    fell = bool(reason)
    return BulletRun(robot=mb.name, contact_names=mb.description.contact_names, physics_step_s=dt,
                     t_s=ts[:logged], q=qs[:logged], v=vs[:logged], u=us[:logged],
                     normal_force_n=fs[:logged], max_penetration_m=depth, fell=fell,
                     fall_time_s=t if fell else float("nan"), fall_reason=reason, duration_s=t)
