"""Stage ``simulate_linear_map``: PyBullet runs of the source body under its own field, the
target body under the mapped controller (thesis 3.13) and, as the control case, the target under
the source's field unchanged; plus the exact check of the map on the linear models
(``pipeline.linear.map_runs``)."""
from __future__ import annotations

from typing import Annotated, Any, Mapping

import numpy as np
from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.linear.map_runs import (LinearMapSimulation, MappedRun, figures_of, mapped_controller,
                                      model_check)
from pipeline.params import Fraction, stage_params
from pipeline.robots.registry import urdf_path
from pipeline.robots.smooth_system import smooth_names
from pipeline.sim.smooth_bullet import SmoothBulletSettings, simulate_smooth_pybullet
from pipeline.sim.starts import initial_states


@stage_params("simulate_linear_map")
class SimulateLinearMapParams:
    """``[simulate_linear_map]``.

    Attributes:
        cycles: simulated reference periods per run.
        perturbations: perturbed starts besides the reference start, for the source and (mapped
            through T) for the target; fraction: their size, a fraction of each coordinate's
            amplitude (``pipeline.sim.starts``).
        substeps: physics steps per control period (the control period is the field's step P/N).
        model_check_cycles: periods of the exact linear-model check.
    """

    cycles: Annotated[int, Field(ge=2)] = 40
    perturbations: Annotated[int, Field(ge=0, le=16)] = 4
    fraction: Fraction = 0.10
    substeps: Annotated[int, Field(ge=1)] = 10
    model_check_cycles: Annotated[int, Field(ge=1)] = 10


def run(params: SimulateLinearMapParams, inputs: Mapping[str, Any], ctx: StageContext) -> LinearMapSimulation:
    models = inputs["linear_models"]
    motion = inputs["regulated_motion"]
    field = inputs["fit_smooth_field"].field
    m = inputs["map_linear"]
    source, target = models.source.name, models.target.name
    settings = SmoothBulletSettings(duration_s=params.cycles * motion.period_s,
                                    control_period_s=motion.dt_s, substeps=params.substeps,
                                    log_every=max(1, params.substeps // 2))
    starts = initial_states(motion.x, params.perturbations, params.fraction)
    mapped_ref = m.map_state(motion.x)
    sampled, continuous = mapped_controller(field, m)
    plan = ([(label, source, "own", x0, motion.x) for label, x0 in starts]
            + [(label, target, "mapped", m.map_state(x0), mapped_ref) for label, x0 in starts]
            + [("reference", target, "unchanged", motion.x[0], mapped_ref)])
    runs = []
    with ctx.progress("PyBullet runs", total=len(plan)) as bar:
        for label, body, controller, x0, ref in plan:
            if controller == "mapped":
                rollout = simulate_smooth_pybullet(body, sampled, x0, settings, continuous=continuous)
            else:
                rollout = simulate_smooth_pybullet(body, field, x0, settings)
            fig = figures_of(rollout, ref, motion.period_s)
            runs.append(MappedRun(label=label, body=body, controller=controller, engine=rollout.engine,
                                  x0=np.asarray(x0, dtype=float), rollout=rollout, reference=ref, figures=fig))
            bar.advance(1)
            ctx.log(f"simulate_linear_map {body} ({controller}, {label}): "
                    + (f"diverged at {rollout.t_s[-1]:.2f} s ({rollout.reason})" if rollout.diverged else "bounded")
                    + f", {fig.cycles} cycles, period {fig.period_s:.4f} s (reference {motion.period_s:.4f} s), "
                    f"orbit RMS {fig.orbit_rms_fraction:.3g}, final distance {fig.final_distance:.3g}")
    check = model_check(motion, models.source, models.target, field, m, params.model_check_cycles)
    ctx.log(f"simulate_linear_map: linear models, |ξ − T x| ≤ {check['max_abs_error']:.2e} "
            f"({check['max_relative_error']:.2e} of the orbit) over {check['cycles']} periods")
    return LinearMapSimulation(runs=tuple(runs), model_check=check, reference_period_s=motion.period_s,
                               settings={"cycles": params.cycles, "control_period_s": motion.dt_s,
                                         "substeps": params.substeps, "perturbations": params.perturbations,
                                         "fraction": params.fraction})


def _files(params: SimulateLinearMapParams) -> dict:
    return {f"robot {name}": urdf_path(name) for name in smooth_names()}


STAGE = Stage(name="simulate_linear_map", version=1, params=SimulateLinearMapParams,
              inputs=("linear_models", "regulated_motion", "fit_smooth_field", "map_linear"),
              output=LinearMapSimulation, run=run, files=_files)
