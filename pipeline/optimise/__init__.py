"""Motion conversion as optimisation.

The core (any robot description and contact schedule): ``transcription`` (the NLP:
``HybridProblem``, ``build_transcription``), ``hybrid_orbit`` (``build_problem``, ``baseline``,
``solve``, ``decode``), ``motion_checks`` (independent checks), solved by ``sqp`` on ``qp``
(ProxSuite) over the ``nlp`` value; the artefact is ``trajectory.RobotTrajectory``.
The thesis' methods (``methods``: thesis-ch4/5/6) pose their problem in the two-link
formulation (``grid``, ``orbit_transcription``, ``orbit``, ``verify``)."""
