"""Stance dynamics of a planar pivot body: one foot pinned on the floor.

With foot s pinned at its floor point p_s, the full configuration is a function of the minimal
coordinates θ = (θ1, θ2):

    q(θ) = (p_s − g(θ1), θ1, θ2),   g(θ1) = R_y(θ1) r_s  (the foot's offset from the base, world x–z)

so v = Ψ θ̇ and a = Ψ θ̈ + Ψ̇ θ̇ with Ψ = ∂q/∂θ. The full equations of motion, base rows included,

    e = M(q) a + h(q, v) + D v − Sᵀ τ − J_s(q)ᵀ λ = 0          (4 rows: x, z, tilt, head)

hold with λ = (λ_t, λ_n) the floor force on the stance foot (world x and z). ``residual`` evaluates
e and its exact Jacobian with respect to (θ, θ̇, θ̈, τ, λ) from Pinocchio's RNEA derivatives and the
closed-form derivatives of g (for a rotation in the plane, g'' = −g). ``forward`` solves e = 0 for
(θ̈, λ) given (θ, θ̇, τ) — the constrained forward dynamics — and its derivatives by the implicit
function theorem.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.robots.model import RobotModel


def _rot(phi: float, r: np.ndarray) -> np.ndarray:
    """R_y(φ) r for a point r = (x, z) of the leg frame: (c x + s z, −s x + c z)."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([c * r[0] + s * r[1], -s * r[0] + c * r[1]])


def _rot_d(phi: float, r: np.ndarray) -> np.ndarray:
    """d/dφ of R_y(φ) r."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([-s * r[0] + c * r[1], -c * r[0] - s * r[1]])


def foot_anchor(robot: RobotModel, side: int) -> np.ndarray:
    """Floor point (x, z) [m] where foot ``side`` rests when the body stands upright at the origin."""
    return np.array(robot.foot_local[side], dtype=float)


def pinned_state(robot: RobotModel, side: int, theta, theta_dot=None, theta_ddot=None):
    """Full (q, v, a) with foot ``side`` pinned at its anchor. Missing rates give None."""
    r = robot.foot_local[side]
    p0 = foot_anchor(robot, side)
    phi = float(theta[0])
    g, gd = _rot(phi, r), _rot_d(phi, r)
    q = np.array([p0[0] - g[0], p0[1] - g[1], theta[0], theta[1]], dtype=float)
    if theta_dot is None:
        return q, None, None
    pd = float(theta_dot[0])
    v = np.array([-gd[0] * pd, -gd[1] * pd, theta_dot[0], theta_dot[1]], dtype=float)
    if theta_ddot is None:
        return q, v, None
    pdd = float(theta_ddot[0])
    # a_xz = −g' φ̈ − g'' φ̇² = −g' φ̈ + g φ̇²
    a = np.array([-gd[0] * pdd + g[0] * pd * pd, -gd[1] * pdd + g[1] * pd * pd,
                  theta_ddot[0], theta_ddot[1]], dtype=float)
    return q, v, a


def psi(robot: RobotModel, side: int, phi: float) -> np.ndarray:
    """Ψ = ∂q/∂θ (4×2) for foot ``side`` pinned."""
    gd = _rot_d(phi, robot.foot_local[side])
    return np.array([[-gd[0], 0.0], [-gd[1], 0.0], [1.0, 0.0], [0.0, 1.0]])


def foot_jacobian(robot: RobotModel, side: int, phi: float) -> np.ndarray:
    """J_s (2×4): world (x, z) velocity of foot ``side``'s contact point per generalised velocity."""
    gd = _rot_d(phi, robot.foot_local[side])
    return np.array([[1.0, 0.0, gd[0], 0.0], [0.0, 1.0, gd[1], 0.0]])


def symmetric_mass(data: pin.Data) -> np.ndarray:
    """The full joint-space inertia from ``data.M`` (Pinocchio fills its upper triangle)."""
    m = np.triu(data.M)
    return m + np.triu(m, 1).T


@dataclass(frozen=True)
class StanceResidual:
    """e and its Jacobian blocks at one sample (shapes: e (4,), d_theta (4,2), d_theta_dot (4,2),
    d_theta_ddot (4,2), d_tau (4,), d_lambda (4,2)). Units: e [N or N·m]."""

    e: np.ndarray
    d_theta: np.ndarray
    d_theta_dot: np.ndarray
    d_theta_ddot: np.ndarray
    d_tau: np.ndarray
    d_lambda: np.ndarray


def residual(robot: RobotModel, data: pin.Data, side: int, theta, theta_dot, theta_ddot,
             tau: float, lam, jacobian: bool = True) -> StanceResidual | np.ndarray:
    """Full equation-of-motion residual e (see the module docstring) and, if asked, its Jacobian.

    Calls ``pin.computeRNEADerivatives`` (which also evaluates RNEA into ``data.tau`` and the
    inertia into ``data.M``).
    """
    model = robot.model
    r = robot.foot_local[side]
    q, v, a = pinned_state(robot, side, theta, theta_dot, theta_ddot)
    lam = np.asarray(lam, dtype=float)
    phi, pd, pdd = float(theta[0]), float(theta_dot[0]), float(theta_ddot[0])
    g, gd = _rot(phi, r), _rot_d(phi, r)
    jac = foot_jacobian(robot, side, phi)
    if not jacobian:
        tau_rnea = pin.rnea(model, data, q, v, a)
        return tau_rnea + robot.damping * v - robot.actuation * tau - jac.T @ lam
    pin.computeRNEADerivatives(model, data, q, v, a)
    tau_rnea = np.array(data.tau)
    e = tau_rnea + robot.damping * v - robot.actuation * tau - jac.T @ lam
    dq, dv, mass = np.array(data.dtau_dq), np.array(data.dtau_dv), symmetric_mass(data)
    dv = dv + np.diag(robot.damping)
    P = psi(robot, side, phi)
    # ∂v/∂θ and ∂a/∂θ: only through φ = θ1 (columns 0)
    dv_dth = np.zeros((4, 2))
    dv_dth[0:2, 0] = g * pd                       # ∂(−g' φ̇)/∂φ = g φ̇
    da_dth = np.zeros((4, 2))
    da_dth[0:2, 0] = g * pdd + gd * pd * pd       # ∂(−g' φ̈ + g φ̇²)/∂φ
    da_dthd = np.zeros((4, 2))
    da_dthd[0:2, 0] = 2.0 * g * pd
    # ∂(Jᵀλ)/∂φ: only the tilt row, (g''·λ) = −g·λ
    djtl = np.zeros((4, 2))
    djtl[2, 0] = -(g @ lam)
    d_theta = dq @ P + dv @ dv_dth + mass @ da_dth - djtl
    d_theta_dot = dv @ P + mass @ da_dthd
    d_theta_ddot = mass @ P
    return StanceResidual(e=e, d_theta=d_theta, d_theta_dot=d_theta_dot, d_theta_ddot=d_theta_ddot,
                          d_tau=-robot.actuation.copy(), d_lambda=-jac.T)


@dataclass(frozen=True)
class StanceForward:
    """Constrained forward dynamics at one state: θ̈ (2,) [rad/s²], λ (2,) [N], and, if asked, the
    derivatives of (θ̈, λ) stacked (4,) with respect to θ (4×2), θ̇ (4×2) and τ (4,)."""

    theta_ddot: np.ndarray
    lam: np.ndarray
    d_theta: np.ndarray | None = None
    d_theta_dot: np.ndarray | None = None
    d_tau: np.ndarray | None = None


def forward(robot: RobotModel, data: pin.Data, side: int, theta, theta_dot, tau: float,
            derivatives: bool = False) -> StanceForward:
    """Solve e(θ, θ̇, θ̈, τ, λ) = 0 for θ̈ and λ (e is affine in both)."""
    model = robot.model
    phi = float(theta[0])
    q, v, a0 = pinned_state(robot, side, theta, theta_dot, np.zeros(2))
    bias = pin.rnea(model, data, q, v, a0) + robot.damping * v - robot.actuation * tau
    pin.crba(model, data, q)
    mass = symmetric_mass(data)
    kkt = np.hstack([mass @ psi(robot, side, phi), -foot_jacobian(robot, side, phi).T])  # (4, 4)
    sol = np.linalg.solve(kkt, -bias)
    thdd, lam = sol[:2], sol[2:]
    if not derivatives:
        return StanceForward(theta_ddot=thdd, lam=lam)
    res = residual(robot, data, side, theta, theta_dot, thdd, tau, lam, jacobian=True)
    kkt = np.hstack([res.d_theta_ddot, res.d_lambda])
    inv = np.linalg.inv(kkt)
    return StanceForward(theta_ddot=thdd, lam=lam, d_theta=-inv @ res.d_theta,
                         d_theta_dot=-inv @ res.d_theta_dot, d_tau=-inv @ res.d_tau)
