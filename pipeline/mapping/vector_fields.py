"""The stance flow of a tap-dance body split as ẋ = F(x) + G(x) u (thesis ch. 3.3, eqs. 3.30–3.31).

The constrained forward dynamics (``pipeline.robots.stance.forward``) solves a linear system whose
right-hand side is affine in the head torque u and whose matrix does not depend on u, so in the
minimal state x = (θ1, θ2, θ̇1, θ̇2) the stance flow is exactly affine in u:

    F(x) = f(x, 0),   G(x) = f(x, 1 N·m) − f(x, 0)

and for the same reason ∂f/∂x(x, u) = ∂F/∂x + u ∂G/∂x, so

    ∂F/∂x = ∂f/∂x(x, 0),   ∂G/∂x = ∂f/∂x(x, 1 N·m) − ∂f/∂x(x, 0)

exactly (to rounding), with ∂f/∂x from Pinocchio's derivatives (``pipeline.sim.flow.flow``): no
finite differences are needed. Units: F [rad/s, rad/s, rad/s², rad/s²]; G the same per N·m;
their Jacobians those per rad (position columns) or per rad/s (rate columns).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from pipeline.robots.model import RobotModel
from pipeline.sim import flow

UNIT_TORQUE_NM = 1.0
"""The torque [N·m] at which the affine flow is sampled to separate G from F (any value works)."""


def stance_vector_fields(robot: RobotModel, data: pin.Data, side: int,
                         x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F (4,), G (4,)) of ``robot`` in stance ``side`` at state x (4,) (see the module docstring)."""
    x = np.asarray(x, dtype=float)
    f0 = flow.flow(robot, data, side, x, 0.0).f
    f1 = flow.flow(robot, data, side, x, UNIT_TORQUE_NM).f
    return f0, (f1 - f0) / UNIT_TORQUE_NM


def stance_vector_field_jacobians(robot: RobotModel, data: pin.Data, side: int, x: np.ndarray
                                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(F (4,), G (4,), ∂F/∂x (4, 4), ∂G/∂x (4, 4)) of ``robot`` in stance ``side`` at x (4,).

    Exact: the Jacobians are differences of Pinocchio's analytic ∂f/∂x at u = 0 and u = 1 N·m,
    which the affine dependence on u makes the derivatives of F and G themselves.
    """
    x = np.asarray(x, dtype=float)
    e0 = flow.flow(robot, data, side, x, 0.0, derivatives=True)
    e1 = flow.flow(robot, data, side, x, UNIT_TORQUE_NM, derivatives=True)
    G = (e1.f - e0.f) / UNIT_TORQUE_NM
    dG = (e1.fx - e0.fx) / UNIT_TORQUE_NM
    return e0.f, G, e0.fx, dG
