"""The trajectory-attractor feedback field u = h(x) (thesis ch. 2).

Modules, and the names a user imports from them:

- ``attractor``  the fitted field u = Θ φ(x) and the fit_field artefact: ``AttractorField``, ``FieldOutput``
- ``linearise``  the hybrid dynamics linearised along a reference cycle: ``linearise_cycle``, ``LinearisedCycle``
- ``pullback``   input sequences that pull perturbed states back (eqs. 2.14–2.22): ``pullback``, ``pullback_law``
- ``build``      training pairs and the fit, on any linearised cycle: ``fit_field``, ``fit_field_on_cycle``,
  ``FieldSettings``
- ``selection``  degree and gain weight chosen by closed-loop trials on the hybrid model: ``select_field``
- ``core_linearise``  any robot description's hybrid dynamics linearised along a core motion:
  ``linearise_core_cycle``, ``CoreLinearisedCycle``, ``ContactDynamics``, ``without``
- ``local_affine``  the clock-free field of any robot description, the pull-back law's pieces blended
  by distance: ``fit_local_field``, ``LocalAffineField``, ``LocalFieldSettings``
- ``contact_tangent``  the linearised core cycle restricted to the tangent space of its contacts' holds:
  ``tangent_cycle``, ``TangentCycle``, ``tangent_basis``, ``hold_rows``
- ``core_fit``  the linear model a core field is built on, and one field on it (the optimised motion's or the
  baseline's): ``core_linear_model``, ``core_field``, ``CoreLinearModel``
"""
__all__ = ["attractor", "build", "contact_tangent", "core_fit", "core_linearise", "linearise", "local_affine",
           "pullback", "selection"]
