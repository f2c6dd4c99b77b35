"""Multibody quantities the core needs, batched over knots.

Modules, and the names a user imports from them (all but ``retarget_frames`` also from here):

- ``point_kinematics``  point positions, Jacobians and their exact derivatives: ``PointEvaluator``,
  ``PointKinematics``
- ``eom``               the equations of motion by RNEA, and their derivatives: ``rnea_batch``, ``RneaBatch``,
  ``mass_matrix``, ``mass_times_dq``
- ``constrained_forward`` the forward dynamics of a contact mode and its exact derivatives:
  ``ConstrainedForward``, ``ForwardStep``
- ``mode_rows``         a contact mode's held rows and the inelastic projection on them: ``ModeRows``
- ``retarget``          a recorded pose onto a robot's body with its feet held: ``retarget_frames``
"""
from pipeline.dynamics.constrained_forward import ConstrainedForward, ForwardStep
from pipeline.dynamics.eom import RneaBatch, mass_matrix, mass_times_dq, rnea_batch
from pipeline.dynamics.mode_rows import ModeRows
from pipeline.dynamics.point_kinematics import PointEvaluator, PointKinematics

__all__ = ["ConstrainedForward", "ForwardStep", "ModeRows", "PointEvaluator", "PointKinematics", "RneaBatch", "mass_matrix", "mass_times_dq", "rnea_batch"]
