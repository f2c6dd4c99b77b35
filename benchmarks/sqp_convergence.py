"""Benchmark (not a test): SQP convergence on the default conversion problem.

Imports the human walk, builds the tap-dance robot Small orbit problem at N samples per cycle
(default 200) with the default experiment's weights, solves it, and prints per iteration the
cost, the constraint violation, the step and the QP's iterations, then the totals: iterations,
wall time, and the independently recomputed residuals. Targets (issue #2): converged
(constraint violation ≤ 1e-8) in ≤ 30 iterations and under 10 s.

    .venv/bin/python benchmarks/sqp_convergence.py [--samples 200] [--robot tapdance_small] [--repeat 3]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from pipeline.optimise import orbit
from pipeline.optimise.orbit_transcription import OrbitLimits, OrbitWeights
from pipeline.optimise.sqp import SqpSettings
from pipeline.robots.model import load_robot
from stages.import_motion import ImportParams, import_motion
from stages.optimise import OptimiseParams


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--robot", default="tapdance_small")
    ap.add_argument("--repeat", type=int, default=3, help="solves to time (the best is reported)")
    args = ap.parse_args()

    human, _ = import_motion(ImportParams(samples_per_cycle=args.samples))
    p = OptimiseParams(robot=args.robot)
    robot = load_robot(args.robot)
    limits = OrbitLimits(robot.torque_limit_nm, p.min_normal_force_n, p.friction_mu, robot.head_limits_rad)
    weights = OrbitWeights(p.weight_theta1, p.weight_theta2, p.weight_effort, p.weight_torque_rate)
    problem = orbit.build(robot, human, limits, weights)
    settings = SqpSettings(max_iterations=p.max_iterations, constraint_tolerance=p.constraint_tolerance,
                           step_tolerance=p.step_tolerance)
    program, _ = orbit.nlp(problem)
    print(f"problem: {args.robot}, N = {args.samples}, {problem.grid.knots} knots, {program.n} variables, "
          f"{program.A.shape[0]} linear + {len(program.nl_labels)} nonlinear equalities, "
          f"{program.C.shape[0]} inequalities")

    walls, result = [], None
    for r in range(args.repeat):
        rows = []
        t0 = time.perf_counter()
        result = orbit.solve_orbit(problem, settings, callback=rows.append)
        walls.append(time.perf_counter() - t0)
        if r == 0:
            print(f"{'it':>3} {'cost':>12} {'violation':>10} {'step':>9} {'alpha':>6} {'QP it':>6} {'t [s]':>7}")
            for row in rows:
                print(f"{row.iteration:>3} {row.cost:>12.6f} {row.constraint_violation:>10.2e} "
                      f"{row.step_norm:>9.2e} {row.step_length:>6.3f} {row.qp_iterations:>6d} {row.time_s:>7.3f}")
    c = result.checks
    viol = result.history["constraint_violation"]
    first_ok = next((i for i, v in enumerate(viol) if v <= 1e-8), None)
    print()
    print(f"converged: {result.converged}   iterations: {result.iterations}   "
          f"iteration reaching violation ≤ 1e-8: {first_ok}")
    print(f"wall time (solve incl. checks): best {min(walls):.2f} s, all {np.round(walls, 2).tolist()}")
    print(f"final constraint violation: {viol[-1]:.2e}")
    print(f"EoM residual max {c['eom_residual_max']:.2e} N·m, periodicity {c['periodicity_error']:.2e}, "
          f"min normal force {c['min_normal_force_n']:.2f} N, max |τ| {c['max_abs_torque_nm']:.3f} N·m, "
          f"friction ratio {c['max_friction_ratio']:.3f}")
    ok = result.converged and result.iterations <= 30 and min(walls) < 10.0 and viol[-1] <= 1e-8
    print(f"target (≤ 30 iterations, < 10 s, violation ≤ 1e-8): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
