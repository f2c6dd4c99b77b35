"""Thesis ch. 6 (acceleration series as design variables) on a small synthetic human cycle (n = 30).

The human rocks sinusoidally, θ1 = 0.077 sin(2πt/T), θ2 = −0.09 sin(2πt/T), T = 1.27 s, sampled
30 times a cycle (as in ``test_orbit_transcription``); only the fields the method reads are filled.
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.optimise.integration_matrices import integration_matrices
from pipeline.optimise.thesis_ch6 import Ch6Params, build_ch6, descend, solve_ch6
from pipeline.optimise.trajectory import RobotTrajectory

from synthetic_motion import orbit_problem, synthetic_human


@pytest.fixture(scope="module")
def human():
    return synthetic_human()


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

def test_start_is_the_human_closed_exactly(human):
    p = build_ch6(orbit_problem(), human, Ch6Params())
    theta, theta_dot, thdd, _ = p.motion(p.x0)
    assert np.max(np.abs(p.closure_error(p.x0))) <= 1e-13
    np.testing.assert_allclose(thdd, human.theta_ddot_rad_s2, atol=1e-13)   # a sinusoid sums to 0
    # the scheme's O(Δt²) integration error from the human's own accelerations, n = 30
    assert np.max(np.abs(theta - human.theta_rad)) <= 2e-3
    assert np.max(np.abs(theta_dot - human.theta_dot_rad_s)) <= 5e-3


def test_analytic_gradient_and_force_jacobian_match_central_differences(human):
    p = build_ch6(orbit_problem(), human, Ch6Params())
    rng = np.random.default_rng(11)
    x = p.x0 + 0.02 * rng.standard_normal(p.x0.size) * np.abs(p.x0).clip(0.05)
    ev = p.evaluate(x)
    h = 1e-6 * np.maximum(1.0, np.abs(x))
    grad, dlam = np.empty(x.size), np.empty((p.n, x.size))
    for j in range(x.size):
        dx = np.zeros(x.size)
        dx[j] = h[j]
        hi, lo = p.evaluate(x + dx, derivatives=False), p.evaluate(x - dx, derivatives=False)
        grad[j] = (hi.cost - lo.cost) / (2 * h[j])
        dlam[:, j] = (hi.normal_force - lo.normal_force) / (2 * h[j])
    assert np.max(np.abs(ev.gradient - grad)) <= 1e-6 * np.max(np.abs(grad))
    assert np.max(np.abs(ev.normal_force_jacobian - dlam)) <= 1e-6 * np.max(np.abs(dlam))


@pytest.fixture(scope="module")
def hundred_steps(human):
    p = build_ch6(orbit_problem(), human, Ch6Params(iterations=100))
    x, rows, _ = descend(p)
    return p, x, rows


def test_projection_keeps_the_series_closed_over_100_real_updates(hundred_steps):
    p, x, rows = hundred_steps
    assert len(rows) == 101
    assert max(r.periodicity for r in rows) <= 1e-12
    assert np.max(np.abs(p.closure_error(x))) <= 1e-12
    # the claim has teeth: the unprojected gradient step would open the cycle
    ev = p.evaluate(x)
    raw = -rows[-1].step_length * (p.scale ** 2) * ev.gradient
    assert np.max(np.abs(p.closure @ raw)) >= 1e-6


def test_hundred_steps_lower_the_cost_and_the_dynamics_residual(hundred_steps):
    _, _, rows = hundred_steps
    cost = np.array([r.cost for r in rows])
    assert cost[-1] <= 0.01 * cost[0]                       # measured: 321 → 1.15
    assert rows[-1].constraint_violation <= 0.1 * rows[0].constraint_violation   # 19 → 1.0 rad/s²


def test_torque_limit_holds_at_every_iterate_when_it_binds(human):
    p = build_ch6(orbit_problem(torque_limit_nm=0.01), human, Ch6Params(iterations=30))
    assert np.max(np.abs(p.unpack(p.x0)[3])) == pytest.approx(0.01)   # inverse dynamics peak 0.013
    x, rows, _ = descend(p)
    assert max(r.max_abs_torque_nm for r in rows) <= 0.01
    assert rows[-1].cost < rows[0].cost


def test_floor_force_correction_raises_the_smallest_normal_force(human):
    """F_min above the start's min λ_n (31.44 N): 6.12–6.19 push it up within a few iterations."""
    p = build_ch6(orbit_problem(min_normal_force_n=31.6), human, Ch6Params(iterations=10))
    x, rows, _ = descend(p)
    assert rows[0].min_normal_force_n < 31.45
    assert rows[1].corrections > 0
    assert rows[-1].min_normal_force_n >= 31.6 - 0.01


def test_solve_ch6_returns_a_checked_trajectory(human):
    problem = orbit_problem()
    seen = []
    traj = solve_ch6(problem, human, Ch6Params(iterations=20), seen.append)
    assert isinstance(traj, RobotTrajectory)
    assert traj.method == "thesis-ch6"
    assert traj.iterations == 20 == len(seen) - 1 == len(traj.history["cost"]) - 1
    assert traj.theta_rad.shape == (problem.grid.knots, 2)
    assert traj.history["cost"][-1] < traj.history["cost"][0]
    for key, value in traj.checks.items():
        assert np.all(np.isfinite(value)), key
    assert traj.checks["max_abs_torque_nm"] <= problem.limits.torque_limit_nm
    # no impact model: the velocity jump the impact map asks for is not in the motion
    assert traj.checks["periodicity_error"] > 1e-3
