"""Independent checks of a ``RobotTrajectory``: every figure recomputed through a separate code path.

The equations-of-motion residual uses ``pin.rnea`` and Pinocchio's frame Jacobian of the stance
foot (``getFrameJacobian``, LOCAL_WORLD_ALIGNED), not the transcription's closed-form Jacobians;
the foot positions come from ``framesForwardKinematics``; the periodicity error applies the impact
map to the end of the cycle and compares with its start.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from pipeline.robots import impact as impact_map
from pipeline.robots.model import RobotModel


def eom_residual(robot: RobotModel, phase: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                 tau: np.ndarray, force: np.ndarray) -> np.ndarray:
    """(K, nv) residual M a + h + D v − Sᵀ τ − J_footᵀ λ [N, N·m] from RNEA and frame Jacobians."""
    model, data = robot.model, robot.new_data()
    out = np.zeros_like(v)
    for k in range(q.shape[0]):
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, robot.foot_frame[int(phase[k])],
                                   pin.LOCAL_WORLD_ALIGNED)[[0, 2], :]
        out[k] = (pin.rnea(model, data, q[k], v[k], a[k]) + robot.damping * v[k]
                  - robot.actuation * tau[k] - jac.T @ force[k])
    return out


def foot_positions(robot: RobotModel, q: np.ndarray) -> dict[int, np.ndarray]:
    """{side: (K, 2)} world (x, z) of each foot's contact point [m]."""
    model, data = robot.model, robot.new_data()
    out = {s: np.zeros((q.shape[0], 2)) for s in robot.foot_frame}
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[k])
        for s, fid in robot.foot_frame.items():
            p = data.oMf[fid].translation
            out[s][k] = (p[0], p[2])
    return out


def check_trajectory(robot: RobotModel, *, phase, phase_start, phase_end, t_s, period_s,
                     human_switch_times_s, q, v, a, theta, theta_dot, tau, force,
                     human_theta) -> dict:
    """The ``checks`` dict of ``RobotTrajectory`` (keys documented there)."""
    res = eom_residual(robot, phase, q, v, a, tau, force)
    feet = foot_positions(robot, q)
    drift, clearance = 0.0, np.inf
    for k in range(q.shape[0]):
        side = int(phase[k])
        anchor = robot.foot_local[side]
        drift = max(drift, float(np.max(np.abs(feet[side][k] - np.array([anchor[0], 0.0])))))
        clearance = min(clearance, float(feet[-side][k][1]))
    data = robot.new_data()
    period_err, impulses = 0.0, []
    for p in range(len(phase_start)):
        pre, post = int(phase_end[p]), int(phase_start[(p + 1) % len(phase_start)])
        imp = impact_map.impact(robot, data, int(phase[pre]), theta[pre], theta_dot[pre])
        impulses.append(imp.impulse_ns)
        period_err = max(period_err, float(np.max(np.abs(theta[post] - theta[pre]))),
                         float(np.max(np.abs(theta_dot[post] - imp.theta_dot_plus))))
    switch_robot = np.mod(np.array([t_s[phase_start[0]], t_s[phase_start[1]]]), period_s)
    dsw = np.abs(((switch_robot - np.asarray(human_switch_times_s)) + period_s / 2) % period_s - period_s / 2)
    lo, hi = robot.head_limits_rad
    ratio = np.abs(force[:, 0]) / np.maximum(force[:, 1], 1e-12)
    return {
        "eom_residual_max": float(np.max(np.abs(res))),
        "eom_residual_rms": float(np.sqrt(np.mean(res ** 2))),
        "periodicity_error": period_err,
        "stance_foot_drift_m": drift,
        "swing_clearance_min_m": clearance,
        "min_normal_force_n": float(np.min(force[:, 1])),
        "max_friction_ratio": float(np.max(ratio)),
        "max_abs_torque_nm": float(np.max(np.abs(tau))),
        "switch_time_error_s": float(np.max(dsw)),
        "joint_limit_violation_rad": float(max(0.0, np.max(theta[:, 1] - hi), np.max(lo - theta[:, 1]))),
        "min_impact_normal_impulse_ns": float(min(i[1] for i in impulses)),
        "tracking_rms_rad": [float(v) for v in np.sqrt(np.mean((theta - human_theta) ** 2, axis=0))],
    }
