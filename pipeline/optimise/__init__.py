"""Motion conversion as optimisation.

The core (any robot description and contact schedule) is ``transcription`` + ``hybrid_orbit``,
solved by ``sqp`` on ``qp``; thesis-ch4, thesis-ch5 and thesis-ch6 solve n uniform samples of the
same problem (``sampled_cycle``; ``methods`` names each method's problem). The two-link formulation
(``grid``, ``orbit_transcription``, ``orbit``, ``verify``) is no optimise method's any more; the
tap dancer's field, simulators, ch. 3 maps, tests and benchmarks still build on it. Modules, and the
names a user imports from them:

- ``transcription``         the core's one hybrid transcription: ``build_transcription``, ``HybridProblem``,
  ``TranscriptionWeights``, ``TranscriptionLimits``
- ``hybrid_orbit``          a motion → a hybrid periodic orbit on the core: ``build_problem``, ``baseline``,
  ``solve``, ``decode``, ``MotionReference``
- ``motion_checks``         independent checks of a core motion: ``check_motion``
- ``nlp``                   the nonlinear program as a value: ``NonlinearProgram``
- ``qp``                    one ProxSuite QP, status checked, residuals recomputed: ``solve_qp``, ``QpSettings``,
  ``QpFailure``
- ``proxqp_reuse``          what an SQP's ProxQP solves share (the form's pattern, the solver object):
  ``ProxqpReuse``
- ``equality_kkt``          the exact KKT solve of a QP with no inequality row in its working set
  (``QpSettings.equality_kkt``, off by default): ``EqualityKkt``
- ``value_layout``          where a sparse input's values land in a matrix built from it, traced once and
  refilled: ``ValueLayout``, ``coded``, ``same_pattern``
- ``sqp``                   SQP with an ℓ1 merit line search: ``solve_sqp``, ``SqpSettings``, ``SqpFailure``
- ``lagrangian_curvature``  the contact rows' curvature for the SQP's Lagrangian Hessian:
  ``HoldImpactCurvature``
- ``trajectory``            the artefact every optimiser produces: ``RobotTrajectory``, ``OptimiseOutput``
- ``methods``               the optimise stage's methods behind one interface: ``Method``, ``METHODS``,
  ``method``, ``names``
- ``sampled_cycle``         a core problem on n uniform samples, for the series methods: ``sample_cycle``,
  ``SampledCycle``, ``CycleDynamics``, ``knot_result``
- ``refine``                a coarse grid's solution as the guess on a finer one: ``refine``
- ``grid``                  the two-link knot grid on the human's switches: ``hybrid_grid``, ``HybridGrid``
- ``orbit_transcription``   the two-link orbit as an NLP: ``build_orbit_problem``, ``OrbitWeights``,
  ``OrbitLimits``
- ``orbit``                 the two-link orbit: problem, solve, result: ``build``, ``solve_orbit``,
  ``human_baseline``
- ``verify``                independent checks of a two-link trajectory: ``check_trajectory``
- ``thesis_ch4``            mapping-based conversion by gradient descent (thesis-ch4, on the core):
  ``solve_ch4``, ``Ch4Params``
- ``state_map``             its polynomial state map ξ = T(x): ``state_map``, ``StateMap``
- ``thesis_ch5``            time-series optimisation with differential relations (thesis-ch5, on the core):
  ``solve_ch5``, ``Ch5Params``
- ``periodic_filters``      its periodic filters as circulant matrices: ``periodic_filters``
- ``thesis_ch6``            the acceleration series as the design variable (thesis-ch6, on the core):
  ``solve_ch6``, ``Ch6Params``
- ``integration_matrices``  its integration as matrix products: ``integration_matrices``
"""
__all__ = ["equality_kkt", "grid", "hybrid_orbit", "integration_matrices", "lagrangian_curvature", "methods", "motion_checks", "nlp", "orbit",
           "orbit_transcription", "periodic_filters", "proxqp_reuse", "qp", "refine", "sampled_cycle", "sqp", "state_map", "thesis_ch4", "thesis_ch5",
           "thesis_ch6", "trajectory", "transcription", "value_layout", "verify"]
