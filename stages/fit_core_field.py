"""Stage ``fit_core_field``: the clock-free attractor field of any robot description around its
optimised motion (thesis ch. 2 in the state of a floating-base robot with several contacts).

The motion's hybrid dynamics are linearised along it under its contact schedule
(``pipeline.field.core_linearise``), the base's forward position dropped from the state (on a flat
floor nothing depends on where the robot stands; checked, ``core_linearise.without``), the
pull-back law of eq. 2.21 built at every reference point, and its local affine pieces blended by the state's distance to the cycle
(``pipeline.field.local_affine``: why not the thesis' polynomial is said there, measured).

With ``coordinates = "tangent"`` the law is built on the cycle restricted to the states the
contacts allow (``pipeline.field.contact_tangent``) and its gains mapped back to the measured
state; ``touchdown = "event"`` linearises each touchdown across the landing instead of at the
reference instant (``pipeline.field.core_linearise``). Both default to what biped7's walk was
validated with ("full", "fixed").
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Annotated, Literal

from pydantic import Field

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError
from pipeline.field.contact_tangent import TangentCycle
from pipeline.field.core_fit import core_field, core_linear_model
from pipeline.field.core_linearise import CoreLinearisedCycle
from pipeline.field.local_affine import LocalAffineField, LocalFieldSettings
from pipeline.optimise import methods
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.params import NonNegative, Positive, stage_params
from pipeline.robots.multibody import load_multibody


@stage_params("fit_core_field")
class CoreFieldParams:
    """Parameters of the ``[fit_core_field]`` table.

    Attributes:
        j: pull-back horizon [steps of the motion's grid] (20 on biped7's 40-interval walk: half
            a cycle; at 40 the stacked products reach 1e11 and the law's solve loses its digits).
        input_ridge: ε of eq. 2.21 [1/(N·m)²] against amplitude-normalised state errors.
        velocity_weight: the rates' weight against the positions', in the law and the blend.
        blend_width: σ of the blend of the local pieces (0: the nearest point's alone).
        substeps: semi-implicit Euler substeps per interval of the linearisation.
        blend_widths, input_ridges, js: further candidates (empty: the single ``blend_width``,
            ``input_ridge``, ``j``); every combination is built, the first being (``j``,
            ``blend_width``, ``input_ridge``), and ``validate_field`` chooses among them on starts
            of its own (the horizon is what ch. 2 leaves most open: on the tap dancer the law's
            cycle multiplier goes from 13.7 at j 20 to 1.98 at j 60 and 0.0024 at j 100, below).
        coordinates: "full" — the law on the linear model in all field coordinates; "tangent" —
            on the model restricted to the tangent space of the active contacts' holds, gains
            mapped back (``contact_tangent``). Measured on tapdance_small's core motion (N = 200,
            ε 1, velocity weight 0.3), cycle multiplier on the model the law is built on and
            |K|max [N·m per unit]: with fixed-time touchdowns, full j 20: 4.1e3, 360; j 60: 2.4e3,
            1.0e3; tangent j 20: 4.0e3, 7.3; j 60: 1.6e3, 64 — the unstable mode lies in the
            tangent space (off it by 5e-3 of its size), so the restriction alone does not
            stabilise it; with event touchdowns, full j 20: 13.7, 306; j 60: 1.98, 5.4e3; j 100:
            0.0024, 1.5e4; tangent j 20: 13.7, 16; j 60: 1.98, 123; j 100: 0.0024, 376. On biped7's
            walk (fixed touchdowns, j 20, ε 3) tangent gives 0.25 on the reduced model (full:
            0.18) with |K| ≤ 5.5 (83), but its gains leave the full model's off-floor directions
            unstable (5.25: at a fixed-time touchdown they carry the landing's timing) and the
            walk falls in PyBullet within 0.92 s from the first knot, where "full" walks 30 cycles.
        touchdown: "fixed" or "event" (``core_linearise``; "event" is refused where a landing
            contact does not approach the floor, as biped7's toe-down does). In PyBullet on
            tapdance_small, 30 periods from the first knot, the clock-free field with event
            touchdowns rocked all 30 (no fall) at j 60 (full: period 1.327 s of the motion's
            1.267 s; tangent: 1.080 s), j 100 (full 1.178 s; tangent 0.984 s) and tangent j 20
            (1.550 s); full j 20 fell after 7. With fixed touchdowns full j 20 rocked 30 (1.614 s),
            tangent j 20 and j 100 stopped rocking without falling, full j 60, j 100 and tangent
            j 60 fell within 2. The tap-dance chain's two-link field in the same world: 30, 1.174 s.
            Of 5 perturbed starts (seed 20261215, ±10 %) two fall within the first period under
            every controller, the two-link field too; the event fields at j 60 rocked from one more
            (as the two-link field), at j 100 from two. The same pieces on a clock fell within 4
            cycles in every case (a plain clock does not hold the unactuated tilt in phase;
            ``pipeline.sim.tracking``).
    """

    j: Annotated[int, Field(ge=1, le=200)] = 20
    input_ridge: Positive = 1.0
    velocity_weight: Positive = 0.3
    blend_width: NonNegative = 0.3
    substeps: Annotated[int, Field(ge=1, le=200)] = 16
    blend_widths: tuple[NonNegative, ...] = ()
    input_ridges: tuple[Positive, ...] = ()
    js: tuple[Annotated[int, Field(ge=1, le=200)], ...] = ()
    coordinates: Literal["full", "tangent"] = "full"
    touchdown: Literal["fixed", "event"] = "fixed"


@dataclass(frozen=True)
class CoreFieldOutput:
    """The field (the first candidate), every candidate, the linearised cycle they were built on
    (in full coordinates), in tangent coordinates its reduced model, and the linearisation's
    settings (``substeps``, ``touchdown``, ``coordinates``: another motion's field is built alike,
    ``stages.baseline_field``)."""

    robot: str
    field: LocalAffineField
    cycle: CoreLinearisedCycle
    candidates: tuple = ()
    tangent: TangentCycle | None = None
    substeps: int = 16
    touchdown: str = "fixed"
    coordinates: str = "full"


def run(params: CoreFieldParams, ctx: StageContext, *, optimise: OptimiseOutput) -> CoreFieldOutput:
    motion = optimise.optimised
    schedule = optimise.schedule
    if schedule is None:
        raise ParamError(f"fit_core_field: the motion of method {motion.method!r} carries no contact schedule; "
                         f"the core's field needs a motion optimised on the core under a schedule (methods: "
                         + ", ".join(methods.names()) + ")")
    mb = load_multibody(motion.robot)
    with ctx.progress(f"linearise {motion.robot}'s hybrid dynamics along the motion", total=None):
        model = core_linear_model(mb, motion, schedule, substeps=params.substeps, touchdown=params.touchdown,
                                  coordinates=params.coordinates)
    if model.kept_x:
        ctx.log(f"fit_core_field: the base's x stays in the field's state ({model.kept_x})")
    cycle, lin, tangent = model.cycle, model.lin, model.tangent
    if tangent is not None:
        inside = tangent.leak[~cycle.switch_after]
        ctx.log(f"fit_core_field: tangent coordinates, {sorted(set(tangent.dims))} of {len(model.index)} per "
                f"point; a step's leak off the next manifold ≤ {inside.max() if inside.size else 0.0:.2g} "
                f"inside a mode, {tangent.leak[cycle.switch_after].max():.2g} at a switch "
                f"({params.touchdown} touchdowns)")
    widths = (params.blend_width,) + tuple(w for w in params.blend_widths if w != params.blend_width)
    ridges = (params.input_ridge,) + tuple(r for r in params.input_ridges if r != params.input_ridge)
    horizons = (params.j,) + tuple(dict.fromkeys(j for j in params.js if j != params.j))
    candidates, laws = [], {}
    for j in horizons:
        for ridge in ridges:
            for width in widths:
                settings = LocalFieldSettings(j=j, input_ridge=ridge,
                                              velocity_weight=params.velocity_weight, blend_width=width)
                if (j, ridge) not in laws:                 # the gains depend on j and ε, not on σ
                    laws[j, ridge] = core_field(mb, model, settings)
                candidates.append(replace(laws[j, ridge], blend_width=float(width), settings=settings))
    for f in laws.values():
        ctx.log(f"fit_core_field: {lin.size} reference points, {len(model.index)} state coordinates, "
                f"{mb.nu} motors; linearisation defect ≤ {cycle.defect.max():.3g}; pull-back law (j "
                f"{f.settings.j}, ε {f.settings.input_ridge:g}) cycle multiplier {f.closed_loop_multiplier:.3g} "
                f"on the {'reduced ' if tangent else ''}linear model; |K| ≤ {abs(f.gains).max():.3g}")
    return CoreFieldOutput(robot=motion.robot, field=candidates[0], cycle=cycle,
                           candidates=tuple(candidates), tangent=tangent, substeps=params.substeps,
                           touchdown=params.touchdown, coordinates=params.coordinates)


STAGE = Stage.from_function(run, name="fit_core_field", version=5, params=CoreFieldParams,
                            output=CoreFieldOutput)
