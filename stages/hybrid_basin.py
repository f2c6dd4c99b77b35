"""Stage ``hybrid_basin``: the clock-free field's random starts on the Pinocchio hybrid model.

The field ``validate_field`` chose among ``fit_core_field``'s candidates runs from the motion's
first knot and from ``starts`` random starts on the hybrid model of the robot's description
(``pipeline.sim.core_hybrid``: the constrained dynamics of each contact mode, touchdowns as located
events with the inelastic impact map, lift-offs where the leaving point's normal force reaches
zero, falls with their reasons). A sticking point slips against the floor's μ (the robot's
description, ``[floor] friction_mu``), not the motion's: an ``[optimise] friction_mu`` below the
floor's is a margin the optimiser kept, which the floor does not share. The starts are
``pipeline.sim.perturbed_starts``' (uniform within ± ``perturbation_fraction`` of each coordinate's
amplitude, from ``perturbation_seed``, put back on the stance contacts): with ``validate_field``'s
seed and fraction, its PyBullet starts are the first of these. A run counts the cycles it completed
(passes through the schedule's modes, each lasting at least half the period) and stops once it has
``cycles`` of them, or after twice as many periods of run time. The runs go to the sweep backend
(``pipeline.sim.sweep``). The report decides what passes.

Cost, measured: 0.21–0.23 s of one core per simulated second at a 1 ms RK4 step on the tap dancer
(``pipeline.sim.core_hybrid``); ``tapdance-small``'s stage — 100 starts and 16 corners of 30 cycles
and 50 grid points of 10, about 5 200 simulated seconds, every run surviving but 4 grid points —
took 8 min 20 s on two cores. The two-link model's sweep (``pipeline.sim.batch_hybrid``) is
vectorised over starts and cheaper still.

Basin-map slices (``slices``; ``pipeline.sim.core_basin_slices``): for each pair of state
coordinates (``"q:<joint>"`` a joint's position, ``"v:<joint>"`` its velocity, joints of the robot's
description), a ``slice_points`` × ``slice_points`` grid over ± ``slice_fraction`` of their
amplitudes around the start knot, every other coordinate at the start knot's value, each start put
back on the stance contacts as the random starts are; a grid point whose contacts cannot be put
back, that starts inside the floor, or that the placement moves off its grid point, is recorded
as such and not run (``pipeline.sim.core_basin_slices``). A name that
is not a coordinate of the robot is a ``ParamError`` before anything runs. The grid points run
``slice_cycles`` cycles (0: ``cycles``) with the random starts' other settings, in the same sweep.
A grid point costs what a random start does of the same cycles. Runs that fall early cost less;
one that neither falls nor completes its cycles runs twice a survivor's periods.

Where the starts are drawn (``start_phase_fraction``): around the first knot (0, the default) or a
later knot of the first phase (0.5: its middle), the random starts, the box's corners and the
slices alike; the run starts in the first mode. On the tap dancer the first knot is its touchdown,
both feet on the floor: a tilt draw there lifts one foot or pushes it into the floor (put back
resting, its velocity zeroed), so the draws are not a box around the orbit's state; at the middle
of the first phase one foot holds and the others are in the air (README "Robustness").

Box corners (``corners``: joints of the robot's description, at most
``box_corners.MAX_JOINTS``): the 2^(2k) corners of the ± ``perturbation_fraction`` box on those
joints' positions and velocities, the other coordinates at the start knot's
(``pipeline.sim.box_corners``), run in the same sweep; a corner the placement on the contacts
changes is recorded and not run.

``starts = 0``, no ``corners`` and no ``slices`` (the defaults) run nothing: the report then has no
hybrid rows.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from pipeline.engine.stage import Stage, StageContext
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.params import Check, Count, Refusal, stage_params
from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import family_files
from pipeline.sim.core_hybrid import (CoreHybridOutcome, CoreHybridSettings, CoreHybridTask, FallLimits,
                                      hybrid_tasks, run_task)
from pipeline.sim.box_corners import BoxCorners, corner_results, plan_corners
from pipeline.sim.core_basin_slices import KINDS, CoreBasinSlice, plan_slices, slice_results
from pipeline.sim.perturbed_starts import draw_perturbed_starts, start_knot
from pipeline.sim.sweep import backend_from_environment, run_tasks
from stages.fit_core_field import CoreFieldOutput
from stages.validate_field import FieldValidation


SliceName = Annotated[str, Check('"q:<joint>" or "v:<joint>"',
                                lambda s: s.partition(":")[0] in KINDS and bool(s.partition(":")[2]))]
"""A state coordinate of a slice: a joint's position ("q:tilt" [m or rad]) or velocity ("v:tilt"
[m/s or rad/s]); the joint is checked against the robot's description when the stage runs."""


@stage_params("hybrid_basin")
class HybridBasinParams:
    """starts: random starts (0: none run); cycles: cycles a run must complete [cycles], the
    random starts' and the box corners'; slice_cycles: the slices' grid points' (0: ``cycles``);
    perturbation_fraction, perturbation_seed,
    discard_resting, start_phase_fraction: the draws (as ``[validate_field]``'s); corners: joints
    whose box corners run (module docstring; empty: none); step_s: the integration step [s];
    method: "rk4" or "euler" (``core_hybrid``); slices: pairs of state coordinates, each
    ``"q:<joint>"`` (position [m or rad]) or ``"v:<joint>"`` (velocity [m/s or rad/s]), one
    basin-map slice per pair (empty: none);
    slice_points: grid points per axis of a slice (odd: the start knot is the grid's middle);
    slice_fraction: the grid's half-width, a fraction of each coordinate's amplitude (0: the
    ``perturbation_fraction``)."""

    starts: Count = 0
    cycles: Annotated[int, Field(ge=1, le=1000)] = 10
    slice_cycles: Annotated[int, Field(ge=0, le=1000)] = 0
    perturbation_fraction: Annotated[float, Field(gt=0, le=1)] = 0.1
    perturbation_seed: int = 0
    discard_resting: bool = False
    start_phase_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.0
    corners: tuple[str, ...] = ()
    step_s: Annotated[float, Field(gt=0, le=0.01)] = 0.001
    method: Literal["rk4", "euler"] = "rk4"
    slices: tuple[tuple[SliceName, SliceName], ...] = ()
    slice_points: Annotated[int, Check("an odd integer from 3 to 51", lambda n: 3 <= n <= 51 and n % 2 == 1)] = 7
    slice_fraction: Annotated[float, Field(ge=0, le=1)] = 0.0

    @model_validator(mode="after")
    def _two_coordinates(self):
        for k, (a, b) in enumerate(self.slices):
            if a == b:
                raise Refusal(f"slices[{k}]", "must name two different coordinates", [a, b])
        return self

    @property
    def grid_fraction(self) -> float:
        """The slices' half-width as a fraction of the amplitudes (``slice_fraction``, or the
        ``perturbation_fraction`` when it is 0)."""
        return float(self.slice_fraction or self.perturbation_fraction)

    @property
    def grid_cycles(self) -> int:
        """The cycles a slice's grid point must complete (``slice_cycles``, or ``cycles`` when 0)."""
        return int(self.slice_cycles or self.cycles)


@dataclass(frozen=True)
class HybridBasin:
    """The runs on the hybrid model: ``reference`` from the first knot, ``outcomes`` from the
    random starts in draw order; the draws asked for, their seed and fraction, those discarded
    inside the floor and those whose contacts could not be put back (missing ones count as fallen
    in the report); the cycles asked for, the field's σ, ε and pull-back horizon j (0: not
    recorded); ``slices``: the basin-map slices (``CoreBasinSlice``; empty: none asked for);
    ``resting``: the labels of the random starts put back resting on a point the first phase leaves
    inactive (``perturbed_starts.place_on_contacts``: a draw that took it below the floor; its
    velocity is zeroed, which on the tap dancer holds the base still on both feet);
    ``resting_discarded``: the draws redrawn for that (``discard_resting``); ``start_knot``: the
    knot the starts were drawn around; ``corners``: the box's corners (None: not asked for)."""

    robot: str
    reference: CoreHybridOutcome | None
    outcomes: tuple
    requested: int
    seed: int
    fraction: float
    discarded: int
    unprojected: int
    cycles_asked: int
    blend_width: float
    input_ridge: float
    horizon: int = 0
    slices: tuple[CoreBasinSlice, ...] = ()
    resting: tuple[str, ...] = ()
    resting_discarded: int = 0
    start_knot: int = 0
    corners: BoxCorners | None = None

    def survivors(self, min_cycles: int) -> int:
        """Random starts that completed ``min_cycles`` cycles."""
        return sum(int(o.cycles >= min_cycles) for o in self.outcomes)


def run(params: HybridBasinParams, ctx: StageContext, *, optimise: OptimiseOutput,
        fit_core_field: CoreFieldOutput, validate_field: FieldValidation) -> HybridBasin:
    motion = optimise.optimised
    candidates = tuple(fit_core_field.candidates) or (fit_core_field.field,)
    field = candidates[validate_field.chosen]
    ask = dict(robot=motion.robot, requested=params.starts, seed=params.perturbation_seed,
               fraction=params.perturbation_fraction, cycles_asked=params.cycles,
               blend_width=float(field.blend_width), input_ridge=float(field.settings.input_ridge),
               horizon=int(field.settings.j))
    if params.starts == 0 and not params.slices and not params.corners:
        return HybridBasin(reference=None, outcomes=(), discarded=0, unprojected=0, **ask)
    mb = load_multibody(motion.robot)
    knot = start_knot(motion, params.start_phase_fraction)
    plans = plan_slices(mb, motion, params.slices, params.slice_points, params.grid_fraction, knot=knot)
    box = plan_corners(mb, motion, params.corners, params.perturbation_fraction, knot)
    names = tuple(motion.contact_names)
    def settings_for(cycles: int) -> CoreHybridSettings:
        return CoreHybridSettings(duration_s=2.0 * cycles * float(motion.period_s), step_s=params.step_s,
                                  control_period_s=float(np.mean(np.diff(motion.t_s))), log_every=1000,
                                  limits=FallLimits(friction_mu=float(mb.description.friction_mu)),
                                  max_cycles=cycles, method=params.method)

    settings = settings_for(params.cycles)
    drawn = draw_perturbed_starts(mb, motion, params.starts, params.perturbation_fraction, params.perturbation_seed,
                                  discard_resting=params.discard_resting, knot=knot)
    corners = list(box.runs) if box is not None else []
    grid = [s for plan in plans for s in plan.runs]
    backend = backend_from_environment()
    workers = 1 if backend.kind == "serial" else backend.processes
    # one sweep: the starts and corners, then the grid points (their own cycles)
    tasks = (hybrid_tasks(motion.robot, names, optimise.schedule, field, list(drawn.starts) + corners, settings,
                          workers)
             + hybrid_tasks(motion.robot, names, optimise.schedule, field, grid, settings_for(params.grid_cycles),
                            workers))
    with ctx.progress(f"hybrid model, {motion.robot}: the field from the first knot, {len(drawn.starts)} "
                      f"random starts at knot {knot} and {len(corners)} box corners (up to {params.cycles} "
                      f"cycles each), {len(grid)} grid points of {len(plans)} slices (up to "
                      f"{params.grid_cycles})", total=None):
        reference = run_task(CoreHybridTask(motion.robot, names, optimise.schedule, field,
                                            (("first knot", np.asarray(motion.q[0], float),
                                              np.asarray(motion.v[0], float)),), settings))[0]
        runs = tuple(o for part in run_tasks(run_task, tasks, backend) for o in part)
    n, m = len(drawn.starts), len(drawn.starts) + len(corners)
    outcomes, slices = runs[:n], slice_results(plans, runs[m:], params.grid_cycles)
    out = HybridBasin(reference=reference, outcomes=outcomes, discarded=drawn.discarded,
                      unprojected=drawn.unprojected, slices=slices,
                      resting=tuple(s.label for s in drawn.starts if s.resting),
                      resting_discarded=drawn.resting_discarded, start_knot=knot,
                      corners=corner_results(box, runs[n:m], params.cycles) if box is not None else None, **ask)
    falls: dict[str, int] = {}
    for o in outcomes:
        if o.fell:
            falls[o.fall_kind] = falls.get(o.fall_kind, 0) + 1
    ctx.log(f"hybrid_basin: first knot {reference.cycles} cycles"
            + (f" (fell at {reference.fall_time_s:.2f} s: {reference.fall_reason})" if reference.fell else "")
            + f"; {out.survivors(params.cycles)} of {params.starts} random starts (seed {params.perturbation_seed}, "
            f"±{params.perturbation_fraction:g}, at knot {knot}) completed {params.cycles} cycles; falls by kind "
            f"{falls}; "
            f"{len(out.resting)} put back resting on a point the first phase leaves inactive, "
            f"{drawn.resting_discarded} draws redrawn for it; cycles {[o.cycles for o in outcomes]}")
    if out.corners is not None:
        ctx.log(f"hybrid_basin: box corners on {', '.join(params.corners)} (±{params.perturbation_fraction:g}): "
                f"{out.corners.survivors} of {out.corners.points} completed {params.cycles} cycles; by kind "
                f"{out.corners.kind_counts() or 'none'}")
    for sl in slices:
        ctx.log(f"hybrid_basin: slice {sl.title} (±{sl.fraction:g} of the amplitudes, "
                f"{len(sl.values_a)} × {len(sl.values_b)}): {sl.survivors} of {sl.points} grid points completed "
                f"{params.grid_cycles} cycles; by kind {sl.kind_counts() or 'none'}")
    return out


def data_files(params: HybridBasinParams) -> dict:
    """Every legged robot's URDF and description (the model reads them; the robot is named by the
    input)."""
    return family_files("legged")


STAGE = Stage.from_function(run, name="hybrid_basin", version=6, params=HybridBasinParams, output=HybridBasin,
                            files=data_files)
