"""The pipeline's stages, one module each, and the stage chains (pipelines) experiments run.

    tapdance:    import → reduce → contact_schedule → optimise → fit_core_field → validate_field
                 → baseline_field → hybrid_basin → track → report (a clip on any robot description,
                 entirely on the core: the clock-free field, its PyBullet validation, the field of
                 the unoptimised baseline (thesis fig. 5.5) and the random starts on the Pinocchio
                 hybrid model; ``report`` — ``stages.report.CLIP_CORE_STAGE`` — the core report
                 with the clip's rows)
    linear-map:  linear_models → regulated_motion → fit_smooth_field → map_linear
                 → simulate_linear_map → report_linear_map
    tapdance-map: import → reduce → contact_schedule → optimise → fit_field → map_structure
                 → simulate_structure_map → report_structure_map (the thesis' ch. 3 maps between two
                 two-link bodies: ``fit_field`` is the two-link field the maps are built on)
    biped:       import_markers → reduce → gait_schedule → optimise → fit_core_field → validate_field
                 → hybrid_basin → track → report (a recorded walk on a legged robot: the same core
                 stages after the markers' import and gait schedule; ``report`` the recorded walk's
                 report — ``stages.report.RECORDED_STAGE``: the optimised motion checked against the
                 robot's description and the gait schedule, the field's runs, the yardstick)

An experiment picks its chain with the top-level key ``pipeline = "…"`` (default ``DEFAULT``).
Each module declares ``STAGE`` (``pipeline.engine.stage.Stage``): its name (the table of its
params in experiment files), version, params dataclass, inputs, output type and run function.
Every chain ends with a report stage of ``stages.report``, made by ``report.report_stage`` from
the chain's ``ReportPart`` (``pipeline.report.part``): ``CLIP_CORE_STAGE``, ``RECORDED_STAGE``,
``LINEAR_MAP_STAGE``, ``STRUCTURE_MAP_STAGE``.
A stage shared by two chains is the same object, so its cached artefacts serve both.
"""
from pipeline.experiment import DEFAULT_PIPELINE
from stages import (baseline_field, contact_schedule, fit_core_field, gait_schedule, hybrid_basin, import_markers,
                    fit_field, fit_smooth_field, import_motion, linear_models, map_linear, map_structure, optimise,
                    reduce, regulated_motion, report, simulate_linear_map, simulate_structure_map, track,
                    validate_field)

TAPDANCE = (import_motion.STAGE, reduce.STAGE, contact_schedule.STAGE, optimise.STAGE, fit_core_field.STAGE,
            validate_field.STAGE, baseline_field.STAGE, hybrid_basin.STAGE, track.STAGE, report.CLIP_CORE_STAGE)

LINEAR_MAP = (linear_models.STAGE, regulated_motion.STAGE, fit_smooth_field.STAGE, map_linear.STAGE,
              simulate_linear_map.STAGE, report.LINEAR_MAP_STAGE)

TAPDANCE_MAP = (import_motion.STAGE, reduce.STAGE, contact_schedule.STAGE, optimise.STAGE, fit_field.STAGE, map_structure.STAGE,
                simulate_structure_map.STAGE, report.STRUCTURE_MAP_STAGE)

BIPED = (import_markers.STAGE, reduce.RECORDED_STAGE, gait_schedule.STAGE, optimise.RECORDED_STAGE,
         fit_core_field.STAGE, validate_field.STAGE, hybrid_basin.STAGE, track.STAGE, report.RECORDED_STAGE)

PIPELINES = {"tapdance": TAPDANCE, "linear-map": LINEAR_MAP, "tapdance-map": TAPDANCE_MAP, "biped": BIPED}
DEFAULT = DEFAULT_PIPELINE  # "tapdance": what an experiment without a ``pipeline`` key runs
