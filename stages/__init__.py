"""The pipeline's stages, one module each, and the stage chains (pipelines) experiments run.

    tapdance:   import_motion → reduce → optimise → fit_field → simulate → report

An experiment picks its chain with the top-level key ``pipeline = "…"`` (default ``DEFAULT``).
Each module declares ``STAGE`` (``pipeline.engine.stage.Stage``): its name (the table of its
params in experiment files), version, params dataclass, inputs, output type and run function.
A stage shared by two chains is the same object, so its cached artefacts serve both.
"""
from stages import fit_field, import_motion, optimise, reduce, report, simulate

TAPDANCE = (import_motion.STAGE, reduce.STAGE, optimise.STAGE, fit_field.STAGE, simulate.STAGE,
            report.STAGE)

PIPELINES = {"tapdance": TAPDANCE}
DEFAULT = "tapdance"
PIPELINE = TAPDANCE  # the default chain
