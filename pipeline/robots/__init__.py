"""Robots as files: a URDF and its TOML description, and the models built from them.

Modules, and the names a user imports from them:

- ``description``       a robot's TOML description, every key checked: ``read_description``, ``RobotDescription``,
  ``RobotDescriptionError``
- ``multibody``         the Pinocchio model of a description, every name checked: ``load_multibody``, ``Multibody``
- ``registry``          robot names → files (``assets/robots``, ``$PIPELINE_ROBOTS_DIR``): ``robot_names``,
  ``family_names``, ``description``, ``urdf_path``
- ``tapdance_urdf``     the two-link tap-dance bodies' URDF and description: ``BODIES``, ``TapDanceBody``
- ``cartpole_urdf``     the cart–pendulum bodies "Small" and "Large": ``CART_POLES``, ``CartPoleBody``
- ``two_mass_urdf``     the two-mass spring–damper chain: ``TWO_MASSES``, ``TwoMassBody``
- ``biped7_urdf``       the planar 7-link biped: ``BIPEDS``, ``Biped7Body``, ``standing_configuration``
- ``smooth_system``     contact-free bodies on Pinocchio (flow, linearisation, RK4): ``load_smooth_system``,
  ``SmoothSystem``
- ``anthropometry``     Winter's body-segment fractions: ``WINTER_2009``
- ``model``             the two-link pivot body in minimal coordinates: ``load_robot``, ``RobotModel``, ``LEFT``,
  ``RIGHT``
- ``stance``            its stance dynamics, one foot pinned: ``forward``, ``residual``
- ``impact``            its touchdown as an inelastic impact, with exact derivatives: ``impact``
- ``inverse_dynamics``  its least-squares inverse dynamics: ``least_squares_inverse_dynamics``

The two-link modules (``model``, ``stance``, ``impact``, ``inverse_dynamics``) serve the field, the
closed-loop simulators and the ch. 3 maps; the core (and every optimise method) uses ``multibody``.
"""
__all__ = ["anthropometry", "biped7_urdf", "cartpole_urdf", "description", "impact", "inverse_dynamics",
           "model", "multibody", "registry", "smooth_system", "stance", "tapdance_urdf", "two_mass_urdf"]
