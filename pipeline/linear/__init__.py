"""Linear models of the smooth bodies (thesis 3.2, appendix A) and the runs of a linear map.

Modules, and the names a user imports from them:

- ``models``            A, B of a source and a target body from their URDFs: ``LinearModels``, ``linear_body``,
  ``is_controllable``
- ``discretise``        zero-order-hold discretisation: ``zero_order_hold``
- ``lqr``               the discrete-time optimal regulator: ``discrete_lqr``
- ``regulated_motion``  the LQR-regulated reference motion X_r: ``regulated_motion``, ``RegulatedMotion``,
  ``TargetPattern``
- ``cycle``             its linearised cycle, the field's input: ``linear_cycle``
- ``field_selection``   the field chosen by trials on the discrete model: ``select_smooth_field``
- ``smooth_field``      the fit_smooth_field artefact: ``SmoothFieldOutput``
- ``map_runs``          the mapped controller (eq. 3.13), its runs and the exact check on the models:
  ``LinearMapSimulation``, ``MappedRun``, ``model_check``
"""
__all__ = ["cycle", "discretise", "field_selection", "lqr", "map_runs", "models", "regulated_motion",
           "smooth_field"]
