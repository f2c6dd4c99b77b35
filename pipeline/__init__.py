"""Motion conversion: recorded motion on one body → feasible motion and attractor controller for another.

Packages and modules, lowest layer first; each imports only from layers below it
(``tests/test_package_layers.py``):

- ``errors``         (module) the project's exceptions: ``PipelineError``, ``InputError``, ``ParamError``,
  ``UnknownNameError``, ``StageFailure``
- ``polynomials``    (module) monomial features and ridge fits: ``monomial_exponents``, ``ridge_fit``
- ``native_output``  (module) silencing what native libraries print on stdout: ``native_stdout_silenced``
- ``params``         stage params: strict, frozen pydantic dataclasses validated once
- ``engine``         staged, content-addressed, cached execution (the make-like core)
- ``robots``         robot files (URDF + TOML description) and the models built from them
- ``reduce``         SVD/PCA of a motion
- ``contact``        contact kinds, the contact schedule, what a mode imposes
- ``dynamics``       batched point kinematics and equations of motion, retargeting
- ``mocap``          motion-capture importers, markers, the angles of the human models
- ``optimise``       trajectory transcription and solvers (SQP on ProxSuite QPs)
- ``sim``            closed-loop simulation: the Pinocchio hybrid model and PyBullet
- ``field``          the trajectory-attractor feedback field u = h(x) (thesis ch. 2)
- ``mapping``        state-space maps between bodies (thesis ch. 3)
- ``linear``         the linear bodies of thesis 3.2 and the runs of a linear map
- ``report``         validation criteria, figures, Rerun recording, Markdown report
- ``experiment``     (module) experiment files → params for every stage: ``load_experiment``, ``Experiment``
- ``cli``            (module) the ``pipeline`` command: ``app``

Each package's ``__init__`` names its modules and their main names; import those from the modules.
"""
__all__ = ["cli", "contact", "dynamics", "engine", "errors", "experiment", "field", "linear", "mapping",
           "mocap", "native_output", "optimise", "params", "polynomials", "reduce", "report", "robots",
           "sim"]
