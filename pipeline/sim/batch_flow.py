"""The stance flow of a pinned two-body planar robot, evaluated for many states at once.

With one foot pinned, a leg (rotating by θ1 about the foot) carrying a head (rotating by θ2
relative to the leg) obeys, in the minimal coordinates θ = (θ1, θ2),

    M(θ2) θ̈ + c(θ2, θ̇) + ∂V/∂θ + D θ̇ = S u,
    M(θ2) = [[a0 + a1 cos θ2 + a2 sin θ2, b0 + b1 cos θ2 + b2 sin θ2], [·, d0]],
    c = (M11' θ̇1 θ̇2 + M12' θ̇2², −½ M11' θ̇1²)   (Christoffel symbols of M; ' = d/dθ2),
    V(θ) = e0 + e1 cos θ1 + e2 sin θ1 + e3 cos(θ1 + θ2) + e4 sin(θ1 + θ2),

and the floor force on the stance foot is λ = m (p̈_c − g), with the centre of mass
p_c = R(θ1) k1 + R(θ1 + θ2) k2 about the foot. Every coefficient (a, b, d, e, k, D, S, m) is read
from the Pinocchio model — the mass matrix by CRBA, the potential energy and the centre of mass at a
few configurations — and the result is checked against the reference flow (``flow.flow``) on
seeded states before use: a body this form does not describe is refused with the error measured.

One evaluation costs a few dozen numpy operations for any number of states, where the reference
flow costs one Pinocchio call set per state: the sweeps of hundreds of closed-loop trials run on it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.robots import stance
from pipeline.robots.model import LEFT, RIGHT, RobotModel
from pipeline.sim import flow

CHECK_TOLERANCE = 1e-7
"""Largest accepted |θ̈ − θ̈_ref| [rad/s²] and |λ − λ_ref| [N] on the seeded check states."""


@dataclass(frozen=True)
class SideCoefficients:
    """The coefficients of one stance (module docstring): a (3,), b (3,) [kg·m²], d0 [kg·m²],
    e (5,) [J], k1 (2,), k2 (2,) [m] (leg frame x, z about the foot), damping (2, 2) [N·m·s/rad],
    actuation (2,), mass_kg, gravity (2,) [m/s²] (world x, z)."""

    a: np.ndarray
    b: np.ndarray
    d0: float
    e: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    damping: np.ndarray
    actuation: np.ndarray
    mass_kg: float
    gravity: np.ndarray


def _identify(robot: RobotModel, side: int) -> SideCoefficients:
    model = robot.model
    data = model.createData()
    anchor = stance.foot_anchor(robot, side)

    def reduced_mass(th2: float) -> np.ndarray:
        q, _, _ = stance.pinned_state(robot, side, np.array([0.0, th2]))
        pin.crba(model, data, q)
        ps = stance.psi(robot, side, 0.0)
        return ps.T @ stance.symmetric_mass(data) @ ps

    basis = np.array([[1.0, np.cos(t), np.sin(t)] for t in (0.0, 0.5 * np.pi, np.pi)])
    masses = [reduced_mass(t) for t in (0.0, 0.5 * np.pi, np.pi)]
    a = np.linalg.solve(basis, [m[0, 0] for m in masses])
    b = np.linalg.solve(basis, [m[0, 1] for m in masses])
    d0 = float(masses[0][1, 1])

    rng = np.random.default_rng(0)
    th = rng.uniform(-1.0, 1.0, (12, 2))
    rows, energy, coms = [], [], []
    for t1, t2 in th:
        q, _, _ = stance.pinned_state(robot, side, np.array([t1, t2]))
        energy.append(pin.computePotentialEnergy(model, data, q))
        com = pin.centerOfMass(model, data, q)
        coms.append(np.array([com[0], com[2]]) - anchor)
        rows.append([1.0, np.cos(t1), np.sin(t1), np.cos(t1 + t2), np.sin(t1 + t2)])
    e = np.linalg.lstsq(np.array(rows), np.array(energy), rcond=None)[0]
    # p_c = R(θ1) k1 + R(θ1 + θ2) k2: linear in (k1, k2)
    lhs, rhs = [], []
    for (t1, t2), pc in zip(th, coms):
        for comp in range(2):
            row = np.zeros(4)
            for j, phi in enumerate((t1, t1 + t2)):
                c, s = np.cos(phi), np.sin(phi)
                row[2 * j:2 * j + 2] = (c, s) if comp == 0 else (-s, c)
            lhs.append(row), rhs.append(pc[comp])
    k = np.linalg.lstsq(np.array(lhs), np.array(rhs), rcond=None)[0]
    ps = stance.psi(robot, side, 0.0)
    return SideCoefficients(a=a, b=b, d0=d0, e=e, k1=k[:2], k2=k[2:],
                            damping=ps.T @ np.diag(robot.damping) @ ps,
                            actuation=ps.T @ robot.actuation,
                            mass_kg=float(sum(i.mass for i in model.inertias)),
                            gravity=np.array([model.gravity.linear[0], model.gravity.linear[2]]))


@dataclass(frozen=True)
class BatchEval:
    """For n states: f (n, 4) = (θ̇, θ̈) and the floor force λ (n, 2) = (tangential, normal) [N]."""

    f: np.ndarray
    lam: np.ndarray


class BatchFlow:
    """ẋ = f(x, u) and λ for arrays of states in either stance (``evaluate``, ``rk4``)."""

    def __init__(self, robot: RobotModel, check_states: int = 40):
        self.robot_name = robot.name
        self.sides = {RIGHT: _identify(robot, RIGHT), LEFT: _identify(robot, LEFT)}
        co = (self.sides[RIGHT], self.sides[LEFT])   # row 0: right stance, row 1: left
        # per-stance coefficient rows, gathered per state by ``_gather``
        self._table = np.array([[c.a[0], c.a[1], c.a[2], c.b[0], c.b[1], c.b[2], c.d0,
                                 c.e[1], c.e[2], c.e[3], c.e[4],
                                 c.damping[0, 0], c.damping[0, 1], c.damping[1, 0], c.damping[1, 1],
                                 c.actuation[0], c.actuation[1],
                                 c.k1[0], c.k1[1], c.k2[0], c.k2[1]] for c in co])
        self._mass = co[0].mass_kg
        self._gravity = co[0].gravity
        self.worst_error = self._check(robot, check_states)

    def _gather(self, side: np.ndarray) -> np.ndarray:
        """(21, n) coefficient rows of each state's stance."""
        side = np.asarray(side)
        if side.size and np.all(side == side.flat[0]):
            return self._table[0 if side.flat[0] > 0 else 1][:, None]
        return self._table[(side < 0).astype(np.intp)].T

    @staticmethod
    def _accel(c: np.ndarray, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """(θ̈1, θ̈2) (n,) each, for coefficient rows c (21, n or 1)."""
        t1, t2, w1, w2 = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
        c2, s2 = np.cos(t2), np.sin(t2)
        m11 = c[0] + c[1] * c2 + c[2] * s2
        m12 = c[3] + c[4] * c2 + c[5] * s2
        m11p = c[2] * c2 - c[1] * s2
        m12p = c[5] * c2 - c[4] * s2
        p12 = t1 + t2
        g12 = c[10] * np.cos(p12) - c[9] * np.sin(p12)
        g1 = c[8] * np.cos(t1) - c[7] * np.sin(t1) + g12
        r1 = c[15] * u - (m11p * w1 + m12p * w2) * w2 - g1 - c[11] * w1 - c[12] * w2
        r2 = c[16] * u + 0.5 * m11p * w1 * w1 - g12 - c[13] * w1 - c[14] * w2
        det = m11 * c[6] - m12 * m12
        return (c[6] * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    def evaluate(self, side: np.ndarray, x: np.ndarray, u: np.ndarray) -> BatchEval:
        """side (n,) of ±1, x (n, 4) [rad, rad, rad/s, rad/s], u (n,) head torque [N·m]."""
        c = self._gather(side)
        a1, a2 = self._accel(c, x, u)
        t1, w1 = x[:, 0], x[:, 2]
        p12, w12 = t1 + x[:, 1], w1 + x[:, 3]
        # p̈_c = Σ R'(φ) k φ̈ − R(φ) k φ̇², φ = θ1 and θ1 + θ2; R(φ)(x, z) = (c x + s z, −s x + c z)
        acc = np.zeros((x.shape[0], 2))
        for kx, kz, phi, rate, accel in ((c[17], c[18], t1, w1, a1), (c[19], c[20], p12, w12, a1 + a2)):
            co, si = np.cos(phi), np.sin(phi)
            rx, rz = co * kx + si * kz, -si * kx + co * kz
            acc[:, 0] += rz * accel - rx * rate * rate
            acc[:, 1] += -rx * accel - rz * rate * rate
        lam = self._mass * (acc - self._gravity[None, :])
        return BatchEval(f=np.column_stack([x[:, 2], x[:, 3], a1, a2]), lam=lam)

    def normal_force(self, side: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """λ_n (n,) [N]: the stance foot's floor normal force."""
        return self.evaluate(side, x, u).lam[:, 1]

    def _check(self, robot: RobotModel, count: int) -> float:
        """Max deviation from ``flow.flow`` on seeded states; raises when above the tolerance."""
        rng = np.random.default_rng(1)
        data = robot.new_data()
        worst = 0.0
        for s in (RIGHT, LEFT):
            x = np.column_stack([s * rng.uniform(0.0, 0.3, count), rng.uniform(-1.0, 1.0, count),
                                 rng.uniform(-2.0, 2.0, count), rng.uniform(-5.0, 5.0, count)])
            u = rng.uniform(-1.5, 1.5, count)
            got = self.evaluate(np.full(count, s), x, u)
            for i in range(count):
                ref = flow.flow(robot, data, s, x[i], float(u[i]))
                worst = max(worst, float(np.max(np.abs(got.f[i] - ref.f))),
                            float(np.max(np.abs(got.lam[i] - ref.lam))))
        if not worst <= CHECK_TOLERANCE:
            raise ValueError(f"robot {robot.name}: the batched two-body stance flow differs from the "
                             f"reference flow by {worst:.3g} (θ̈ in rad/s², λ in N) on seeded "
                             f"states, above {CHECK_TOLERANCE:g}: this body is not a pinned leg "
                             f"carrying one head")
        return worst

    def rk4(self, side: np.ndarray, x: np.ndarray, u: np.ndarray, h: np.ndarray | float) -> np.ndarray:
        """One RK4 step of length h [s] (scalar or (n,)) with u held: x⁺ (n, 4)."""
        h = np.asarray(h, dtype=float)
        hh = h[:, None] if h.ndim else h
        c = self._gather(side)

        def f(z: np.ndarray) -> np.ndarray:
            a1, a2 = self._accel(c, z, u)
            return np.column_stack([z[:, 2], z[:, 3], a1, a2])

        k1 = f(x)
        k2 = f(x + 0.5 * hh * k1)
        k3 = f(x + 0.5 * hh * k2)
        k4 = f(x + hh * k3)
        return x + hh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
