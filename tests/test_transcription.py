"""Claims about the core's hybrid transcription (``pipeline.optimise.transcription``) on the tap
dancer and a small synthetic human cycle (θ1 = 0.077 sin ωt, θ2 = −0.09 sin ωt, T = 1.27 s):

- every constraint Jacobian (equations of motion, holds, integration, impacts, inequalities, the
  free period's columns) is exact: it matches central finite differences;
- the core's equations of motion and impact map reproduce today's hand-checked two-link values
  (``pipeline.robots.stance`` / ``impact``, themselves checked against thesis appendix B);
- the SQP finds an orbit that holds every constraint to round-off, and it meets the two-link
  formulation's orbit as the grid refines (they differ by the discretisation of the base's motion);
- with ``free_period`` the robot finds its own period inside the bounds;
- ``unload_at_lift_off`` changes nothing on a schedule without a lift-off (the tap dancer's
  switches are touchdowns).
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.contact.from_stance import two_stance_schedule
from pipeline.optimise import orbit
from pipeline.optimise.hybrid_orbit import MotionReference, baseline, build_problem, pack, solve
from pipeline.optimise.motion_checks import KnotMotion, eom_residual, impact_map
from pipeline.optimise.orbit_transcription import OrbitLimits, OrbitWeights
from pipeline.optimise.qp import QpSettings
from pipeline.optimise.sqp import SqpSettings
from pipeline.optimise.transcription import (Layout, TranscriptionLimits, TranscriptionWeights,
                                             build_transcription)
from pipeline.robots import impact as two_link_impact
from pipeline.robots import stance
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.robots.multibody import load_multibody

from synthetic_motion import PERIOD, SAMPLES, synthetic_human

SETTINGS = SqpSettings(qp=QpSettings(mu_eq=1e-8, mu_in=1e-8))


def _problem(samples: int = SAMPLES, free_period: bool = False, com_margin_m: float = 0.0):
    human = synthetic_human()
    robot = load_multibody("tapdance_small")
    schedule = two_stance_schedule(human.period_s, human.switch_times_s, ("right_foot",),
                                   ("left_foot",), "synthetic")
    reference = MotionReference(human.evaluate, human.period_s, human.switch_times_s)
    problem, rd, rdd = build_problem(robot, schedule, reference,
                                     TranscriptionWeights(tracking=(1.0, 0.05), effort=0.1, torque_rate=10.0),
                                     TranscriptionLimits(1.0, 0.8, robot.torque_limit), samples,
                                     free_period=free_period,
                                     com_between=("left_foot", "right_foot") if com_margin_m else None,
                                     com_margin_m=com_margin_m)
    return human, problem, rd, rdd


@pytest.fixture(scope="module")
def solved():
    human, problem, rd, rdd = _problem()
    return human, problem, solve(problem, rd, rdd, human.switch_times_s, SETTINGS)


def test_every_constraint_jacobian_matches_central_finite_differences():
    human, problem, rd, rdd = _problem(samples=12, free_period=True, com_margin_m=0.004)
    layout = Layout(problem)
    x0 = pack(problem, layout, baseline(problem, rd, rdd))
    nlp, layout = build_transcription(problem, x0)
    rng = np.random.default_rng(7)
    x = x0 + 1e-3 * rng.normal(size=x0.shape) * nlp.variable_scale
    for fun in (nlp.constraints, nlp.inequalities):
        _, jac = fun(x)
        jac = jac.toarray()
        step = 1e-6
        fd = np.empty_like(jac)
        for i in range(x.shape[0]):
            e = np.zeros_like(x)
            e[i] = step * max(1.0, abs(x[i]))
            fd[:, i] = (fun(x + e)[0] - fun(x - e)[0]) / (2 * e[i])
        assert np.max(np.abs(jac - fd)) < 1e-6 * max(1.0, np.max(np.abs(jac)))


@pytest.mark.parametrize("side", [RIGHT, LEFT])
def test_the_core_equations_and_impact_reproduce_the_hand_checked_two_link_values(side):
    _, problem, _, _ = _problem(samples=12)
    robot, old = problem.robot, load_robot("tapdance_small")
    rng = np.random.default_rng(11)
    phase = 0 if side == RIGHT else 1
    k = int(problem.grid.start[phase]) + 2
    for _ in range(5):
        th, thd, thdd = rng.normal(scale=0.2, size=2), rng.normal(size=2), rng.normal(size=2)
        tau, lam = rng.normal(), rng.normal(size=2) + [0.0, 30.0]
        q, v, a = stance.pinned_state(old, side, th, thd, thdd)
        e_old = stance.residual(old, old.new_data(), side, th, thd, thdd, tau, lam, jacobian=False)
        K = problem.grid.knots
        m = KnotMotion(q=np.tile(q, (K, 1)), v=np.tile(v, (K, 1)), a=np.tile(a, (K, 1)),
                       u=np.full((K, 1), tau), lam=tuple(np.array(lam) for _ in range(K)))
        e_new = eom_residual(robot, problem.terms, problem.frame_ids, problem.grid, m)[k]
        np.testing.assert_allclose(e_new, e_old, atol=1e-12)
        # touchdown of the other foot: the same post-impact velocity
        th0 = np.array([0.0, th[1]])
        q0, v0, _ = stance.pinned_state(old, side, th0, thd)
        imp = two_link_impact.impact(old, old.new_data(), side, th0, thd)
        after = problem.terms[1 - phase]
        v_plus, _ = impact_map(robot, q0, v0, after, problem.frame_ids)
        np.testing.assert_allclose(v_plus, imp.v_plus, atol=1e-12)


def test_the_orbit_holds_every_constraint_and_is_close_to_the_two_link_orbit(solved):
    human, problem, out = solved
    c = out.optimised.checks
    assert out.optimised.converged and out.optimised.iterations <= 10
    assert c["eom_residual_max"] < 1e-8
    assert c["periodicity_error"] < 1e-8
    assert c["stance_foot_drift_m"] < 1e-10 and c["contact_drift_velocity_m_s"] < 1e-10
    assert c["swing_clearance_min_m"] > -1e-10
    assert c["min_normal_force_n"] >= 1.0 - 1e-9 and c["max_friction_ratio"] <= 0.8 + 1e-9
    assert c["switch_time_error_s"] < 1e-12
    assert c["velocity_correction_max"] < 1e-6
    assert out.baseline.checks["eom_residual_max"] > 0.1      # the unoptimised data is infeasible


def _gap_to_two_link_orbit(samples: int) -> float:
    human, problem, rd, rdd = _problem(samples=samples)
    core = solve(problem, rd, rdd, human.switch_times_s, SETTINGS).optimised
    old_robot = load_robot("tapdance_small")
    limits = OrbitLimits(torque_limit_nm=1.5, min_normal_force_n=1.0, friction_mu=0.8,
                         head_limits_rad=old_robot.head_limits_rad)
    old = orbit.solve_orbit(orbit.build(old_robot, human, limits, OrbitWeights(1.0, 0.05, 0.1, 10.0),
                                        samples=samples), SqpSettings())
    return float(np.max(np.abs(old.theta_rad - core.theta_rad)) / np.max(np.abs(old.theta_rad)))


def test_the_core_orbit_converges_on_the_two_link_orbit_as_the_grid_refines():
    # the two formulations differ only in how the base moves between knots (pinned-foot minimal
    # coordinates against piecewise-linear accelerations of every coordinate with the foot held
    # at the knots), so their orbits meet as Δt → 0: measured 2.04e-3 of the amplitude at
    # N = 30, 1.01e-3 at N = 60, 6.3e-4 at N = 120 (first order in Δt; on the recorded walk at
    # N = 200, 1.0e-5 rad = 1e-4 of the amplitude)
    coarse, fine = _gap_to_two_link_orbit(30), _gap_to_two_link_orbit(60)
    assert fine < 1.2e-3
    assert coarse / fine > 1.8


def test_a_free_period_orbit_finds_its_own_period_inside_the_bounds():
    human, problem, rd, rdd = _problem(free_period=True)
    out = solve(problem, rd, rdd, human.switch_times_s, SETTINGS)
    c = out.optimised.checks
    assert out.optimised.converged
    assert c["eom_residual_max"] < 1e-8 and c["periodicity_error"] < 1e-8
    period = out.optimised.period_s
    assert 0.7 * PERIOD <= period <= 1.3 * PERIOD
    assert abs(period - PERIOD) > 1e-3   # the robot's own period is not the human's


def test_a_centre_of_mass_margin_keeps_the_orbit_further_from_tipping():
    human, problem, rd, rdd = _problem(com_margin_m=0.008)
    out = solve(problem, rd, rdd, human.switch_times_s, SETTINGS)
    free = solve(*_problem()[1:], human.switch_times_s, SETTINGS)
    assert out.optimised.converged and out.optimised.checks["eom_residual_max"] < 1e-8
    # feet ±0.025 m: the optimised orbit's centre of mass comes within 6 mm of the stance foot
    # (tilt peak 0.106 rad); held 8 mm inside each foot, the tilt peaks lower
    peak, peak_free = (np.max(np.abs(o.optimised.theta_rad[:, 0])) for o in (out, free))
    assert peak < peak_free


def test_the_cycle_closes_modulo_a_forward_travel_d():
    # q(T) = q(0) + d e_x: a walk that ends 0.3 m further on closes its cycle with d = +0.3 m
    _, problem, rd, rdd = _problem(samples=12)
    layout = Layout(problem)
    x = pack(problem, layout, baseline(problem, rd, rdd))
    nlp, layout = build_transcription(problem, x)
    row = nlp.eq_labels.index("continuity[switch=1,slide_x]")
    x[layout.q[problem.grid.end[-1]]] = x[layout.q[problem.grid.start[0]]] + 0.3
    x[layout.d] = 0.3
    assert abs((nlp.A @ x - nlp.b)[row]) < 1e-15
    x[layout.d] = -0.3
    assert abs((nlp.A @ x - nlp.b)[row]) == pytest.approx(0.6)


def test_unloading_at_lift_off_changes_nothing_without_a_lift_off():
    from dataclasses import replace
    _, problem, rd, rdd = _problem(samples=12)
    layout = Layout(problem)
    assert layout.touchdown.all()
    x0 = pack(problem, layout, baseline(problem, rd, rdd))
    off, _ = build_transcription(problem, x0)
    on, _ = build_transcription(replace(problem, unload_at_lift_off=True), x0)
    assert on.eq_labels == off.eq_labels and on.ineq_labels == off.ineq_labels
    assert (on.A != off.A).nnz == 0 and (on.C != off.C).nnz == 0
    for name in ("b", "l", "u"):
        assert np.array_equal(getattr(on, name), getattr(off, name))
