"""Benchmark (not a test): the core's SQP on the default conversion problem — convergence, the cost
of one iteration and how it splits, and how the solve time grows with the number of knots.

Imports the human walk, builds the tap-dance robot Small problem on the core
(``pipeline.optimise.hybrid_orbit``: the contact schedule from the human's switches, the default
experiment's weights) at N samples per cycle, solves it from the human guess, and prints per
iteration the cost, the constraint violation, the step, the QP's iterations and wall times. Then
per iteration: constraint evaluation (equalities and inequalities with their Jacobians) against
the QP solve (ProxQP), best of ``--repeat`` solves; with ``--scaling`` the whole solve at each N
and the fitted exponent t ∝ N^p. With ``--crocoddyl-per-iteration-ms`` the ratio to a Crocoddyl
box-FDDP iteration measured by ``crocoddyl_baseline.py`` on the same problem is printed.

Targets (issue "One core for any planar robot"): per iteration at N = 200 ≤ 1.5× Crocoddyl's; the
whole SQP from the human guess ≤ 0.15 s; exponent over N = 50…800 ≤ 1.1; and (earlier) ≤ 30
iterations, < 10 s.

    .venv/bin/python benchmarks/sqp_convergence.py [--samples 200] [--repeat 3] [--robot tapdance_small]
        [--scaling 50 100 200 400 800] [--crocoddyl-per-iteration-ms 6.0] [--qp-solver proxqp|clarabel|piqp]
        [--equality-kkt]
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from pipeline.contact.from_stance import two_stance_schedule
from pipeline.optimise import hybrid_orbit
from pipeline.optimise import qp as qp_module
from pipeline.optimise import sqp as sqp_module
from pipeline.optimise.transcription import (Layout, TranscriptionLimits, TranscriptionWeights,
                                             build_transcription)
from pipeline.robots.multibody import load_multibody
from stages.import_motion import ImportParams, import_motion
from stages.optimise import OptimiseParams


class Timer:
    """Wall time spent in wrapped calls [s]."""

    def __init__(self):
        self.total = 0.0
        self.calls = 0

    def wrap(self, fun):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fun(*args, **kwargs)
            finally:
                self.total += time.perf_counter() - t0
                self.calls += 1
        return timed


def problem_for(samples: int, robot_name: str, qp_solver: str = "proxqp", equality_kkt: bool = False):
    human, _ = import_motion(ImportParams(samples_per_cycle=200))
    p = replace(OptimiseParams(robot=robot_name), qp_solver=qp_solver)
    robot = load_multibody(robot_name)
    schedule = two_stance_schedule(human.period_s, human.switch_times_s, ("right_foot",), ("left_foot",),
                                   human.source)
    reference = hybrid_orbit.MotionReference(human.evaluate, human.period_s, human.switch_times_s)
    problem, rd, rdd = hybrid_orbit.build_problem(
        robot, schedule, reference,
        TranscriptionWeights(tracking=(p.weight_theta1, p.weight_theta2), effort=p.weight_effort,
                             torque_rate=p.weight_torque_rate),
        TranscriptionLimits(p.min_normal_force_n, p.friction_mu, robot.torque_limit), samples)
    settings = p.sqp_settings()
    if equality_kkt:
        settings = replace(settings, qp=replace(settings.qp, equality_kkt=True))
    return human, problem, rd, rdd, settings


def solve_timed(samples: int, robot_name: str, qp_solver: str = "proxqp", equality_kkt: bool = False):
    """One solve from the human guess: (result, iterations log, times dict)."""
    human, problem, rd, rdd, settings = problem_for(samples, robot_name, qp_solver, equality_kkt)
    t0 = time.perf_counter()
    base = hybrid_orbit.baseline(problem, rd, rdd)
    layout = Layout(problem)
    x0 = hybrid_orbit.pack(problem, layout, base)
    nlp, layout = build_transcription(problem, x0)
    t_setup = time.perf_counter() - t0
    evals, qps = Timer(), Timer()
    cons = nlp.constraints.__self__
    cons._evaluate = evals.wrap(cons._evaluate)
    original = sqp_module.solve_qp
    sqp_module.solve_qp = qps.wrap(qp_module.solve_qp)
    rows = []
    try:
        t1 = time.perf_counter()
        result = sqp_module.solve_sqp(nlp, settings, rows.append)
        t_sqp = time.perf_counter() - t1
    finally:
        sqp_module.solve_qp = original
    return result, rows, {"setup": t_setup, "sqp": t_sqp, "eval": evals.total, "eval_calls": evals.calls,
                          "qp": qps.total, "qp_calls": qps.calls, "n": nlp.n, "knots": problem.grid.knots,
                          "nlp": nlp}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--robot", default="tapdance_small")
    ap.add_argument("--repeat", type=int, default=3, help="solves to time (the best is reported)")
    ap.add_argument("--scaling", type=int, nargs="*", default=[], help="N values for the scaling fit")
    ap.add_argument("--crocoddyl-per-iteration-ms", type=float, default=None,
                    help="Crocoddyl box-FDDP's time per iteration on the same problem [ms] "
                         "(crocoddyl_baseline.py prints it)")
    ap.add_argument("--qp-solver", choices=("proxqp", "clarabel", "piqp"), default="proxqp",
                    help="the SQP's QP solver (QpSettings.solver)")
    ap.add_argument("--equality-kkt", action="store_true",
                    help="QpSettings.equality_kkt: a QP with no inequality row in its working set solved "
                         "by one LDLᵀ of its KKT matrix (needs the optional extra kkt, QDLDL)")
    args = ap.parse_args()

    best = None
    for r in range(args.repeat):
        result, rows, t = solve_timed(args.samples, args.robot, args.qp_solver, args.equality_kkt)
        if best is None or t["sqp"] < best[2]["sqp"]:
            best = (result, rows, t)
    result, rows, t = best
    nlp = t["nlp"]
    print(f"problem: {args.robot}, N = {args.samples}, QP solver {args.qp_solver}"
          f"{' (equality_kkt)' if args.equality_kkt else ''}, {t['knots']} knots, {t['n']} variables, "
          f"{nlp.A.shape[0]} linear + {len(nlp.nl_labels)} nonlinear equalities, "
          f"{nlp.C.shape[0]} linear + {len(nlp.nl_ineq_labels)} nonlinear inequalities")
    print(f"{'it':>3} {'cost':>12} {'violation':>10} {'step':>9} {'alpha':>6} {'QP it':>6} {'t [s]':>7}")
    for row, wall in zip(rows, result.wall_time_s):
        print(f"{row.iteration:>3} {row.cost:>12.6f} {row.constraint_violation:>10.2e} "
              f"{row.step_norm:>9.2e} {row.step_length:>6.3f} {row.qp_iterations:>6d} {wall:>7.3f}")
    it = max(result.iterations, 1)
    per_it = t["sqp"] / it
    print()
    print(f"converged: {result.converged} in {result.iterations} iterations; best of {args.repeat}:")
    print(f"  set-up (human guess, pattern) {t['setup'] * 1e3:.1f} ms; SQP {t['sqp'] * 1e3:.1f} ms; "
          f"whole solve from the human guess {(t['setup'] + t['sqp']) * 1e3:.1f} ms (target ≤ 150 ms: "
          f"{'met' if t['setup'] + t['sqp'] <= 0.15 else 'NOT met'})")
    print(f"  per iteration {per_it * 1e3:.1f} ms: constraint evaluation {t['eval'] / it * 1e3:.1f} ms "
          f"({t['eval_calls']} evaluations in all, line search included), QP {t['qp'] / it * 1e3:.1f} ms, "
          f"rest {(t['sqp'] - t['eval'] - t['qp']) / it * 1e3:.1f} ms")
    if args.crocoddyl_per_iteration_ms:
        ratio = per_it * 1e3 / args.crocoddyl_per_iteration_ms
        print(f"  ratio to Crocoddyl's {args.crocoddyl_per_iteration_ms:.1f} ms per iteration: {ratio:.1f}× "
              f"(target ≤ 1.5×: {'met' if ratio <= 1.5 else 'NOT met'})")
    if args.scaling:
        times = []
        for n in args.scaling:
            res, _, tn = solve_timed(n, args.robot, args.qp_solver, args.equality_kkt)
            times.append(tn["setup"] + tn["sqp"])
            print(f"  N = {n:4d}: {times[-1]:.3f} s, {res.iterations} iterations, "
                  f"{tn['sqp'] / max(res.iterations, 1) * 1e3:.1f} ms per iteration, converged {res.converged}")
        p = np.polyfit(np.log(args.scaling), np.log(times), 1)[0]
        print(f"  time ∝ N^{p:.2f} over N = {args.scaling[0]}…{args.scaling[-1]} (target ≤ 1.1: "
              f"{'met' if p <= 1.1 else 'NOT met'})")


if __name__ == "__main__":
    main()
