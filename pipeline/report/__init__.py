"""Validation: criteria, figures, the Rerun recording and the Markdown report of a run.

Modules, and the names a user imports from them:

- ``criteria``                 validation criteria as data: ``Criterion``, ``criterion``, ``all_gating_passed``
- ``claims``                   the thesis' claims judged from a run's numbers: ``single_robot_claims``,
  ``compare_small_and_large``, ``baseline_field_claim``
- ``figures``                  how every report saves its figures, and the optimiser's and the SVD's figures:
  ``save_figure``, ``caption_title``, ``fig_convergence``, ``fig_svd``
- ``recording``                what the Rerun recordings ``run.rrd`` share, and the two-link bodies' drawing:
  ``decimate``, ``periodic_schedule``, ``log_scalars``, ``log_strips``, ``RobotGeometry``, ``link_strips``
- ``markdown``                 the sections every ``report.md`` is built from: ``report_head``, ``failed_section``,
  ``claims_section``
- ``validation_files``         ``validation.json`` and JUnit ``validation.xml``: ``write_validation_json``,
  ``write_validation_xml``
- ``publish``                  what every report stage writes, and its manifest: ``publish``, ``log_verdict``
- ``part``                     one pipeline's report as a value: its params, inputs and the functions making
  its pieces: ``ReportPart``, ``Inputs``, ``FigureList``
- ``linear_map_criteria``      a linear-map experiment's criteria: ``evaluate_linear_map``
- ``linear_map_figures``       its figures: ``linear_map_figures``
- ``linear_map_recording``     its recording: ``write_linear_map_recording``
- ``linear_map_markdown``      its report: ``write_linear_map_report``
- ``linear_map_part``          its ``[report_linear_map]`` params and part: ``ReportLinearMapParams``, ``PART``
- ``structure_map_criteria``   a nonlinear-map experiment's criteria: ``evaluate_structure_map``
- ``structure_map_figures``    its figures: ``structure_map_figures``
- ``structure_map_recording``  its recording: ``write_structure_map_recording``
- ``structure_map_markdown``   its report: ``write_structure_map_report``
- ``structure_map_part``       its ``[report_structure_map]`` params and part: ``ReportStructureMapParams``,
  ``PART``
- ``recorded_walk_criteria``   a recorded walk's criteria on any legged robot: ``evaluate_recorded_walk``
- ``recorded_walk_figures``    its figures: ``recorded_walk_figures``
- ``recorded_walk_recording``  its recording: ``write_recorded_walk_recording``
- ``recorded_walk_markdown``   its report and key figures: ``write_recorded_walk_report``,
  ``recorded_walk_key_figures``
- ``recorded_walk_robustness`` the field's pushes, model errors, hybrid starts, corners and slices:
  ``robustness_criteria``, ``hybrid_criteria``, ``hybrid_corner_criteria``, ``fig_pushes``
- ``recorded_walk_part``       its ``[report]`` params and part: ``RecordedReportParams``, ``PART``; the same
  report of a core motion retargeted from a clip: ``CLIP_PART``
- ``clip_criteria``            that report's rows on the clip: ``clip_motion_criteria``, ``clip_field_criteria``
- ``knot_clock``               a core motion's phase at each knot: ``knot_phases``, ``reference_clock``
- ``core_basin_figure``        the basin-map slices on the hybrid model: ``fig_core_basin``
- ``orbit_figure``             figs. 4.14 / 5.6, the orbit against the field's PyBullet run: ``fig_orbit``,
  ``orbit_axes``, ``orbit_distance``
- ``baseline_figure``          fig. 5.5, the baseline's field against the optimised motion's: ``fig_baseline_field``
- ``robot_drawing``            a robot as line segments from Pinocchio's forward kinematics: ``segments``
"""
__all__ = ["baseline_figure", "claims", "clip_criteria", "core_basin_figure", "criteria", "figures", "knot_clock", "linear_map_criteria", "linear_map_figures",
           "linear_map_markdown", "linear_map_part", "linear_map_recording", "markdown", "orbit_figure", "part",
           "publish",
           "recorded_walk_criteria", "recorded_walk_figures", "recorded_walk_markdown", "recorded_walk_part",
           "recorded_walk_recording", "recorded_walk_robustness", "recording", "robot_drawing",
           "structure_map_criteria", "structure_map_figures", "structure_map_markdown", "structure_map_part",
           "structure_map_recording", "validation_files"]
