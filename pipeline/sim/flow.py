"""The stance flow ẋ = f(x, u) in the minimal state x = (θ1, θ2, θ̇1, θ̇2) and its RK4 step.

f comes from the constrained forward dynamics (``pipeline.robots.stance.forward``), and the
step's Jacobians (A = ∂x⁺/∂x, B = ∂x⁺/∂u) are the exact derivatives of the RK4 map, assembled
from Pinocchio-based derivatives of f at each RK4 stage.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pipeline.robots import impact as impact_map
from pipeline.robots import stance
from pipeline.robots.model import RobotModel


@dataclass(frozen=True)
class FlowEval:
    """f (4,), ∂f/∂x (4×4) and ∂f/∂u (4,) (None unless asked), and the floor force λ (2,) [N]."""

    f: np.ndarray
    lam: np.ndarray
    fx: np.ndarray | None = None
    fu: np.ndarray | None = None


def flow(robot: RobotModel, data: pin.Data, side: int, x: np.ndarray, u: float,
         derivatives: bool = False) -> FlowEval:
    """ẋ in stance ``side`` under head torque u [N·m]."""
    fw = stance.forward(robot, data, side, x[:2], x[2:], u, derivatives)
    f = np.concatenate([x[2:], fw.theta_ddot])
    if not derivatives:
        return FlowEval(f=f, lam=fw.lam)
    fx = np.zeros((4, 4))
    fx[0:2, 2:4] = np.eye(2)
    fx[2:4, 0:2] = fw.d_theta[:2]
    fx[2:4, 2:4] = fw.d_theta_dot[:2]
    fu = np.concatenate([np.zeros(2), fw.d_tau[:2]])
    return FlowEval(f=f, lam=fw.lam, fx=fx, fu=fu)


@dataclass(frozen=True)
class Step:
    """x⁺ (4,) after one RK4 step, and A (4×4), B (4,) when asked."""

    x: np.ndarray
    A: np.ndarray | None = None
    B: np.ndarray | None = None


def rk4_step(robot: RobotModel, data: pin.Data, side: int, x: np.ndarray, u: float, h: float,
             jacobian: bool = False) -> Step:
    """One classical RK4 step of length h [s] with u held constant."""
    x = np.asarray(x, dtype=float)
    k1 = flow(robot, data, side, x, u, jacobian)
    x2 = x + 0.5 * h * k1.f
    k2 = flow(robot, data, side, x2, u, jacobian)
    x3 = x + 0.5 * h * k2.f
    k3 = flow(robot, data, side, x3, u, jacobian)
    x4 = x + h * k3.f
    k4 = flow(robot, data, side, x4, u, jacobian)
    xn = x + h / 6.0 * (k1.f + 2.0 * k2.f + 2.0 * k3.f + k4.f)
    if not jacobian:
        return Step(x=xn)
    eye = np.eye(4)
    d1x, d1u = k1.fx, k1.fu
    d2x = k2.fx @ (eye + 0.5 * h * d1x)
    d2u = k2.fx @ (0.5 * h * d1u) + k2.fu
    d3x = k3.fx @ (eye + 0.5 * h * d2x)
    d3u = k3.fx @ (0.5 * h * d2u) + k3.fu
    d4x = k4.fx @ (eye + h * d3x)
    d4u = k4.fx @ (h * d3u) + k4.fu
    A = eye + h / 6.0 * (d1x + 2 * d2x + 2 * d3x + d4x)
    B = h / 6.0 * (d1u + 2 * d2u + 2 * d3u + d4u)
    return Step(x=xn, A=A, B=B)


def integrate(robot: RobotModel, data: pin.Data, side: int, x: np.ndarray, u: float, duration: float,
              substeps: int, jacobian: bool = False) -> Step:
    """``substeps`` RK4 steps over ``duration`` [s] (u constant); Jacobians chained."""
    h = duration / substeps
    A = np.eye(4)
    B = np.zeros(4)
    for _ in range(substeps):
        s = rk4_step(robot, data, side, x, u, h, jacobian)
        if jacobian:
            A = s.A @ A
            B = s.A @ B + s.B
        x = s.x
    return Step(x=x, A=A if jacobian else None, B=B if jacobian else None)


@dataclass(frozen=True)
class Reset:
    """Post-impact state (4,), the impact's Jacobian DΔ (4×4), and the saltation matrix (4×4)."""

    x: np.ndarray
    jacobian: np.ndarray
    saltation: np.ndarray


def impact_reset(robot: RobotModel, data: pin.Data, old: int, x_minus: np.ndarray, u: float) -> Reset:
    """Touchdown of foot −old at the guard θ1 = 0: x⁺ = Δ(x⁻), with the saltation matrix

        S = DΔ + (f_new(x⁺) − DΔ f_old(x⁻)) e1ᵀ / (e1ᵀ f_old(x⁻))

    that maps perturbations across the event (the guard's normal is e1, the θ1 axis).
    """
    imp = impact_map.impact(robot, data, old, x_minus[:2], x_minus[2:], derivatives=True)
    xp = np.concatenate([x_minus[:2], imp.theta_dot_plus])
    D = np.zeros((4, 4))
    D[0:2, 0:2] = np.eye(2)
    D[2:4, 0:2] = imp.d_theta
    D[2:4, 2:4] = imp.d_theta_dot
    f_minus = flow(robot, data, old, x_minus, u).f
    f_plus = flow(robot, data, -old, xp, u).f
    e1 = np.array([1.0, 0.0, 0.0, 0.0])
    rate = f_minus[0]
    if abs(rate) < 1e-9:
        S = D
    else:
        S = D + np.outer(f_plus - D @ f_minus, e1) / rate
    return Reset(x=xp, jacobian=D, saltation=S)
