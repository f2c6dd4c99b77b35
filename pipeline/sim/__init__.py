"""Closed-loop simulation: the Pinocchio hybrid model, PyBullet, and the trials run on them.

Modules, and the names a user imports from them:

- ``flow``              the stance flow, its RK4 step with exact Jacobians, the impact reset: ``flow``,
  ``rk4_step``, ``impact_reset``
- ``hybrid``            the closed loop on the Pinocchio hybrid model: ``simulate_hybrid``, ``HybridSimSettings``
- ``core_hybrid``       the clock-free closed loop of any robot description on the hybrid model:
  ``simulate_core_hybrid``, ``CoreHybridSettings``, ``run_core_hybrid_starts``, ``hybrid_tasks``
- ``batch_flow``        the stance flow of many states at once: ``BatchFlow``
- ``batch_hybrid``      many hybrid-model trials in lockstep: ``simulate_batch``
- ``bullet``            the closed loop of the two-link bodies in PyBullet: ``simulate_pybullet``, ``BulletSettings``
- ``multibody_bullet``  the PyBullet world of any robot description: ``BulletWorld``, ``WorldSettings``,
  ``simulate``
- ``tracking``          the phase-indexed tracking controller (feed-forward + joint PD): ``track``, ``PDGains``,
  ``hold``
- ``smooth_bullet``     the closed loops of the contact-free bodies in PyBullet: ``simulate_smooth_pybullet``
- ``smooth_model``      the same loops on their Pinocchio models: ``simulate_smooth_model``
- ``oscillation``       clock-free figures of a smooth run: ``oscillation_figures``
- ``timing``            the control period and physics substeps both simulators share: ``SampledTiming``
- ``starts``            the reference start and its perturbations: ``initial_states``, ``random_starts``,
  ``corner_starts``
- ``field_runs``        a state-feedback field of any robot in PyBullet, and the cycles a walk run walked:
  ``FieldLaw``, ``ClockedLaw``, ``run_law``, ``walked_cycles``
- ``perturbed_starts``  random starts of a core motion at a knot of its first phase, kept on its contacts:
  ``draw_perturbed_starts``, ``start_knot``, ``project_on_contacts``
- ``box_corners``       the corners of the perturbation box on chosen joints, as starts: ``plan_corners``,
  ``corner_results``, ``BoxCorners``
- ``start_energy``      how large a perturbed start is in mechanical energy: ``energy_spread``,
  ``mechanical_energy_j``
- ``metrics``           cycles, step period, distance to the orbit: ``cycles_and_period``, ``orbit_rms_fraction``
- ``rollout``           one run of a two-link body: ``Rollout``
- ``outcome``           what one trial of a sweep keeps: ``TrialOutcome``
- ``sweep``             trials in parallel, on a process pool or Ray: ``run_tasks``, ``SweepBackend``,
  ``backend_from_environment``
- ``trials``            the tasks a sweep hands its workers: ``hybrid_sweep``
- ``disturbances``      a push, scaled masses and friction: ``Push``, ``ModelScale``
- ``core_disturbances`` a push and model errors in any robot description's world: ``CorePush``,
  ``CoreModelError``, ``core_model_errors``, ``apply_model_error``
- ``core_pushes``       the largest push a field of any robot recovers, by bisection: ``run_core_push_search``,
  ``bisect_impulse``, ``run_model_error``, ``push_time``
- ``body_phase``        a run's phase in its own cycle, read off its state (when a push lands): ``BodyClock``
- ``push_energy``       what a push gives a body standing on one point, against its barrier to tipping over
  it: ``push_energy``, ``PushEnergy``, ``tipping_barrier_j``, ``standing_contact``
- ``core_basin_slices`` basin-map slices at the start knot on the hybrid model, for any robot description:
  ``plan_slices``, ``slice_results``, ``CoreBasinSlice``
"""
__all__ = ["batch_flow", "batch_hybrid", "body_phase", "box_corners", "bullet", "core_basin_slices", "core_disturbances", "core_hybrid", "core_pushes", "disturbances",
           "field_runs", "flow", "hybrid", "metrics",
           "multibody_bullet", "oscillation", "outcome", "perturbed_starts", "push_energy", "rollout",
           "smooth_bullet", "smooth_model", "start_energy", "starts", "sweep", "timing", "tracking", "trials"]
