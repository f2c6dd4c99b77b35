"""Inverse dynamics of a pivot body on a given motion (least squares: the base is unactuated).

For a prescribed (θ, θ̇, θ̈) with foot ``side`` pinned, the four equations of motion
M a + h + D v = Sᵀ τ + Jᵀ λ have three unknowns (τ, λ_t, λ_n). A motion the body can really
perform satisfies them exactly; a motion recorded on another body (or on the human) does not, and
the least-squares solution leaves the residual that measures how far it is from feasible.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.robots import stance
from pipeline.robots.model import RobotModel


@dataclass(frozen=True)
class InverseDynamics:
    """Per-sample solution: tau_nm (N,), contact_force_n (N, 2) [λ_t, λ_n], residual (N, 4) [N, N·m]."""

    tau_nm: np.ndarray
    contact_force_n: np.ndarray
    residual: np.ndarray


def least_squares_inverse_dynamics(robot: RobotModel, sides: np.ndarray, theta: np.ndarray,
                                   theta_dot: np.ndarray, theta_ddot: np.ndarray) -> InverseDynamics:
    """(τ, λ) minimising |M a + h + D v − Sᵀ τ − Jᵀ λ|² at every sample (rows in N and N·m)."""
    data = robot.new_data()
    n = theta.shape[0]
    tau = np.zeros(n)
    lam = np.zeros((n, 2))
    res = np.zeros((n, 4))
    for k in range(n):
        side = int(sides[k])
        q, v, a = stance.pinned_state(robot, side, theta[k], theta_dot[k], theta_ddot[k])
        rhs = pin.rnea(robot.model, data, q, v, a) + robot.damping * v
        basis = np.column_stack([robot.actuation, stance.foot_jacobian(robot, side, theta[k, 0]).T])
        sol, *_ = np.linalg.lstsq(basis, rhs, rcond=None)
        tau[k], lam[k] = sol[0], sol[1:]
        res[k] = rhs - basis @ sol
    return InverseDynamics(tau_nm=tau, contact_force_n=lam, residual=res)
