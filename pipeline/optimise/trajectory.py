"""A robot motion over one hybrid periodic cycle: the artefact every optimiser produces."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.contact.schedule import ContactSchedule


@dataclass(frozen=True)
class RobotTrajectory:
    """A periodic hybrid motion of a robot, sampled at knots, with its inputs and contact forces.

    The cycle is split in stance phases (right, then left). Each phase has its own uniform grid
    whose first knot is the post-impact state and whose last knot is the pre-impact state at the
    next switch, so the knot at a switch appears twice (same time and angles, velocities may jump).

    Fields (K knots over the cycle, nq/nv the robot's configuration/velocity sizes):
        robot: robot name (an entry of ``assets/robots``).
        method: which method produced it ("sqp", "human-unoptimised", "thesis-ch5", …).
        period_s: cycle duration [s].
        t_s: (K,) knot times in [0, period] [s].
        phase: (K,) int8, +1 right stance, −1 left stance.
        phase_start: (P,) index of each phase's first knot; phase p spans phase_start[p]..phase_end[p].
        phase_end: (P,) index of each phase's last (pre-impact) knot.
        switch_times_s: (2,) human's [left→right, right→left] switch instants [s].
        q: (K, nq) full configuration [m, rad]; v: (K, nv) [m/s, rad/s]; a: (K, nv) [m/s², rad/s²].
        theta_rad / theta_dot_rad_s / theta_ddot_rad_s2: (K, 2) minimal coordinates (θ1 leg tilt, θ2 head).
        tau_nm: (K,) head motor torque [N·m].
        contact_force_n: (K, 2) stance-foot floor force, world frame [tangential x, normal z] [N].
        impact_impulse_ns: (P, 2) impulse of the touching-down foot at the end of each phase [N·s].
        eom_residual: (K, nv) M a + h − Sᵀτ − Jᵀλ recomputed independently of the solver [N, N·m].
        human_theta_rad: (K, 2) human angles at the knot times [rad].
        torque_limit_nm, friction_mu, min_normal_force_n: the limits the motion was built for.
        converged: whether the solver reached its tolerances.
        iterations: solver iterations.
        history: per-iteration arrays ("cost", "constraint_violation", "step_length", "qp_iterations",
            "time_s") — may be empty for methods without iterations.
        checks: figures recomputed by ``pipeline.optimise.verify`` independently of the solver:
            "eom_residual_max" [N·m or N], "eom_residual_rms", "periodicity_error" (max abs over the
            state, after the impact map), "stance_foot_drift_m", "swing_clearance_min_m",
            "min_normal_force_n", "max_friction_ratio", "max_abs_torque_nm",
            "switch_time_error_s" (max |robot − human| switch instant), "joint_limit_violation_rad",
            "min_impact_normal_impulse_ns", "tracking_rms_rad" (θ1, θ2 vs human, list of 2);
            on the core also "contact_drift_velocity_m_s", "loop_error_m", "velocity_correction_max".
        motor_torque_nm: (K, nu) every motor's torque [N·m] (core; empty for the thesis methods).
        contact_forces_n: (K, C, 2) world (x, z) floor force on each contact point [N] (core).
        contact_names: (C,) the contact points, as in the robot's description.
        travel_m: the base's forward travel over the cycle [m] (0 for a motion in place).
        mode_names: (P,) the contact mode of each phase.
    """

    robot: str
    method: str
    period_s: float
    t_s: np.ndarray
    phase: np.ndarray
    phase_start: np.ndarray
    phase_end: np.ndarray
    switch_times_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    theta_rad: np.ndarray
    theta_dot_rad_s: np.ndarray
    theta_ddot_rad_s2: np.ndarray
    tau_nm: np.ndarray
    contact_force_n: np.ndarray
    impact_impulse_ns: np.ndarray
    eom_residual: np.ndarray
    human_theta_rad: np.ndarray
    torque_limit_nm: float
    friction_mu: float
    min_normal_force_n: float
    converged: bool
    iterations: int
    history: dict
    checks: dict
    motor_torque_nm: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    contact_forces_n: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    contact_names: tuple = ()
    travel_m: float = 0.0
    mode_names: tuple = ()


@dataclass(frozen=True)
class OptimiseOutput:
    """What the optimise stage hands downstream: the optimised motion and the unoptimised baseline.

    ``baseline`` is the human angles taken as they are, with the robot's least-squares inverse
    dynamics as inputs (thesis fig. 5.5's "unoptimised data"): it violates the equations of motion,
    and its residuals say by how much. ``schedule`` is the contact schedule a core method optimised
    the motion under (``pipeline.contact.schedule``; None for a motion built outside the stage): what
    downstream stages that linearise or simulate the motion's hybrid dynamics read.
    """

    optimised: RobotTrajectory
    baseline: RobotTrajectory
    schedule: ContactSchedule | None = None
