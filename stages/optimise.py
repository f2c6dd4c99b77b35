"""Stage ``optimise``: the human cycle → a hybrid periodic orbit the robot can perform.

The method (``pipeline.optimise.methods``) names the problem it solves: "sqp" the core's
(``pipeline.optimise.hybrid_orbit``: any robot description, the contact schedule from stage
``contact_schedule`` or ``gait_schedule``); "thesis-ch4", "thesis-ch5" and "thesis-ch6" n
uniform samples of the same core problem (``pipeline.optimise.sampled_cycle``). The thesis'
methods report the residuals they leave."""
from __future__ import annotations

import time
from dataclasses import field
from typing import Annotated, Any, Literal, Mapping

import numpy as np
from pydantic import Field, field_validator, model_validator

from pipeline.contact.schedule import ContactSchedule
from pipeline.engine.stage import Stage, StageContext
from pipeline.errors import ParamError, UnknownNameError
from pipeline.mocap.motion import HumanMotion
from pipeline.mocap.walk_cycle import RecordedCycle
from pipeline.optimise import hybrid_orbit, methods
from pipeline.optimise.qp import QpSettings
from pipeline.optimise.refine import refine
from pipeline.optimise.sampled_cycle import sample_cycle
from pipeline.optimise.sqp import SqpSettings
from pipeline.optimise.thesis_ch4 import Ch4Params
from pipeline.optimise.thesis_ch5 import Ch5Params
from pipeline.optimise.thesis_ch6 import Ch6Params
from pipeline.optimise.trajectory import OptimiseOutput
from pipeline.optimise.transcription import TranscriptionLimits, TranscriptionWeights
from pipeline.params import Check, NonNegative, Positive, Refusal, stage_params
from pipeline.reduce.basis import MotionBasis
from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import description_path, family_names, urdf_path

METHODS = methods.names()


@stage_params("optimise")
class OptimiseParams:
    """Parameters of the conversion.

    Attributes:
        robot: target robot (a file stem in ``assets/robots``).
        method: conversion method: "sqp" (ours), "thesis-ch4", "thesis-ch5" or "thesis-ch6"
            (``pipeline.optimise.methods``); each thesis method reads its own sub-table
            (``[optimise.thesis_ch5]`` …); the SQP settings below apply to "sqp" only.
        samples_per_cycle: knots' intervals per cycle; 0 uses the import's N.
        min_normal_force_n: f_min [N], the stance foot's smallest allowed normal force.
        friction_mu: floor friction coefficient μ the tangential force must respect.
        torque_limit_nm: |τ| bound [N·m]; 0 takes the robot's (the thesis' 1.5 N·m).
        weight_theta1, weight_theta2: tracking weights (dimensionless, per squared amplitude).
        weight_effort: effort weight on (τ/τ_max)². Default 0.1: lower values make the reduced
            Hessian ill-conditioned and the SQP slow (measured at N = 200: 0.1 → 7 iterations, 0.01 → 23).
        weight_torque_rate: weight on ((τ_{k+1} − τ_k)/τ_max)². Default 10: a smooth input is what the
            polynomial field can reproduce (at 0 the optimal torque changes sign many times a cycle).
        weight_acceleration: weight on (a/10)² over every coordinate's acceleration (sqp only;
            a = [m/s², rad/s²]). Default 0. Coordinates the cost tracks nowhere else (the biped's
            ankles: their feet weigh 0.1 kg) otherwise cost nothing to accelerate, and the QP's
            steps in them are unbounded but for the proximal term (measured on the biped walk at
            N = 12: steps of 600 rad/s² in an ankle, line search cut to α = 0.001).
        use_reduced_coordinates: keep the angles in the ``reduce`` stage's subspace (needs
            ``[reduce] variables = "angles"``; on a recorded stride its motion joints, thesis
            §5.4.6's Θ = Q1 Θ̃).
        tracking_weights: one weight per motion coordinate of the robot (its description's
            ``[motion] joints``); empty: (weight_theta1, weight_theta2).
        free_period: each contact phase's duration is a decision variable (sqp only) inside
            ``period_bounds`` × the human's, so the robot finds its own period (thesis §5.5).
        com_between, com_margin_m: two contact points (low x, high x) between which the centre
            of mass's x must stay by ``com_margin_m`` [m] at every knot — a margin against
            tipping over the stance foot (sqp only; empty: no such rows).
        unload_at_lift_off: at every lift-off switch (one that only releases holds, e.g. the
            biped's toe-off into a heel-only mode) each released contact point's normal force is
            0 N at the last knot before the switch, its f_min bound at that knot relaxed to 0
            (sqp only; ``pipeline.optimise.transcription``). Default false: a lift-off may release
            a point under load (the biped walk's left toe at 10.8 N).
        continuous_torque_at_lift_off: at every lift-off switch the motor torques at the knots
            either side of it are equal (sqp only): a state feedback gives one torque where a
            lift-off keeps the state (``pipeline.optimise.transcription``).
        coarse_samples: 0, or intervals per cycle of a first solve whose result, refined, is the
            guess of the solve at ``samples_per_cycle`` (sqp only; ``pipeline.optimise.refine``):
            both start from the human data, the coarse one's iterations are cheap.
        max_iterations, constraint_tolerance, step_tolerance: SQP settings (see ``SqpSettings``).
        qp_eps_abs: the QP solver's absolute tolerance.
        sqp_hessian: the SQP's QP Hessian (sqp only, ``SqpSettings.hessian``): "cost" (the
            cost's alone) or "lagrangian" (plus the hold and impact rows' curvature at the last
            QP's multipliers, convexified knot block by knot block,
            ``pipeline.optimise.lagrangian_curvature``).
        qp_solver: "proxqp" (ProxQP's sparse backend, μ held at 1e-8), "clarabel" (an
            interior-point method, ``pipeline.optimise.qp.solve_qp_clarabel``) or "piqp" (a
            proximal interior-point method, ``pipeline.optimise.qp.solve_qp_piqp``), the last two
            for QPs ProxQP does not solve: on the biped walk at N = 12 ProxQP ran warm-started
            QPs to its iteration caps, the SQP took elastic steps and stalled at a violation of
            2e-4; with Clarabel or PIQP it converges (``assets/experiments/biped-walk.toml``).
    """

    robot: str = "tapdance_small"
    method: Literal[METHODS] = "sqp"
    samples_per_cycle: Annotated[int, Check("0 (the import's N) or an integer ≥ 10",
                                            lambda n: n == 0 or n >= 10)] = 0
    min_normal_force_n: NonNegative = 1.0
    friction_mu: Positive = 0.8
    torque_limit_nm: NonNegative = 0.0
    weight_theta1: Positive = 1.0
    weight_theta2: NonNegative = 0.05
    weight_effort: Positive = 0.1
    weight_torque_rate: NonNegative = 10.0
    weight_acceleration: NonNegative = 0.0
    use_reduced_coordinates: bool = False
    tracking_weights: tuple[NonNegative, ...] = ()
    free_period: bool = False
    period_bounds: Annotated[tuple[float, float], Check("[low, high] with 0 < low ≤ 1 ≤ high",
                                                        lambda b: 0.0 < b[0] <= 1.0 <= b[1])] = (0.7, 1.3)
    com_between: Annotated[tuple[str, ...], Check("empty or two contact points (low x, high x)",
                                                  lambda names: len(names) in (0, 2))] = ()
    com_margin_m: NonNegative = 0.0
    unload_at_lift_off: bool = False
    continuous_torque_at_lift_off: bool = False
    coarse_samples: Annotated[int, Check("0 (none) or an integer ≥ 10", lambda n: n == 0 or n >= 10)] = 0
    max_iterations: Annotated[int, Field(ge=1)] = 30
    constraint_tolerance: Annotated[float, Field(gt=0, lt=1)] = 1e-8
    step_tolerance: Positive = 1e-4
    qp_eps_abs: Annotated[float, Field(gt=0, lt=1e-3)] = 1e-10
    qp_solver: Literal["proxqp", "clarabel", "piqp"] = "proxqp"
    sqp_hessian: Literal["cost", "lagrangian", "projected"] = "cost"
    thesis_ch4: Ch4Params = field(default_factory=Ch4Params)
    thesis_ch5: Ch5Params = field(default_factory=Ch5Params)
    thesis_ch6: Ch6Params = field(default_factory=Ch6Params)

    @field_validator("robot")
    @classmethod
    def _legged_robot(cls, name: str) -> str:
        legged = family_names("legged")
        if name not in legged:
            raise UnknownNameError("robot", name, legged)
        return name

    @model_validator(mode="after")
    def _core_only(self) -> OptimiseParams:
        if self.method != "sqp":
            if self.com_between:
                raise Refusal("com_between", 'must be empty unless method = "sqp"', self.com_between)
            if self.free_period:
                raise Refusal("free_period", 'must be false unless method = "sqp"', self.free_period)
            if self.unload_at_lift_off:
                raise Refusal("unload_at_lift_off", 'must be false unless method = "sqp"',
                              self.unload_at_lift_off)
            if self.continuous_torque_at_lift_off:
                raise Refusal("continuous_torque_at_lift_off", 'must be false unless method = "sqp"',
                              self.continuous_torque_at_lift_off)
        if self.use_reduced_coordinates and methods.method(self.method).problem == "sampled":
            raise Refusal("use_reduced_coordinates", f'must be false for method = "{self.method}" (its '
                          f"series are not restricted to the reduce stage's subspace)",
                          self.use_reduced_coordinates)
        return self

    def method_params(self):
        """The params of a thesis method (its ``[optimise.thesis_ch…]`` table)."""
        return getattr(self, methods.method(self.method).params_table)

    def sqp_settings(self) -> SqpSettings:
        """The core SQP's settings."""
        # ProxQP's μ held at 1e-8 on the core's QPs (tap dancer, N = 200): at the two-link
        # formulation's 1e-5 ProxQP crawled (26 000 iterations, no convergence); at 1e-9 a QP
        # took 0.1–5 s; at 1e-8, 2–7 iterations and about 70 ms. Its primal-infeasibility
        # test at 1e-8, not its default 1e-4: on the biped walk (N = 12) the default declared
        # feasible QPs infeasible after 20–40 iterations (HiGHS finds them feasible, ProxQP
        # solves them at 1e-8 in 250–300 iterations), and every such QP became an elastic step
        return SqpSettings(max_iterations=self.max_iterations,
                           constraint_tolerance=self.constraint_tolerance,
                           step_tolerance=self.step_tolerance,
                           hessian=self.sqp_hessian,
                           qp=QpSettings(eps_abs=self.qp_eps_abs, mu_eq=1e-8, mu_in=1e-8,
                                         solver=self.qp_solver,
                                         eps_primal_inf=1e-8))


def _core(params: OptimiseParams, human: HumanMotion | RecordedCycle, basis: MotionBasis | None,
          schedule: ContactSchedule,
          ctx: StageContext) -> OptimiseOutput:
    """The SQP on the core."""
    robot = load_multibody(params.robot)
    for mode in schedule.modes:
        for contact in mode.contacts:
            if contact not in robot.description.contact_names:
                raise ParamError(f"[contact_schedule] names contact point {contact!r}, which robot "
                                 f"{robot.name} does not have; its contact points: "
                                 f"{', '.join(robot.description.contact_names)}")
    for name in params.com_between:
        if name not in robot.description.contact_names:
            raise ParamError(f"[optimise] com_between names {name!r}, not a contact point of {robot.name}; "
                             f"its contact points: {', '.join(robot.description.contact_names)}")
    n_motion = len(robot.motion_index)
    if n_motion != human.theta_rad.shape[1]:
        raise ParamError(f"[optimise] robot {robot.name} has {n_motion} motion joints "
                         f"({', '.join(robot.description.motion_joints)}); the motion has "
                         f"{human.theta_rad.shape[1]} coordinates")
    weights = params.tracking_weights or (params.weight_theta1, params.weight_theta2)[:n_motion]
    if len(weights) != n_motion:
        raise ParamError(f"[optimise] tracking_weights: {len(weights)} weights for {n_motion} motion joints")
    limits = TranscriptionLimits(
        min_normal_force_n=params.min_normal_force_n, friction_mu=params.friction_mu,
        torque_limit_nm=(np.full(robot.nu, params.torque_limit_nm) if params.torque_limit_nm
                         else robot.torque_limit), period_bounds=params.period_bounds)
    subspace = None
    recorded = isinstance(human, RecordedCycle)
    if params.use_reduced_coordinates:
        angles = tuple(human.joints) if recorded else ("theta1", "theta2")
        if basis is None or tuple(basis.variables) != angles:
            raise ParamError("[optimise] use_reduced_coordinates needs [reduce] variables = \"angles\"")
        subspace = (basis.basis, basis.mean)
    # a recorded stride: the switches are the schedule's
    switches = schedule.switch_times_s if recorded else human.switch_times_s
    reference = hybrid_orbit.MotionReference(evaluate=human.evaluate, period_s=human.period_s,
                                             switch_times_s=switches)
    def build(samples: int):
        return hybrid_orbit.build_problem(
            robot, schedule, reference,
            TranscriptionWeights(tracking=tuple(weights), effort=params.weight_effort,
                                 torque_rate=params.weight_torque_rate,
                                 acceleration=params.weight_acceleration),
            limits, samples=samples, free_period=params.free_period, subspace=subspace,
            com_between=params.com_between or None, com_margin_m=params.com_margin_m,
            unload_at_lift_off=params.unload_at_lift_off,
            continuous_torque_at_lift_off=params.continuous_torque_at_lift_off)

    def solve(problem, ref_d, ref_dd, guess=None):
        with ctx.progress(f"sqp {robot.name}, {problem.grid.knots} knots", total=settings.max_iterations) as bar:
            def progress(it):
                if it.iteration > 0:
                    bar.advance(1, violation=f"{it.constraint_violation:.1e}", cost=f"{it.cost:.4f}")
            prior = None
            if recorded and human.config_joints:   # start from its retargeting onto the robot
                t = np.mod(problem.grid.t0_s + problem.grid.t_s, human.period_s)
                prior = tuple(human.configuration(t, d) for d in (0, 1, 2))
            return hybrid_orbit.solve(problem, ref_d, ref_dd, switches, settings, progress, prior=prior,
                                      guess=guess)

    settings = params.sqp_settings()
    samples = params.samples_per_cycle or int(human.t_s.shape[0])
    problem, ref_d, ref_dd = build(samples)
    chosen = methods.method(params.method)
    if chosen.problem == "sampled":
        return _sampled(params, chosen, human, problem, schedule, ref_d, ref_dd, switches, weights, samples, ctx)
    guess, coarse_s = None, 0.0
    if params.coarse_samples and params.coarse_samples < samples:
        coarse_problem, c_d, c_dd = build(params.coarse_samples)
        coarse = solve(coarse_problem, c_d, c_dd)
        coarse_s = float(coarse.wall_time_s[-1]) if len(coarse.wall_time_s) else 0.0
        guess = refine(coarse_problem.grid, coarse.motion, problem.grid, coarse.durations_s)
        ctx.log(f"optimise (sqp, core): the coarse solve at N = {params.coarse_samples}: "
                f"{coarse.optimised.iterations} iterations ({coarse_s:.2f} s), refined onto N = {samples}")
    out = solve(problem, ref_d, ref_dd, guess)
    result, baseline = out.optimised, out.baseline
    c = result.checks
    period = (f", period {result.period_s:.3f} s against the human's {human.period_s:.3f} s"
              if params.free_period else "")
    ctx.log(f"optimise (sqp, core): {'converged' if result.converged else 'NOT converged'} in "
            f"{result.iterations} iterations ({out.wall_time_s[-1]:.2f} s"
            + (f"; {out.wall_time_s[-1] + coarse_s:.2f} s with the coarse solve" if coarse_s else "")
            + "), EoM residual "
            f"{c['eom_residual_max']:.1e}, periodicity {c['periodicity_error']:.1e}, |τ| ≤ "
            f"{c['max_abs_torque_nm']:.3f} N·m, min λn {c['min_normal_force_n']:.2f} N, friction ratio "
            f"{c['max_friction_ratio']:.3f}, velocity correction {c['velocity_correction_max']:.1e}, "
            f"tracking RMS " + ", ".join(f"{j} {np.degrees(v):.2f}°" for j, v in
                                         zip(robot.description.motion_joints, c['tracking_rms_rad']))
            + f"{period}; baseline EoM residual {baseline.checks['eom_residual_max']:.2f}")
    return OptimiseOutput(optimised=result, baseline=baseline, schedule=schedule)


def _sampled(params: OptimiseParams, chosen: methods.Method, human, problem, schedule: ContactSchedule,
             ref_d, ref_dd, switches,
             weights, samples: int, ctx: StageContext) -> OptimiseOutput:
    """A thesis series method on n uniform samples of the core problem (``sampled_cycle``),
    started from the core's baseline — for a recorded stride, from its whole-configuration
    retargeting."""
    recorded = isinstance(human, RecordedCycle)
    prior = None
    if recorded and human.config_joints:
        t = np.mod(problem.grid.t0_s + problem.grid.t_s, human.period_s)
        prior = tuple(human.configuration(t, d) for d in (0, 1, 2))
    base = hybrid_orbit.baseline(problem, ref_d, ref_dd, prior)
    method_params = params.method_params()
    n = method_params.samples or samples
    cycle = sample_cycle(problem, base, n, human.evaluate, human.period_s,
                         human.configuration if recorded and human.config_joints else None)
    tracking = np.asarray(weights, dtype=float)
    tracking = tracking / max(float(tracking.max()), 1e-300)
    started = time.perf_counter()
    with ctx.progress(f"{chosen.name} {problem.robot.name}, {n} samples",
                      total=getattr(method_params, "iterations", None)) as bar:
        def progress(it):
            if it.iteration > 0:
                bar.advance(1, violation=f"{it.constraint_violation:.1e}", cost=f"{it.cost:.4g}")
        result, _ = chosen.solve(cycle, method_params, tracking, switches, progress)
    c = result.checks
    ctx.log(f"optimise ({chosen.name}, core, {n} samples): {'converged' if result.converged else 'NOT converged'} "
            f"in {result.iterations} iterations ({time.perf_counter() - started:.2f} s), EoM residual "
            f"{c['eom_residual_max']:.2e}, periodicity {c['periodicity_error']:.2e}, hold drift "
            f"{c['stance_foot_drift_m']:.2e} m, |τ| ≤ {c['max_abs_torque_nm']:.3f} N·m, min λn "
            f"{c['min_normal_force_n']:.2f} N, friction ratio {c['max_friction_ratio']:.3g}")
    return OptimiseOutput(optimised=result,
                          baseline=hybrid_orbit.baseline_trajectory(problem, base, switches), schedule=schedule)


def run(params: OptimiseParams, inputs: Mapping[str, Any], ctx: StageContext) -> OptimiseOutput:
    return _core(params, inputs["import"], inputs["reduce"], inputs["contact_schedule"], ctx)


def data_files(params: OptimiseParams) -> dict:
    """The robot's URDF and description: editing either reruns the stage."""
    return {f"robot {params.robot}": urdf_path(params.robot),
            f"robot {params.robot} description": description_path(params.robot)}


STAGE = Stage(name="optimise", version=6, params=OptimiseParams,
              inputs=("import", "reduce", "contact_schedule"),
              output=OptimiseOutput, run=run, files=data_files)


def run_recorded(params: OptimiseParams, inputs: Mapping[str, Any], ctx: StageContext) -> OptimiseOutput:
    """The ``biped`` chain's optimise: a recorded stride (``import_markers``) under its gait
    schedule, on the core."""
    return _core(params, inputs["import_markers"], inputs["reduce"], inputs["gait_schedule"], ctx)


RECORDED_STAGE = Stage(name="optimise", version=6, params=OptimiseParams,
                       inputs=("import_markers", "reduce", "gait_schedule"), output=OptimiseOutput,
                       run=run_recorded, files=data_files)
