"""The human two-link model's inputs: inverse dynamics on the imported angles (thesis table 4.1)."""
from __future__ import annotations

import numpy as np

from pipeline.mocap.motion import HumanMotion
from pipeline.robots.inverse_dynamics import least_squares_inverse_dynamics
from pipeline.robots.model import load_robot


def human_waist_torque(robot_name: str, motion: HumanMotion) -> np.ndarray:
    """(N,) waist torque [N·m] of the two-link model ``robot_name`` on the motion's samples.

    The stance foot at each sample is the motion's; the unactuated leg row is solved in the
    least-squares sense together with the floor force (see ``least_squares_inverse_dynamics``).
    """
    robot = load_robot(robot_name)
    result = least_squares_inverse_dynamics(robot, motion.stance, motion.theta_rad,
                                            motion.theta_dot_rad_s, motion.theta_ddot_rad_s2)
    return result.tau_nm
