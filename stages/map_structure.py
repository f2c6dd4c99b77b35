"""Stage ``map_structure``: the nonlinear structure-matching map ξ = T(x) from the source
tap-dance robot (whose optimised orbit and field come from the upstream stages) to the target
(thesis 3.3, eqs. 3.30–3.32, ``pipeline.mapping.nonlinear_map``), and its fitted inverse.

With more equations than coefficients (8 per point, 4 per monomial) the equations have, in
general, no exact solution (the thesis: with too many points no solution exists); the
Levenberg–Marquardt iterations then stop at the least-squares map, a stationary point. That map
is the result, and the report says that the equations were not solved exactly, with the residuals
on and off the points. The stage fails, caching nothing, only when the iterations did not reach
a stationary point or the tolerance (the iteration limit ran out): that is a failed solve."""
from __future__ import annotations

import time
from dataclasses import fields
from typing import Annotated, Any, Mapping

import numpy as np
from pydantic import model_validator

from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import StageFailure
from pipeline.field.linearise import reference_points
from pipeline.mapping.nonlinear_map import StructureMapSettings, solve_structure_map
from pipeline.mapping.structure_map_output import StructureMapOutput
from pipeline.params import Check, stage_params
from pipeline.robots.model import load_robot
from pipeline.robots.registry import robot_names, urdf_path

_S = StructureMapSettings


@stage_params("map_structure")
class MapStructureParams:
    """``[map_structure]``: the target robot and the map's settings (``StructureMapSettings``:
    polynomial degree, number and transverse spread of the representative points, held-out
    points, Levenberg–Marquardt limits and tolerance, the inverse's degree, points and ridge).

    points = 80 (measured on tapdance_small → tapdance_large, degree 3): the held-out residual of
    eq. 3.30 equals the one on the points (2.4e-3 against 2.3e-3); at 20 points the points are
    fitted 10× better and the held-out ones 8× worse (1.9e-2); only at 5 points are the equations
    solved exactly, and then the held-out residuals (0.06, 0.23) are worse than the identity's.

    match_impacts = False (measured, same pair, PyBullet; Small's own period 1.27 s): the guard and
    impact rows do what they say (weight 10: impact residual 0.023 → 0.0013 of the amplitude, guard
    0.009 → 0.0009 of amplitude(θ1)), but a single degree-3 T can meet them only by bending the
    flow part (eq. 3.30 residual 0.0023 → 0.017), and Large's period moves away from Small's:
    1.13 s unmatched, 1.095 s at weight 1, 1.04 s at 10, 1.02 s at 100. impact_weight = 1 and
    impact_points = 20 are what the option uses when switched on.

    per_stance = False: one map per stance (T_R and its mirror T_L(x) = −T_R(−x), the bodies being
    left–right symmetric; ``pipeline.mapping.stance_maps``) measured on the Pinocchio hybrid model
    (80 points, degree 3; single map unmatched 1.136 s, Small 1.267 s): unmatched, T_R's flow is
    the best yet (eq. 3.30 residual 0.0008; Large's flow pulled back through it with Small's guard
    and impact steps at 1.266 s) but nothing ties T_R to its mirror across the impact (impact
    residual 1.2 of the amplitude) and Large falls; matched, the guard and impact are met far
    better than a single map can (weight 10: 6e-5 impact, 2e-4 guard) at a flow residual no worse
    than the single unmatched map's (0.0022), yet Large steps at 1.11 s (weight 1: 1.107 s, 100:
    1.117 s; degree 4 or 5: 1.10 s), the flow part now carrying the whole gap (pulled back with
    Small's guard and impact: 1.11 s). In PyBullet (reference start; single map unmatched 1.130 s,
    matched at weight 10 1.038 s): per-stance matched 1.110 s at weight 1, 1.114 s at weight 10;
    unmatched Large falls within the first step. None is within 3 % of Small's 1.27 s."""

    target: Annotated[str, Check(lambda: f"a tap-dance robot; valid choices: {', '.join(robot_names('tapdance'))}",
                                 lambda name: name in robot_names("tapdance"))] = "tapdance_large"
    degree: int = _S.degree
    points: int = 80
    spread: float = _S.spread
    held_out_points: int = _S.held_out_points
    seed: int = _S.seed
    max_iterations: int = _S.max_iterations
    tolerance: float = _S.tolerance
    initial_damping: float = _S.initial_damping
    inverse_degree: int = _S.inverse_degree
    inverse_points: int = _S.inverse_points
    inverse_ridge: float = _S.inverse_ridge
    match_impacts: bool = _S.match_impacts
    impact_weight: float = _S.impact_weight
    impact_points: int = _S.impact_points
    per_stance: bool = _S.per_stance

    @model_validator(mode="after")
    def _settings_hold(self) -> MapStructureParams:
        self.settings()  # its ValueError (a degree, a count, a tolerance out of range) is the refusal
        return self

    def settings(self) -> StructureMapSettings:
        return StructureMapSettings(**{f.name: getattr(self, f.name) for f in fields(StructureMapSettings)})


def run(params: MapStructureParams, inputs: Mapping[str, Any], ctx: StageContext) -> StructureMapOutput:
    traj = inputs["optimise"].optimised
    x_ref, _, _, side, _ = reference_points(traj)
    ends = np.asarray(traj.phase_end)
    pre_impact = (np.hstack([traj.theta_rad[ends], traj.theta_dot_rad_s[ends]]), np.asarray(traj.phase)[ends])
    source, target = load_robot(traj.robot), load_robot(params.target)
    settings = params.settings()
    t0 = time.perf_counter()
    with ctx.progress(f"structure map {traj.robot} → {params.target} (Levenberg–Marquardt)",
                      total=settings.max_iterations) as bar:
        m = solve_structure_map(source, target, x_ref, side, settings, progress=lambda i: bar.advance(1),
                                pre_impact=pre_impact)
    wall = time.perf_counter() - t0
    ctx.log(f"map_structure {traj.robot} → {params.target}: degree {settings.degree}, {settings.points} "
            f"points, {m.iterations} iterations ({m.stop_reason}) in {wall:.2f} s; scaled residual RMS "
            f"{m.history[0]:.3g} at the identity → {m.history[-1]:.3g}; held out: drift "
            f"{m.held_out_drift_rms:.3g}, input {m.held_out_input_rms:.3g}; T⁻¹ round trip max "
            f"{m.round_trip_max:.3g} of the amplitude")
    ctx.log(f"map_structure hybrid part ({'one map per stance, ' if settings.per_stance else 'one map, '}"
            f"{'matched' if settings.match_impacts else 'not matched'}, weight {settings.impact_weight:g}, {settings.impact_points} guard points): impact "
            f"T∘Δ_S − Δ_L∘T RMS {m.identity_impact_residual_rms:.3g} at the identity → "
            f"{m.impact_residual_rms:.3g} (held out {m.held_out_impact_residual_rms:.3g}) of the "
            f"amplitude, max per coordinate {np.array2string(m.impact_residual_max_per_coordinate, precision=3)} "
            f"[rad, rad, rad/s, rad/s]; guard |T1(x⁻)| max {m.guard_residual_max:.3g} (held out "
            f"{m.held_out_guard_residual_max:.3g}) of amplitude(θ1)")
    if not (m.solved or m.stop_reason.startswith("stationary")):
        raise StageFailure(
            f"the map's Levenberg–Marquardt iterations stopped without converging ({m.stop_reason}): "
            f"scaled residual RMS {m.history[-1]:.3g} after {m.iterations} iterations",
            {"history": [float(h) for h in m.history], "stop_reason": m.stop_reason,
             "points": settings.points, "degree": settings.degree})
    if not m.solved:
        ctx.log(f"map_structure: eqs. 3.30–3.31 have no exact solution at {settings.points} points and "
                f"degree {settings.degree}; the least-squares map is used (residual RMS {m.history[-1]:.3g})")
    return StructureMapOutput(source=traj.robot, target=params.target, map=m, wall_time_s=wall)


def _files(params: MapStructureParams) -> dict:
    return {f"robot {params.target}": urdf_path(params.target)}


STAGE = Stage(name="map_structure", version=2, params=MapStructureParams, inputs=("optimise",),
              output=StructureMapOutput, run=run, files=_files)
