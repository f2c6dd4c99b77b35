"""What a horizontal push gives a planar body standing on one point, against what tipping over that
point costs: the figures that say whether a push target is within reach of the body.

The push: an impulse P [N·s] along world x on the centre of mass of the base's body (the pitch
joint's body: the base link with the links fixed to it, as Pinocchio merges them), the stance
point held (the floor's impulsive reaction Λ): M (v⁺ − v) = J_pᵀ (P, 0, 0) + J_cᵀ Λ, J_c v⁺ = 0,
with J_p the push point's and J_c the held rows' Jacobians (``ModeRows``). It adds
ΔT = ½ v⁺ᵀ M v⁺ − ½ vᵀ M v of kinetic energy [J].

The barrier: the potential energy that raises the centre of mass c over the stance point p when
the whole body turns rigidly about p, m g (|c − p| − (c_z − p_z)) in the x–z plane [J]. Without
a motor doing negative work, a body that holds more kinetic energy than that in its rocking
tips over; the tap dancer's one motor, the head, turns against the body with an internal torque
and does not change the angular momentum about the stance point.

"Outward" is the push from the centre of mass towards the stance point (towards tipping over it);
"inward" the other way, towards the other foot, where a touchdown's impact takes energy out.

Measured on ``tapdance-small``'s orbit at mid-stance (knot 50, the right foot; 3.3 kg): kinetic
energy 0.50 mJ, barrier 3.26 mJ; an outward push adds 2.29 mJ at 0.1 N·s, 3.69 mJ at 0.133 N·s
and 7.52 mJ at 0.2 N·s; an inward one 0.65, 1.51 and 4.24 mJ (``benchmarks/push_energy.py``). The
field recovers more than that barrier's worth: in PyBullet, pushed outward at its own mid-stance,
0.211 N·s (8.0 mJ against a barrier of 2.66 mJ there) — its head does negative work on the rocking.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from pipeline.dynamics.mode_rows import X, Z, ModeRows
from pipeline.robots.multibody import Multibody

GRAVITY_M_S2 = 9.81


def base_body_joint(mb: Multibody) -> int:
    """The Pinocchio joint id of the base's pitch joint (its body is the one pushed)."""
    if not mb.base_index:
        raise ValueError(f"{mb.name}: a fixed base has no base body to push")
    pitch = mb.base_index[2]
    return next(j for j in range(1, mb.model.njoints) if mb.model.idx_vs[j] == pitch)


def push_point_jacobian(mb: Multibody, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """(3, nv) world-aligned Jacobian of the base body's centre of mass at q."""
    j = base_body_joint(mb)
    pin.computeJointJacobians(mb.model, data, q)
    J = pin.getJointJacobian(mb.model, data, j, pin.LOCAL_WORLD_ALIGNED)
    r = data.oMi[j].rotation @ mb.model.inertias[j].lever          # joint origin → the body's centre of mass
    return J[:3] - pin.skew(r) @ J[3:]


def _mass_and_push_jacobian(mb: Multibody, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M (nv, nv) both triangles, J_p (3, nv) the push point's) at q."""
    data = mb.new_data()
    Jp = push_point_jacobian(mb, data, q)
    M = pin.crba(mb.model, data, q)
    return np.triu(M) + np.triu(M, 1).T, Jp


def _added_j(M: np.ndarray, Jp: np.ndarray, rows: ModeRows, mode: int, q: np.ndarray, v: np.ndarray,
             impulse_ns: float) -> float:
    free = v + np.linalg.solve(M, Jp.T @ np.array([impulse_ns, 0.0, 0.0]))
    v_plus = rows.project(q, free, mode)
    return float(0.5 * v_plus @ M @ v_plus - 0.5 * v @ M @ v)


def kinetic_energy_added_j(mb: Multibody, rows: ModeRows, mode: int, q: np.ndarray, v: np.ndarray,
                           impulse_ns: float) -> float:
    """ΔT [J] of an impulse along world x on the base body's centre of mass at (q, v), ``mode``'s
    held rows kept (module docstring)."""
    q, v = np.asarray(q, float), np.asarray(v, float)
    M, Jp = _mass_and_push_jacobian(mb, q)
    return _added_j(M, Jp, rows, mode, q, v, impulse_ns)


def tipping_barrier_j(mb: Multibody, q: np.ndarray, frame: int) -> tuple[float, float]:
    """(barrier [J], outward sign ±1 along x) over the stance point ``frame`` at q (module
    docstring)."""
    data = mb.new_data()
    q = np.asarray(q, float)
    c = pin.centerOfMass(mb.model, data, q)
    pin.framesForwardKinematics(mb.model, data, q)
    p = data.oMf[frame].translation
    dx, dz = float(c[X] - p[X]), float(c[Z] - p[Z])
    mass = float(pin.computeTotalMass(mb.model))
    return mass * GRAVITY_M_S2 * (float(np.hypot(dx, dz)) - dz), (1.0 if p[X] >= c[X] else -1.0)


@dataclass(frozen=True)
class PushEnergy:
    """At one state standing on one point (``contact``; ``knot`` of the motion, −1 a run's state):
    ``kinetic_mj`` its kinetic energy [mJ], ``barrier_mj`` the tipping barrier [mJ], ``outward``
    ±1 (the x sign towards tipping), ``impulses_ns`` (n,) [N·s] and the kinetic energy they add
    pushed outward and inward (``added_outward_mj``, ``added_inward_mj``, (n,) [mJ])."""

    knot: int
    contact: str
    kinetic_mj: float
    barrier_mj: float
    outward: float
    impulses_ns: np.ndarray
    added_outward_mj: np.ndarray
    added_inward_mj: np.ndarray

    def outward_reach_ns(self) -> float:
        """The smallest of ``impulses_ns`` whose outward push leaves more kinetic energy than the
        barrier (NaN: none does)."""
        over = self.kinetic_mj + self.added_outward_mj > self.barrier_mj
        return float(self.impulses_ns[np.argmax(over)]) if over.any() else float("nan")

    def added_mj(self, impulse_ns: float) -> float:
        """The kinetic energy [mJ] a push of signed ``impulse_ns`` (one of ``impulses_ns`` in size)
        adds."""
        k = int(np.argmin(np.abs(self.impulses_ns - abs(impulse_ns))))
        return float((self.added_outward_mj if impulse_ns * self.outward > 0 else self.added_inward_mj)[k])


def push_energy(mb: Multibody, contact: str, q: np.ndarray, v: np.ndarray, impulses_ns,
                knot: int = -1) -> PushEnergy:
    """The figures of ``PushEnergy`` at (q, v) standing on ``contact`` alone, held as a sticking
    point (its kind in the description must be "point")."""
    kind = mb.description.contact(contact).kind
    if kind != "point":
        raise ValueError(f"{mb.name}: contact {contact!r} is a {kind}: the tipping barrier needs a sticking point")
    mode = SimpleNamespace(name=f"on {contact}", contacts=(contact,), kinds=("point",))
    rows = ModeRows(mb, (contact,), (mode,))
    q, v = np.asarray(q, float), np.asarray(v, float)
    barrier, outward = tipping_barrier_j(mb, q, rows.frames[0])
    M, Jp = _mass_and_push_jacobian(mb, q)          # once for every impulse
    kinetic = 0.5 * float(v @ M @ v)
    imp = np.asarray(impulses_ns, float)
    out = np.array([_added_j(M, Jp, rows, 0, q, v, outward * p) for p in imp])
    inn = np.array([_added_j(M, Jp, rows, 0, q, v, -outward * p) for p in imp])
    return PushEnergy(int(knot), contact, 1e3 * kinetic, 1e3 * barrier, outward, imp, 1e3 * out, 1e3 * inn)


def standing_contact(mb: Multibody, contacts) -> str | None:
    """The one contact of ``contacts`` when there is exactly one and it is a sticking point, else
    None (a double support, a flight, a roller: no single point to tip over)."""
    contacts = tuple(contacts)
    if len(contacts) == 1 and mb.description.contact(contacts[0]).kind == "point":
        return contacts[0]
    return None
