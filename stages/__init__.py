"""The pipeline's stages, one module each, in execution order.

    import → reduce → optimise → fit_field → simulate → report

Each module declares ``STAGE`` (``pipeline.engine.stage.Stage``): its name (the table of its
params in experiment files), version, params dataclass, inputs, output type and run function.
"""
from stages import fit_field, import_motion, optimise, reduce, report, simulate

PIPELINE = (import_motion.STAGE, reduce.STAGE, optimise.STAGE, fit_field.STAGE, simulate.STAGE,
            report.STAGE)
