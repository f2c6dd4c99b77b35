"""Touchdown as an inelastic impact (rigid, plastic, no slip) and its exact derivatives.

At a switch the swinging foot ``new`` touches the floor. With q pinned by the old stance foot and
pre-impact velocity v⁻ = Ψ_old θ̇⁻, the post-impact velocity v⁺ and the impulse Λ of the new foot solve

    M(q) (v⁺ − v⁻) = J_new(q)ᵀ Λ,      J_new(q) v⁺ = 0,

the old foot leaving the floor. Positions do not jump: θ⁺ = θ⁻. The map θ̇⁺ = P(θ) θ̇⁻ is linear
in the velocity; its derivative in θ uses ∂(M w)/∂q, obtained from RNEA derivatives at zero
velocity with acceleration w (minus the gravity term's).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.robots.model import RobotModel
from pipeline.robots.stance import _rot, foot_jacobian, pinned_state, psi, symmetric_mass


@dataclass(frozen=True)
class Impact:
    """Result of the impact map at one pre-impact state.

    Attributes:
        theta_dot_plus: (2,) post-impact minimal velocity [rad/s].
        v_plus: (4,) full post-impact velocity; impulse_ns: (2,) new foot's impulse (x, z) [N·s].
        old_foot_velocity: (2,) old foot's (x, z) velocity after the impact [m/s] (z ≥ 0: it lifts).
        d_theta, d_theta_dot: (2×2) derivatives of θ̇⁺ w.r.t. θ and θ̇⁻ (None unless asked).
    """

    theta_dot_plus: np.ndarray
    v_plus: np.ndarray
    impulse_ns: np.ndarray
    old_foot_velocity: np.ndarray
    d_theta: np.ndarray | None = None
    d_theta_dot: np.ndarray | None = None


def _mass_times_dq(robot: RobotModel, data: pin.Data, q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """∂(M(q) w)/∂q (4×4) for a fixed vector w."""
    zero = np.zeros(robot.nv)
    pin.computeRNEADerivatives(robot.model, data, q, zero, w)
    with_w = np.array(data.dtau_dq)
    pin.computeRNEADerivatives(robot.model, data, q, zero, zero)
    return with_w - np.array(data.dtau_dq)


def impact(robot: RobotModel, data: pin.Data, old: int, theta, theta_dot_minus,
           derivatives: bool = False) -> Impact:
    """Apply the impact of foot ``-old`` touching down while foot ``old`` was the stance foot."""
    new = -old
    theta = np.asarray(theta, dtype=float)
    thd = np.asarray(theta_dot_minus, dtype=float)
    phi = float(theta[0])
    q, v_minus, _ = pinned_state(robot, old, theta, thd)
    pin.crba(robot.model, data, q)
    mass = symmetric_mass(data)
    jn = foot_jacobian(robot, new, phi)
    kkt = np.zeros((6, 6))
    kkt[:4, :4], kkt[:4, 4:], kkt[4:, :4] = mass, -jn.T, jn
    rhs = np.concatenate([mass @ v_minus, np.zeros(2)])
    sol = np.linalg.solve(kkt, rhs)
    v_plus, lam = sol[:4], sol[4:]
    old_vel = foot_jacobian(robot, old, phi) @ v_plus
    if not derivatives:
        return Impact(theta_dot_plus=v_plus[2:4].copy(), v_plus=v_plus, impulse_ns=lam,
                      old_foot_velocity=old_vel)
    p_old = psi(robot, old, phi)
    g_old = _rot(phi, robot.foot_local[old])
    g_new = _rot(phi, robot.foot_local[new])
    # F1 = M (v⁺ − v⁻) − J_newᵀ Λ ;  F2 = J_new v⁺ ; derivatives w.r.t. θ through q(θ) and v⁻(θ)
    dmw = _mass_times_dq(robot, data, q, v_plus - v_minus)       # ∂(M w)/∂q
    dvm_dth = np.zeros((4, 2))
    dvm_dth[0:2, 0] = g_old * thd[0]                              # ∂v⁻/∂φ
    dF1 = dmw @ p_old - mass @ dvm_dth
    dF1[2, 0] -= -(g_new @ lam)                                   # −∂(J_newᵀΛ)/∂φ, tilt row
    dF2 = np.zeros((2, 2))
    dF2[:, 0] = -g_new * v_plus[2]                                # ∂(J_new v⁺)/∂φ
    # J_new depends on q only through φ, already accounted for above.
    dF_dth = np.vstack([dF1, dF2])
    dF_dthd = np.vstack([-mass @ p_old, np.zeros((2, 2))])
    inv = np.linalg.inv(kkt)
    d_sol_th = -inv @ dF_dth
    d_sol_thd = -inv @ dF_dthd
    return Impact(theta_dot_plus=v_plus[2:4].copy(), v_plus=v_plus, impulse_ns=lam,
                  old_foot_velocity=old_vel, d_theta=d_sol_th[2:4], d_theta_dot=d_sol_thd[2:4])
