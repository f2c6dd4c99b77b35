"""Linearise the hybrid discrete dynamics along a reference cycle (thesis eqs. 2.10–2.13).

The reference points are the knots of a ``RobotTrajectory`` without the duplicated pre-impact
knots: M = N points x_r,i with inputs u_r,i. Step i maps x_r,i over its interval Δt_i with u held
constant (RK4 substeps), and, when the interval ends at a switch, through the impact map:

    x_{i+1} ≈ A_i x_i + B_i u_i + C_i,    C_i = F(x_r,i, u_r,i) − A_i x_r,i − B_i u_r,i

where across a switch A_i, B_i carry the saltation matrix of the impact (``flow.impact_reset``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.optimise.trajectory import RobotTrajectory
from pipeline.robots.model import RobotModel
from pipeline.sim import flow


@dataclass(frozen=True)
class LinearisedCycle:
    """Shapes: x_ref (M, 4), u_ref (M,), A (M, 4, 4), B (M, 4), C (M, 4), dt_s (M,), side (M,),
    switch_after (M,) bool — whether step i ends with an impact; defect (M,) |F(x_r,i) − x_r,i+1|∞."""

    x_ref: np.ndarray
    u_ref: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    dt_s: np.ndarray
    side: np.ndarray
    switch_after: np.ndarray
    defect: np.ndarray

    @property
    def size(self) -> int:
        return int(self.x_ref.shape[0])


def reference_points(traj: RobotTrajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x_ref (M,4), u_ref (M,), dt (M,), side (M,), switch_after (M,)) from a trajectory's knots."""
    xs, us, dts, sides, sw = [], [], [], [], []
    for p in range(len(traj.phase_start)):
        s, e = int(traj.phase_start[p]), int(traj.phase_end[p])
        for k in range(s, e):
            xs.append(np.concatenate([traj.theta_rad[k], traj.theta_dot_rad_s[k]]))
            us.append(traj.tau_nm[k])
            dts.append(traj.t_s[k + 1] - traj.t_s[k])
            sides.append(int(traj.phase[k]))
            sw.append(k + 1 == e)
    return np.array(xs), np.array(us), np.array(dts), np.array(sides), np.array(sw)


def linearise_cycle(robot: RobotModel, traj: RobotTrajectory, substeps: int = 2) -> LinearisedCycle:
    """A_i, B_i, C_i along the cycle of ``traj`` (exact RK4 Jacobians, impact saltation)."""
    data = robot.new_data()
    x_ref, u_ref, dt, side, sw = reference_points(traj)
    M = x_ref.shape[0]
    A = np.zeros((M, 4, 4))
    B = np.zeros((M, 4))
    C = np.zeros((M, 4))
    defect = np.zeros(M)
    for i in range(M):
        step = flow.integrate(robot, data, int(side[i]), x_ref[i], float(u_ref[i]), float(dt[i]),
                              substeps, jacobian=True)
        xn, Ai, Bi = step.x, step.A, step.B
        if sw[i]:
            reset = flow.impact_reset(robot, data, int(side[i]), xn, float(u_ref[i]))
            xn, Ai, Bi = reset.x, reset.saltation @ Ai, reset.saltation @ Bi
        A[i], B[i] = Ai, Bi
        C[i] = xn - Ai @ x_ref[i] - Bi * u_ref[i]
        defect[i] = float(np.max(np.abs(xn - x_ref[(i + 1) % M])))
    return LinearisedCycle(x_ref=x_ref, u_ref=u_ref, A=A, B=B, C=C, dt_s=dt, side=side,
                           switch_after=sw, defect=defect)
