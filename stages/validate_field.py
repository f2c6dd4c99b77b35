"""Stage ``validate_field``: the clock-free field of ``fit_core_field`` in PyBullet, from the
motion's first knot and from random perturbed starts, beside the same law with a clock.

Both controllers (``pipeline.sim.field_runs``) run in a ``BulletWorld`` of the robot (the same
URDF, contact kinds as friction, the 0.5 ms step) for ``cycles`` periods; the field is sampled at
the motion's mean interval. The perturbed starts are ``pipeline.sim.perturbed_starts``' (uniform
within ± ``perturbation_fraction`` of each coordinate's amplitude, from ``perturbation_seed``,
put back on the stance contacts), the same draws for both controllers, around the first knot or,
with ``start_phase_fraction``, a later knot of the first phase (the clocked law's clock then starts
at that knot's time); the runs go to the sweep backend (``pipeline.sim.sweep``). The report decides
what passes.

When ``fit_core_field`` built several candidates and ``selection_starts`` > 0, the field is first
chosen among them in PyBullet on starts of its own (``selection_seed``, which must differ from
``perturbation_seed``): each candidate runs ``selection_cycles`` periods from the first knot and
from those starts, and the one with the most runs that keep the gait wins — no fall, and at least
``selection_cycles`` − 1 cycles walked (one cycle of allowance for a field on its own pace, as a
pushed run is allowed, ``pipeline.sim.core_pushes``) — ties: the most cycles walked in all, then
the first candidate. (Counting only runs that walk every period, as before, chose a fast but
fragile field on the tap dancer: of 18 candidates, j 100, σ 0.3, ε 3, which walked 10 cycles from
1 of its 6 selection starts and fell from 3, over j 100, σ 0.1 candidates that walked 8–9 from
all 6; the chosen one then walked 30 cycles from 2 of the 20 validation starts, the one chosen now
from 10.) The validation's starts are then drawn afresh from ``perturbation_seed``, so the
perturbed count the report gates on is on starts the choice has not seen (the first knot, the
motion's own start, is in both).

Robustness trials (off by default; ``pipeline.sim.core_pushes``, ``pipeline.sim.core_disturbances``),
on the chosen field from the first knot: for each phase of ``push_phases`` and each direction (+x,
−x), the largest impulse on the base link's (or ``push_link``'s) centre of mass recovered, bisected
on [0, ``push_max_ns``] N·s in ``push_iterations`` halvings, the push at run time
(``push_after_cycles`` + phase) periods or, with ``push_timing = "body"``, at the first instant
after ``push_after_cycles`` periods at which the body's own phase passes the phase (a field on its
own pace drifts from the motion's clock), the run going on for ``recovery_cycles`` periods after
the push's one (recovered: no fall, and the unpushed run's cycles less one walked over the run);
and with ``model_errors`` the six model errors (all masses ×(1 ∓ ``mass_fraction``), the base link's
alone, friction ×(1 ∓ ``friction_fraction``)), each run ``cycles`` periods. They go to the sweep
backend too; the report decides what passes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.params import Count, PositiveFinite, stage_params
from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import family_files
from pipeline.sim.body_phase import BodyClock
from pipeline.sim.core_disturbances import core_model_errors
from pipeline.sim.core_pushes import (CorePushTask, FieldTrial, ModelErrorTask, run_core_push_search,
                                      run_model_error, run_unpushed)
from pipeline.sim.field_runs import ClockedLaw, FieldLaw, WalkRun, run_law
from pipeline.sim.multibody_bullet import BulletWorld
from pipeline.sim.perturbed_starts import draw_perturbed_starts, start_knot
from pipeline.sim.push_energy import standing_contact
from pipeline.sim.sweep import backend_from_environment, run_tasks
from stages.fit_core_field import CoreFieldOutput

CONTROLLERS = ("field", "clocked")
"""The clock-free field, and its pieces on a clock (the comparison)."""


@stage_params("validate_field")
class ValidateFieldParams:
    """cycles: periods of run time per run; perturbed_starts, perturbation_fraction,
    perturbation_seed, discard_resting, start_phase_fraction: the random starts (as ``[track]``'s;
    ``discard_resting``: a draw that comes to rest on a point the first phase leaves inactive is
    redrawn; ``start_phase_fraction``: where in the first phase they are drawn, 0 its first knot,
    0.5 its middle, ``pipeline.sim.perturbed_starts.start_knot``; the selection's starts as well);
    log_every: physics steps per logged sample; selection_starts, selection_seed, selection_cycles: the choice among the
    candidates (module docstring; 0 starts: the first candidate). Robustness trials (module
    docstring): push_phases (empty: no pushes), push_max_ns [N·s], push_iterations,
    push_after_cycles, recovery_cycles, push_link ("" the base link), push_timing ("clock": at run
    time (k + φ) T; "body": at the first instant after k T at which the unpushed run's own phase
    passes φ, ``pipeline.sim.body_phase``), push_mid_stance (pushes at the middle of each phase
    that stands on one sticking point as well, ``mid_stance_phases``); model_errors, mass_fraction,
    friction_fraction."""

    cycles: Annotated[int, Field(ge=1, le=1000)] = 30
    perturbed_starts: Count = 5
    perturbation_fraction: Annotated[float, Field(gt=0, le=1)] = 0.1
    perturbation_seed: int = 0
    discard_resting: bool = False
    start_phase_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.0
    log_every: Annotated[int, Field(ge=1)] = 20
    selection_starts: Count = 0
    selection_seed: int = 1
    selection_cycles: Annotated[int, Field(ge=1, le=1000)] = 10
    push_phases: tuple[Annotated[float, Field(ge=0, lt=1)], ...] = ()
    push_max_ns: PositiveFinite = 0.5
    push_iterations: Annotated[int, Field(ge=0, le=20)] = 6
    push_after_cycles: Annotated[int, Field(ge=1, le=1000)] = 3
    recovery_cycles: Annotated[int, Field(ge=1, le=1000)] = 10
    push_link: str = ""
    push_timing: Literal["clock", "body"] = "clock"
    push_mid_stance: bool = False
    model_errors: bool = False
    mass_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.10
    friction_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.30

    def __post_init__(self) -> None:
        if self.selection_starts and self.selection_seed == self.perturbation_seed:
            raise ValueError(f"selection_seed = perturbation_seed = {self.selection_seed}: the field would be "
                             f"chosen on the very starts it is validated on")


@dataclass(frozen=True)
class FieldValidation:
    """Runs by controller (``CONTROLLERS``): the reference start first, then the perturbed starts
    in draw order; the draws' seed and fraction, the draws discarded inside the floor, the
    motion's period [s] and travel per period [m]; the choice among the candidates (one row per
    candidate: its σ, ε, cycles per selection run) and the chosen candidate's index; the starts
    asked for and the draws whose contacts could not be put back (a motion that does not hold
    its own contacts: fewer starts than asked, the missing ones count as not survived). The
    robustness trials, when run (module docstring): ``pushes`` one ``CorePushSearch`` per phase and
    direction (phases in order, +x then −x) with the bisection's settings, and ``model_errors`` one
    ``WalkRun`` per model error (its label the error's) with the fractions; empty when not run.
    ``perturbation_resting``: the labels of the perturbed starts put back resting on a point the
    first phase leaves inactive (``perturbed_starts.place_on_contacts``);
    ``perturbation_resting_discarded``: the draws redrawn for that (``discard_resting``);
    ``perturbation_knot``: the knot the perturbed starts were drawn around (0: the first)."""

    robot: str
    runs: dict
    cycles_asked: int
    perturbation_seed: int
    perturbation_fraction: float
    perturbation_discarded: int
    period_s: float
    travel_m: float
    selection: tuple = ()
    chosen: int = 0
    perturbation_requested: int = 0
    perturbation_unprojected: int = 0
    pushes: tuple = ()
    push_max_ns: float = float("nan")
    push_iterations: int = 0
    push_after_cycles: int = 0
    recovery_cycles: int = 0
    push_link: str = ""
    push_timing: str = "clock"
    model_errors: tuple = ()
    mass_fraction: float = float("nan")
    friction_fraction: float = float("nan")
    perturbation_resting: tuple = ()
    perturbation_resting_discarded: int = 0
    perturbation_knot: int = 0

    def survivors(self, controller: str, min_cycles: int) -> int:
        """Perturbed starts of ``controller`` that walked ``min_cycles`` cycles."""
        return sum(int(r.cycles >= min_cycles) for r in self.runs[controller][1:])


@dataclass(frozen=True)
class _Task:
    robot: str
    field: Any
    dt_s: Any
    controller: str
    label: str
    q0: Any
    v0: Any
    cycles: float
    period_s: float
    travel_m: float
    log_every: int
    reference_q: Any = None
    clock_start_s: float = 0.0


def _run(task: _Task) -> WalkRun:
    """One run in its own world (a sweep task: module level, picklable)."""
    if task.controller == "field":
        law = FieldLaw(task.field, task.period_s / len(task.dt_s))
    else:
        law = ClockedLaw(task.field, task.dt_s, task.clock_start_s)
    with BulletWorld(task.robot) as world:
        return run_law(world, law, task.label, task.q0, task.v0, task.cycles, task.period_s,
                       task.travel_m, task.log_every, task.reference_q)


def _choose(params: ValidateFieldParams, motion, candidates: tuple, dt_s, ctx: StageContext) -> tuple[int, tuple]:
    """(index of the chosen candidate, the selection table) — module docstring."""
    if params.selection_starts == 0 or len(candidates) < 2:
        return 0, ()
    drawn = draw_perturbed_starts(load_multibody(motion.robot), motion, params.selection_starts,
                                  params.perturbation_fraction, params.selection_seed,
                                  discard_resting=params.discard_resting,
                                  knot=start_knot(motion, params.start_phase_fraction))
    starts = [("reference", motion.q[0], motion.v[0])] + [(s.label, s.q0, s.v0) for s in drawn.starts]
    tasks = [_Task(motion.robot, f, dt_s, "field", label, q0, v0, float(params.selection_cycles),
                   float(motion.period_s), float(motion.travel_m), 1000, np.asarray(motion.q))
             for f in candidates for label, q0, v0 in starts]
    with ctx.progress(f"choose the field: {len(candidates)} candidates × {len(starts)} starts (seed "
                      f"{params.selection_seed}), {params.selection_cycles} periods", total=len(tasks)) as bar:
        results = run_tasks(_run, tasks, backend_from_environment(), on_result=lambda i, r: bar.advance(1))
    n = len(starts)
    table = []
    for k, f in enumerate(candidates):
        runs = results[k * n:(k + 1) * n]
        cycles = [r.cycles for r in runs]
        kept = sum(not r.run.fell and r.cycles >= params.selection_cycles - 1 for r in runs)
        table.append({"j": f.settings.j, "blend_width": f.blend_width, "input_ridge": f.settings.input_ridge,
                      "cycles": cycles, "fell": [bool(r.run.fell) for r in runs], "kept": kept})
        ctx.log(f"validate_field choice: j {f.settings.j}, σ {f.blend_width:g}, ε {f.settings.input_ridge:g}: "
                f"cycles {cycles}, {kept} of {n} keep the gait")
    best = max(range(len(table)), key=lambda k: (table[k]["kept"], sum(table[k]["cycles"]), -k))
    return best, tuple(table)


def mid_stance_phases(motion) -> tuple[float, ...]:
    """The phases [cycle fraction from the first knot] of the middle (in time) of each phase of the
    motion that stands on one sticking point — the contacts carrying a normal force at its
    middle knot (``push_energy.standing_contact``)."""
    mb = load_multibody(motion.robot)
    t = np.asarray(motion.t_s, float)
    forces = np.asarray(motion.contact_forces_n)
    out = []
    for a, b in zip(motion.phase_start, motion.phase_end):
        a, b = int(a), int(b)
        k = (a + b) // 2
        loaded = [c for c, f in zip(motion.contact_names, forces[k, :, 1]) if f > 0.0] if forces.size else []
        if standing_contact(mb, loaded) is not None:
            out.append(float(((0.5 * (t[a] + t[b]) - t[0]) / float(motion.period_s)) % 1.0))
    return tuple(out)


def _robustness(params: ValidateFieldParams, motion, field, dt_s, ctx: StageContext) -> dict:
    """The push bisections and the model-error runs of the chosen field (module docstring), as
    ``FieldValidation`` fields; {} when neither is asked."""
    mid = mid_stance_phases(motion) if params.push_mid_stance else ()
    phases = [(float(ph), False) for ph in params.push_phases] + [(ph, True) for ph in mid]
    if not phases and not params.model_errors:
        return {}
    body_clock = None
    if params.push_timing == "body":
        base = load_multibody(motion.robot).base_index
        body_clock = BodyClock(np.hstack([motion.q, motion.v]), np.asarray(motion.t_s, float),
                               drop=(base[0],) if base else ())
    trial = FieldTrial(motion.robot, field, float(motion.period_s) / len(dt_s), motion.q[0], motion.v[0],
                       float(motion.period_s), float(motion.travel_m), np.asarray(motion.q), params.log_every,
                       body_clock)
    out: dict = {}
    if phases:
        with ctx.progress(f"PyBullet, {motion.robot}: the run the pushes are judged against", total=None):
            unpushed = run_unpushed(trial, params.push_after_cycles, params.recovery_cycles)
        tasks = [CorePushTask(trial, d, ph, float(params.push_max_ns), params.push_iterations,
                              params.push_after_cycles, params.recovery_cycles, params.push_link, unpushed, middle)
                 for ph, middle in phases for d in (1, -1)]
        if mid:
            ctx.log(f"validate_field: mid-stance at phases {', '.join(f'{ph:.4f}' for ph in mid)}")
        with ctx.progress(f"PyBullet, {motion.robot}: pushes at {len(phases)} phases × ±x, "
                          f"bisected on [0, {params.push_max_ns:g}] N·s", total=len(tasks)) as bar:
            pushes = run_tasks(run_core_push_search, tasks, backend_from_environment(),
                               on_result=lambda i, r: bar.advance(1))
        for r in pushes:
            ctx.log(f"validate_field push {r.label} (at {r.time_s:.3f} s): {r.largest_recovered_ns:.4g} N·s recovered"
                    + (f", {r.smallest_failed_ns:.4g} N·s not ({r.fall_reason})" if r.fall_reason else ""))
        out.update(pushes=tuple(pushes), push_max_ns=float(params.push_max_ns),
                   push_iterations=params.push_iterations, push_after_cycles=params.push_after_cycles,
                   recovery_cycles=params.recovery_cycles, push_link=params.push_link,
                   push_timing=params.push_timing)
    if params.model_errors:
        errors = core_model_errors(params.mass_fraction, params.friction_fraction)
        tasks = [ModelErrorTask(trial, e, float(params.cycles)) for e in errors]
        with ctx.progress(f"PyBullet, {motion.robot}: {len(errors)} model errors, {params.cycles} periods "
                          f"each", total=len(tasks)) as bar:
            runs = run_tasks(run_model_error, tasks, backend_from_environment(),
                             on_result=lambda i, r: bar.advance(1))
        ctx.log("validate_field model errors: " + "; ".join(
            f"{r.label} {r.cycles} cycles" + (f" (fell at {r.run.fall_time_s:.2f} s)" if r.run.fell else "")
            for r in runs))
        out.update(model_errors=tuple(runs), mass_fraction=float(params.mass_fraction),
                   friction_fraction=float(params.friction_fraction))
    return out


def run(params: ValidateFieldParams, ctx: StageContext, *, optimise: OptimiseOutput,
        fit_core_field: CoreFieldOutput) -> FieldValidation:
    motion = optimise.optimised
    dt_s = fit_core_field.cycle.dt_s
    candidates = tuple(fit_core_field.candidates) or (fit_core_field.field,)
    chosen, selection = _choose(params, motion, candidates, dt_s, ctx)
    field = candidates[chosen]
    if selection:
        ctx.log(f"validate_field: chose j {field.settings.j}, σ {field.blend_width:g}, ε "
                f"{field.settings.input_ridge:g}")
    knot = start_knot(motion, params.start_phase_fraction)
    drawn = draw_perturbed_starts(load_multibody(motion.robot), motion, params.perturbed_starts,
                                  params.perturbation_fraction, params.perturbation_seed,
                                  discard_resting=params.discard_resting, knot=knot)
    offset_s = float(motion.t_s[knot] - motion.t_s[0])
    starts = ([("reference", motion.q[0], motion.v[0], 0.0)]
              + [(s.label, s.q0, s.v0, offset_s) for s in drawn.starts])
    tasks = [_Task(motion.robot, field, dt_s, c, label, q0, v0,
                   float(params.cycles), float(motion.period_s), float(motion.travel_m), params.log_every,
                   np.asarray(motion.q), clock_s)
             for c in CONTROLLERS for label, q0, v0, clock_s in starts]
    with ctx.progress(f"PyBullet, {motion.robot}: the field and the clocked law from {len(starts)} "
                      f"starts, {params.cycles} periods each", total=len(tasks)) as bar:
        results = run_tasks(_run, tasks, backend_from_environment(), on_result=lambda i, r: bar.advance(1))
    runs = {c: tuple(results[k * len(starts):(k + 1) * len(starts)]) for k, c in enumerate(CONTROLLERS)}
    for c in CONTROLLERS:
        ref, rest = runs[c][0], runs[c][1:]
        ctx.log(f"validate_field {c}: reference start {ref.cycles} cycles"
                + (f" (fell at {ref.run.fall_time_s:.2f} s: {ref.run.fall_reason})" if ref.run.fell else
                   ", no fall") + f", speed {ref.speed_ratio:.2f} of the motion's; perturbed starts (seed "
                f"{params.perturbation_seed}, ±{params.perturbation_fraction:g}; "
                f"{sum(int(bool(s.resting)) for s in drawn.starts)} resting on an inactive point, "
                f"{drawn.resting_discarded} redrawn for it): cycles {[r.cycles for r in rest]}"
                + (f"; {drawn.unprojected} draws whose contacts could not be put back, "
                   f"{params.perturbed_starts - len(rest)} of {params.perturbed_starts} starts missing"
                   if len(rest) < params.perturbed_starts else ""))
    return FieldValidation(robot=motion.robot, runs=runs, cycles_asked=params.cycles,
                           perturbation_seed=params.perturbation_seed,
                           perturbation_fraction=params.perturbation_fraction,
                           perturbation_discarded=drawn.discarded, period_s=float(motion.period_s),
                           travel_m=float(motion.travel_m), selection=selection, chosen=chosen,
                           perturbation_requested=params.perturbed_starts,
                           perturbation_unprojected=drawn.unprojected,
                           perturbation_resting=tuple(s.label for s in drawn.starts if s.resting),
                           perturbation_resting_discarded=drawn.resting_discarded, perturbation_knot=knot,
                           **_robustness(params, motion, field, dt_s, ctx))


def data_files(params: ValidateFieldParams) -> dict:
    """Every legged robot's URDF and description (the world reads them; the robot is named by the
    input)."""
    return family_files("legged")


STAGE = Stage.from_function(run, name="validate_field", version=6, params=ValidateFieldParams,
                            output=FieldValidation, files=data_files)
