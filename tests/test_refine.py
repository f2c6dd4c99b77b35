"""Grid refinement (``pipeline.optimise.refine``): a coarse solve of the recorded walk on biped7 as
the guess of a finer one."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import recorded_walk
from pipeline.optimise import hybrid_orbit
from pipeline.optimise.refine import phase_fraction, refine

pytestmark = recorded_walk.needs_data


@pytest.fixture(scope="module")
def walk():
    """(experiment, stride, the coarse problem at N = 12 and its solve)."""
    e = recorded_walk.experiment()
    cycle = recorded_walk.stride(e)
    return (e, cycle, *_solve(e, cycle, 12))


def _solve(e, cycle, samples, guess=None):
    from pipeline.robots.multibody import load_multibody
    from pipeline.optimise.transcription import TranscriptionLimits, TranscriptionWeights
    p = e.params["optimise"]
    robot = load_multibody(p.robot)
    sched = recorded_walk.schedule(e, cycle)
    reference = hybrid_orbit.MotionReference(evaluate=cycle.evaluate, period_s=cycle.period_s,
                                             switch_times_s=sched.switch_times_s)
    problem, d, dd = hybrid_orbit.build_problem(
        robot, sched, reference,
        TranscriptionWeights(tracking=tuple(p.tracking_weights), effort=p.weight_effort,
                             torque_rate=p.weight_torque_rate, acceleration=p.weight_acceleration),
        TranscriptionLimits(min_normal_force_n=p.min_normal_force_n, friction_mu=p.friction_mu,
                            torque_limit_nm=robot.torque_limit), samples=samples)
    t = np.mod(problem.grid.t0_s + problem.grid.t_s, cycle.period_s)
    prior = tuple(cycle.configuration(t, k) for k in (0, 1, 2))
    settings = replace(p.sqp_settings(), max_iterations=40)
    return problem, hybrid_orbit.solve(problem, d, dd, sched.switch_times_s, settings, prior=prior, guess=guess)


def test_the_refined_guess_is_the_coarse_motion_where_the_knots_coincide(walk):
    e, cycle, coarse_problem, coarse = walk
    assert coarse.optimised.converged
    from pipeline.contact.grid import phase_grid
    fine_grid = phase_grid(recorded_walk.schedule(e, cycle), 24)
    guess = refine(coarse_problem.grid, coarse.motion, fine_grid, coarse.durations_s)
    cf, ff = phase_fraction(coarse_problem.grid), phase_fraction(fine_grid)
    matched = 0
    for p in range(len(fine_grid.start)):
        for k in range(int(fine_grid.start[p]), int(fine_grid.end[p]) + 1):
            same = [c for c in range(int(coarse_problem.grid.start[p]), int(coarse_problem.grid.end[p]) + 1)
                    if abs(cf[c] - ff[k]) < 1e-12]
            if same:
                matched += 1
                c = same[0]
                assert np.abs(guess.q[k] - coarse.motion.q[c]).max() <= 1e-12
                assert np.abs(guess.u[k] - coarse.motion.u[c]).max() <= 1e-12
                assert np.abs(guess.lam[k] - coarse.motion.lam[c]).max() <= 1e-12
    assert matched >= coarse_problem.grid.knots


def test_a_refined_guess_converges_in_fewer_iterations_than_the_human_data(walk):
    e, cycle, coarse_problem, coarse = walk
    from pipeline.contact.grid import phase_grid
    fine_grid = phase_grid(recorded_walk.schedule(e, cycle), 24)
    guess = refine(coarse_problem.grid, coarse.motion, fine_grid, coarse.durations_s)
    _, cold = _solve(e, cycle, 24)
    _, warm = _solve(e, cycle, 24, guess=guess)
    assert cold.optimised.converged and warm.optimised.converged
    assert warm.optimised.iterations < cold.optimised.iterations
    # the same optimum: the costs agree to the solver's tolerance
    assert abs(warm.optimised.history["cost"][-1] - cold.optimised.history["cost"][-1]) <= 1e-4 * abs(
        cold.optimised.history["cost"][-1])


def test_grids_with_different_phases_are_refused(walk):
    e, cycle, coarse_problem, coarse = walk
    from pipeline.contact.grid import phase_grid
    sched = recorded_walk.schedule(e, cycle)
    fewer = replace(sched, modes=sched.modes[:-1], start_s=sched.start_s[:-1])
    with pytest.raises(ValueError, match="phases"):
        refine(coarse_problem.grid, coarse.motion, phase_grid(fewer, 24), coarse.durations_s)
