"""Diagnostic (not a test): the core's SQP on the recorded walk on biped7, with the experiment's
parameters or variations of them, printing what the README section "The 7-link biped on the core"
quotes.

Runs ``import_markers`` and ``gait_schedule`` of experiment ``biped-walk`` (or ``--experiment``,
e.g. ``biped-moonwalk``; no cache), builds the
core's problem at N samples per cycle from the retargeted stride, and solves it from the baseline
with the elastic SQP. Prints the initial violation and its worst rows, per iteration the cost,
the constraint violation (units of each row: N, N·m, m, rad), the step, the QP's iterations, the
elastic penalty γ (0: a plain QP) and the linearised violation the elastic QP left (‖s‖₁); then
the worst rows at the end, max |τ| [N·m] and min normal force [N].

    .venv/bin/python benchmarks/biped_walk_sqp.py [--experiment biped-walk] [--samples 12] [--iterations 30]
        [--torque-limit-nm 0 (the robot's)] [--free-period] [--tracking-scale 1.0]
        [--flat-stick heel|toe (the experiment's)] [--min-mode-s (the experiment's, human clock)]
        [--acceleration-weight (the experiment's weight_acceleration)]
        [--qp-solver proxqp|clarabel|piqp (the experiment's qp_solver)]
        [--hessian cost|lagrangian|projected (the experiment's sqp_hessian; both solves)]
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from pipeline.experiment import load_experiment
from pipeline.optimise import hybrid_orbit
from pipeline.optimise.refine import refine
from pipeline.optimise.sqp import HESSIANS, solve_sqp
from pipeline.optimise.transcription import (Layout, TranscriptionLimits, TranscriptionWeights,
                                             build_transcription)
from pipeline.robots.multibody import load_multibody
from stages import PIPELINES, gait_schedule, import_markers


class _Context:
    experiment, report_dir = "biped-walk-diagnostic", Path(".")

    def log(self, message: str) -> None:
        print(message)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--experiment", default="biped-walk")
    parser.add_argument("--samples", type=int, default=12)
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--torque-limit-nm", type=float, default=0.0)
    parser.add_argument("--free-period", action="store_true")
    parser.add_argument("--tracking-scale", type=float, default=1.0)
    parser.add_argument("--flat-stick", choices=("heel", "toe"), default=None)
    parser.add_argument("--min-mode-s", type=float, default=None)
    parser.add_argument("--acceleration-weight", type=float, default=None)
    parser.add_argument("--qp-solver", choices=("proxqp", "clarabel", "piqp"), default=None)
    parser.add_argument("--coarse-samples", type=int, default=0)
    parser.add_argument("--hessian", choices=HESSIANS, default=None)
    args = parser.parse_args()
    experiment = load_experiment(args.experiment, PIPELINES["biped"])
    cycle = import_markers.run(experiment.params["import_markers"], {}, _Context())
    schedule_params = experiment.params["gait_schedule"]
    if args.flat_stick:
        schedule_params = replace(schedule_params, flat_stick=args.flat_stick)
    if args.min_mode_s is not None:
        schedule_params = replace(schedule_params, min_mode_s=args.min_mode_s)
    schedule = gait_schedule.run(schedule_params, _Context(), import_markers=cycle)
    p = experiment.params["optimise"]
    if args.qp_solver:
        p = replace(p, qp_solver=args.qp_solver)
    if args.hessian:
        p = replace(p, sqp_hessian=args.hessian)
    robot = load_multibody(p.robot)
    limits = TranscriptionLimits(
        min_normal_force_n=p.min_normal_force_n, friction_mu=p.friction_mu,
        torque_limit_nm=(np.full(robot.nu, args.torque_limit_nm) if args.torque_limit_nm
                         else robot.torque_limit), period_bounds=p.period_bounds)
    weights = TranscriptionWeights(tracking=tuple(args.tracking_scale * w for w in p.tracking_weights),
                                   effort=p.weight_effort, torque_rate=p.weight_torque_rate,
                                   acceleration=(p.weight_acceleration if args.acceleration_weight is None
                                                 else args.acceleration_weight))
    reference = hybrid_orbit.MotionReference(evaluate=cycle.evaluate, period_s=cycle.period_s,
                                             switch_times_s=schedule.switch_times_s)
    def build(samples: int):
        problem, ref_d, ref_dd = hybrid_orbit.build_problem(robot, schedule, reference, weights, limits,
                                                            samples=samples, free_period=args.free_period)
        t = np.mod(problem.grid.t0_s + problem.grid.t_s, cycle.period_s)
        return problem, hybrid_orbit.baseline(problem, ref_d, ref_dd,
                                              tuple(cycle.configuration(t, d) for d in (0, 1, 2)))

    problem, guess = build(args.samples)
    coarse_s = 0.0
    if args.coarse_samples:
        coarse_problem, coarse_guess = build(args.coarse_samples)
        cl = Layout(coarse_problem)
        coarse_nlp, cl = build_transcription(coarse_problem, hybrid_orbit.pack(coarse_problem, cl, coarse_guess))
        start = time.perf_counter()
        coarse = solve_sqp(coarse_nlp, replace(p.sqp_settings(), max_iterations=args.iterations))
        coarse_s = time.perf_counter() - start
        motion, extra = hybrid_orbit.unpack(coarse_problem, cl, coarse.x)
        guess = refine(coarse_problem.grid, motion, problem.grid, extra["durations_s"])
        print(f"coarse solve at N = {args.coarse_samples}: {coarse.message}, {coarse.iterations} iterations, "
              f"{coarse_s:.2f} s; refined onto N = {args.samples}")
    layout = Layout(problem)
    x0 = hybrid_orbit.pack(problem, layout, guess)
    nlp, layout = build_transcription(problem, x0)
    print(f"{problem.grid.knots} knots, {nlp.n} variables; initial violation {nlp.max_violation(x0):.3e}")
    for name, value in nlp.worst_constraints(x0, 6):
        print(f"  {name}: {value:.3e}")
    start = time.perf_counter()

    def report(it) -> None:
        print(f"it {it.iteration:3d}  cost {it.cost:9.4f}  violation {it.constraint_violation:.3e}  "
              f"α {it.step_length:.3g}  step {it.step_norm:.3e}  QP it {it.qp_iterations:5d}  "
              f"γ {it.elastic_penalty:.0e}  ‖s‖₁ {it.elastic_slack:.3e}  H {HESSIANS[it.hessian]:10s} "
              f"{time.perf_counter() - start:6.1f} s",
              flush=True)

    # the optimise stage's own SQP settings (ProxQP's μ among them), at this run's iteration cap
    result = solve_sqp(nlp, replace(p.sqp_settings(), max_iterations=args.iterations), report)
    print(result.message + (f"; with the coarse solve {time.perf_counter() - start + coarse_s:.2f} s"
                            if coarse_s else ""))
    for name, value in nlp.worst_constraints(result.x, 8):
        print(f"  {name}: {value:.3e}")
    u = np.concatenate([result.x[layout.u[k]:layout.u[k] + robot.nu] for k in range(problem.grid.knots)])
    print(f"max |τ| {np.max(np.abs(u)):.3f} N·m (limit {np.max(limits.torque_limit_nm):.2f})")


if __name__ == "__main__":
    main()
