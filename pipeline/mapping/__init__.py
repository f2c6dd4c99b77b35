"""State-space maps that carry a controller from one body to another (thesis ch. 3).

Modules, and the names a user imports from them:

- ``controllability``       single-input pairs checked, the controllability matrix: ``controllability_matrix``,
  ``check_single_input_pair``
- ``pole_placement``        Ackermann's formula: ``place_poles_single_input``, ``characteristic_polynomial``
- ``linear_map``            ξ = T x between controllable single-input systems: ``linear_map``, ``LinearMap``
- ``vector_fields``         F, G of a tap-dance stance and their Jacobians: ``stance_vector_fields``
- ``polynomial_map``        y = Θᵀ φ(x) and its fit: ``PolynomialMap``, ``fit_polynomial_map``
- ``nonlinear_map``         T(x) by Levenberg–Marquardt on eqs. 3.30–3.31: ``solve_structure_map``,
  ``StructureMapSettings``
- ``impact_matching``       the guard and impact part of T: ``guard_points``, ``hybrid_residuals``
- ``stance_maps``           one map per stance, joined by symmetry: ``StanceMaps``
- ``structure_map_output``  the map_structure artefact: ``StructureMapOutput``
- ``structure_runs``        the PyBullet runs of a nonlinear-map experiment: ``StructureMapSimulation``,
  ``mapped_field``
"""
__all__ = ["controllability", "impact_matching", "linear_map", "nonlinear_map", "pole_placement",
           "polynomial_map", "stance_maps", "structure_map_output", "structure_runs", "vector_fields"]
