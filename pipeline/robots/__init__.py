"""Robots as files: a URDF and its TOML description (``description``), the model the core uses
(``multibody``), the registry that finds them (``registry``), the generators of the shipped
bodies (``*_urdf``), and the two-link body in minimal coordinates (``model``, ``stance``,
``impact``, ``inverse_dynamics``) that the field, the simulators and the thesis' methods still use.

Public API: ``read_description``, ``RobotDescription``, ``RobotDescriptionError``,
``load_multibody``, ``Multibody`` and the registry's ``robot_names``, ``family_names``,
``description``, ``urdf_path``."""
