"""Thesis ch. 6 (acceleration series as design variables) on the core, for the tap dancer on a
small synthetic human cycle (n = 30 samples) and for biped7 on the recorded walk.

The human rocks sinusoidally, θ1 = 0.077 sin(2πt/T), θ2 = −0.09 sin(2πt/T), T = 1.27 s, sampled
30 times a cycle (as in ``test_orbit_transcription``); the robot's floating base is held by the
mode's holds as penalties (J_c), its two stances from the human's switches.
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.optimise.integration_matrices import integration_matrices
from pipeline.optimise.thesis_ch6 import Ch6Params, Ch6Problem, descend, knot_series, solve_ch6

import recorded_walk
from synthetic_motion import check_series_result, sampled_core_cycle

TRACKING = np.array([1.0, 0.05])


@pytest.fixture(scope="module")
def cycle():
    return sampled_core_cycle()[0]


# -- integration matrices -------------------------------------------------------------------------

def test_f1_f2_are_the_thesis_ones_and_euler_is_f2_squared():
    m = integration_matrices(6, 0.1, "euler")
    np.testing.assert_array_equal(m.F1, np.ones((1, 6)))
    np.testing.assert_allclose(m.F2, 0.1 * np.triu(np.ones((6, 6)), k=1), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(m.V, m.F2)
    np.testing.assert_allclose(m.P, m.F2 @ m.F2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(m.ramp, 0.1 * np.arange(6), rtol=0, atol=1e-15)


def test_linear_scheme_integrates_linear_accelerations_exactly_at_and_between_samples():
    """θ cubic ⇔ θ̈ linear: samples and the interpolant equal the closed form to 1e-12."""
    n, dt = 40, 0.02
    m = integration_matrices(n, dt, "linear")
    c = np.array([[0.3, -1.2, 0.7, 2.1], [-0.1, 0.4, -2.0, 5.0]])      # θ_i = Σ c_ij t^j

    def poly(t, d):
        t = np.asarray(t)[:, None]
        if d == 0:
            return c[:, 0] + c[:, 1] * t + c[:, 2] * t ** 2 + c[:, 3] * t ** 3
        if d == 1:
            return c[:, 1] + 2 * c[:, 2] * t + 3 * c[:, 3] * t ** 2
        return 2 * c[:, 2] + 6 * c[:, 3] * t

    t = np.arange(n) * dt
    theta, theta_dot = m.integrate(poly(t, 0)[0], poly(t, 1)[0], poly(t, 2))
    assert np.max(np.abs(theta - poly(t, 0))) <= 1e-12
    assert np.max(np.abs(theta_dot - poly(t, 1))) <= 1e-12
    between = np.linspace(0.0, (n - 1) * dt, 97)
    for got, d in zip(m.evaluate(poly(t, 0)[0], poly(t, 1)[0], poly(t, 2), between), (0, 1, 2)):
        assert np.max(np.abs(got - poly(between, d))) <= 1e-12


def test_euler_scheme_matches_its_own_closed_form_for_a_constant_acceleration():
    """Thesis 6.5 literally: θ_k = θ_1 + (k−1)Δt θ̇_1 + a Δt² (k−1)(k−2)/2, not a Δt² (k−1)²/2."""
    n, dt, a, v = 50, 0.01, 3.0, -0.4
    m = integration_matrices(n, dt, "euler")
    theta, theta_dot = m.integrate(np.array([0.2]), np.array([v]), np.full((n, 1), a))
    k = np.arange(1, n + 1)
    np.testing.assert_allclose(theta[:, 0], 0.2 + (k - 1) * dt * v + a * dt ** 2 * (k - 1) * (k - 2) / 2,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(theta_dot[:, 0], v + (k - 1) * dt * a, rtol=0, atol=1e-12)
    # the first-order error the "linear" scheme removes: a Δt² (k−1)/2 at sample k
    exact = integration_matrices(n, dt, "linear").integrate(np.array([0.2]), np.array([v]),
                                                            np.full((n, 1), a))[0]
    assert np.max(np.abs(exact[:, 0] - theta[:, 0])) == pytest.approx(a * dt ** 2 * (n - 1) / 2, rel=1e-9)


@pytest.mark.parametrize("scheme", ["linear", "euler"])
def test_zero_sums_of_accelerations_and_rates_close_the_series_on_itself(scheme):
    """6.10–6.11: with Σθ̈ = Σθ̇ = 0, one more step of the recursion lands on (θ_1, θ̇_1)."""
    n, dt = 30, 0.05
    m = integration_matrices(n, dt, scheme)
    rng = np.random.default_rng(3)
    thdd = rng.standard_normal((n, 1))
    thdd -= thdd.mean()
    thd1 = -(m.V.sum(axis=1) @ thdd) / n
    theta, theta_dot = m.integrate(np.array([0.1]), thd1, thdd)
    np.testing.assert_allclose(m.closure_error(thd1, thdd), 0.0, atol=1e-12)
    np.testing.assert_allclose(m.closure_rows() @ np.concatenate([[0.1], thd1, thdd[:, 0]]),
                               m.closure_error(thd1, thdd)[:, 0], atol=1e-12)
    a_next = thdd[0] if scheme == "linear" else 0.0       # periodic wrap θ̈_{n+1} = θ̈_1
    if scheme == "linear":
        rate = theta_dot[-1] + dt * (thdd[-1] + a_next) / 2
        angle = theta[-1] + dt * theta_dot[-1] + dt ** 2 * (2 * thdd[-1] + a_next) / 6
    else:
        rate, angle = theta_dot[-1] + dt * thdd[-1], theta[-1] + dt * theta_dot[-1]
    assert abs(float(rate[0] - thd1[0])) <= 1e-12 and abs(float(angle[0] - 0.1)) <= 1e-12


# -- the optimisation -----------------------------------------------------------------------------

def test_start_is_the_sampled_motion_closed_exactly(cycle):
    p = Ch6Problem(cycle, Ch6Params(), TRACKING)
    Q, V, A, U = p.motion(p.x0)
    assert np.max(np.abs(p.closure @ p.x0)) <= 1e-12
    # the periodic cubic spline through the sampled positions: the linear scheme integrates its
    # accelerations back onto them
    assert np.max(np.abs(Q - cycle.q)) <= 1e-12
    assert np.max(np.abs(V - cycle.v)) <= 1e-12
    assert np.max(np.abs(U)) <= float(np.max(p.torque_limit))


def test_analytic_gradient_and_force_jacobian_match_central_differences(cycle):
    p = Ch6Problem(cycle, Ch6Params(), TRACKING)
    rng = np.random.default_rng(11)
    x = p.x0 + 0.02 * rng.standard_normal(p.x0.size) * np.abs(p.x0).clip(0.05)
    ev = p.evaluate(x)
    h = 1e-6 * np.maximum(1.0, np.abs(x))
    grad, dforce = np.empty(x.size), np.empty((ev.forces.size, x.size))
    for j in range(x.size):
        dx = np.zeros(x.size)
        dx[j] = h[j]
        hi, lo = p.evaluate(x + dx, derivatives=False), p.evaluate(x - dx, derivatives=False)
        grad[j] = (hi.cost - lo.cost) / (2 * h[j])
        dforce[:, j] = (hi.forces - lo.forces) / (2 * h[j])
    assert np.max(np.abs(ev.gradient - grad)) <= 1e-5 * np.max(np.abs(grad))
    assert np.max(np.abs(ev.forces_jacobian - dforce)) <= 1e-5 * np.max(np.abs(dforce))


def test_the_mass_metric_weighs_each_coordinate_by_its_mean_inertia(cycle):
    from pipeline.dynamics.eom import mass_matrix
    p = Ch6Problem(cycle, Ch6Params(eom_metric="mass"), TRACKING)
    robot = cycle.problem.robot
    data = robot.new_data()
    diag = np.mean([np.diag(mass_matrix(robot, data, q)) for q in cycle.q], axis=0)
    np.testing.assert_allclose(p.eom_metric, diag / diag.mean(), rtol=1e-12)
    plain = Ch6Problem(cycle, Ch6Params(), TRACKING)
    eom_rows = slice(0, cycle.n * robot.nv)
    ratio = p.evaluate(p.x0).residual[eom_rows] / plain.evaluate(plain.x0).residual[eom_rows]
    np.testing.assert_allclose(ratio, np.repeat(np.sqrt(p.eom_metric), cycle.n), rtol=1e-9)


@pytest.fixture(scope="module")
def hundred_steps(cycle):
    p = Ch6Problem(cycle, Ch6Params(iterations=100), TRACKING)
    x, rows, _ = descend(p)
    return p, x, rows


def test_projection_keeps_the_series_closed_over_100_real_updates(hundred_steps):
    p, x, rows = hundred_steps
    assert len(rows) == 101
    assert max(r.periodicity for r in rows) <= 1e-11
    # the claim has teeth: the unprojected gradient step would open the cycle
    ev = p.evaluate(x)
    raw = -rows[-1].step_length * (p.scale ** 2) * ev.gradient
    assert np.max(np.abs(p.closure @ raw)) >= 1e-6


def test_hundred_steps_lower_the_cost_and_the_dynamics_residual(hundred_steps):
    _, _, rows = hundred_steps
    cost = np.array([r.cost for r in rows])
    assert cost[-1] <= 0.05 * cost[0]
    assert rows[-1].constraint_violation <= 0.3 * rows[0].constraint_violation


def test_gauss_newton_steps_reach_a_lower_cost_in_fewer_iterations(cycle, hundred_steps):
    p = Ch6Problem(cycle, Ch6Params(iterations=15, step="gauss-newton"), TRACKING)
    _, rows, _ = descend(p)
    assert rows[-1].cost < hundred_steps[2][-1].cost
    assert max(r.periodicity for r in rows) <= 1e-11


def test_torque_limit_holds_at_every_iterate_when_it_binds():
    cycle, _ = sampled_core_cycle(torque_limit_nm=0.01)
    p = Ch6Problem(cycle, Ch6Params(iterations=30), TRACKING)
    assert np.max(np.abs(p.unpack(p.x0)[3])) == pytest.approx(0.01)   # inverse dynamics peak above it
    x, rows, _ = descend(p)
    assert max(r.max_abs_torque_nm for r in rows) <= 0.01
    assert rows[-1].cost < rows[0].cost


def test_floor_force_correction_raises_the_smallest_normal_force(cycle):
    start = Ch6Problem(cycle, Ch6Params(), TRACKING).evaluate(Ch6Problem(cycle, Ch6Params(), TRACKING).x0)
    f_min = start.normal_force_min + 0.3                  # above the start's smallest λ_n
    raised, _ = sampled_core_cycle(min_normal_force_n=f_min)
    p = Ch6Problem(raised, Ch6Params(iterations=10), TRACKING)
    x, rows, _ = descend(p)
    assert rows[0].min_normal_force_n < f_min - 0.2
    assert rows[1].corrections > 0
    assert rows[-1].min_normal_force_n >= f_min - 0.02


def test_solve_ch6_returns_a_checked_trajectory(cycle):
    problem = cycle.problem
    seen = []
    traj, motion = solve_ch6(cycle, Ch6Params(iterations=20), TRACKING,
                             problem.grid.t0_s + problem.grid.t_s[problem.grid.start], seen.append)
    check_series_result(traj, seen, problem, "thesis-ch6", 20)


@recorded_walk.needs_data
def test_a_walking_base_travels_and_the_cycle_closes_modulo_its_travel():
    experiment = recorded_walk.experiment()
    stride = recorded_walk.stride(experiment)
    from pipeline.optimise import hybrid_orbit
    from pipeline.optimise.sampled_cycle import sample_cycle
    from pipeline.optimise.transcription import Layout
    problem, x0 = recorded_walk.problem(experiment, stride, samples=12)
    base, _ = hybrid_orbit.unpack(problem, Layout(problem), x0)
    cycle = sample_cycle(problem, base, 12, stride.evaluate, stride.period_s, stride.configuration)
    p = Ch6Problem(cycle, Ch6Params(iterations=3), np.ones(len(problem.robot.motion_index)))
    bx = problem.robot.base_index[0]
    # one closure row fewer than 2 nv: the base's x rate sum is free (the gait advances)
    assert p.closure.shape[0] == 2 * problem.robot.nv - 1
    x, _, _ = descend(p)
    q, v, a, u = knot_series(p, x)
    g = problem.grid
    travel = q[int(g.end[-1]), bx] - q[int(g.start[0]), bx]
    assert travel > 0.05                                  # the stride's 0.1 m or so
    rest = [i for i in range(problem.robot.nq) if i != bx]
    assert np.max(np.abs(q[int(g.end[-1]), rest] - q[int(g.start[0]), rest])) < 1e-9
    assert np.max(np.abs(v[int(g.end[-1])] - v[int(g.start[0])])) < 1e-9
