"""Multibody quantities the core needs, batched over knots: point kinematics with exact Jacobian
derivatives (``point_kinematics``), the equations of motion and their derivatives (``eom``), and
the retargeting of a recorded pose onto a robot with its contacts held (``retarget``)."""
from pipeline.dynamics.eom import RneaBatch, mass_matrix, mass_times_dq, rnea_batch
from pipeline.dynamics.point_kinematics import PointEvaluator, PointKinematics

__all__ = ["PointEvaluator", "PointKinematics", "RneaBatch", "mass_matrix", "mass_times_dq", "rnea_batch"]
