"""The thesis' ch. 4 conversion: the polynomial state map, the cost's analytic gradient, the descent.

Small problems on the synthetic rocking human of ``test_orbit_transcription`` (θ1 = 0.077 sin ωt,
θ2 = −0.09 sin ωt, T = 1.27 s): its state samples span exactly two directions, so the 4 → 2
reduction loses nothing there.
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.optimise import orbit, thesis_ch4
from pipeline.optimise.orbit_transcription import OrbitLimits, OrbitWeights
from pipeline.optimise.state_map import state_map
from pipeline.robots import stance
from pipeline.robots.model import LEFT, RIGHT, load_robot
from synthetic_motion import synthetic_human


@pytest.fixture(scope="module")
def robot():
    return load_robot("tapdance_small")


@pytest.fixture(scope="module")
def human():
    return synthetic_human()


@pytest.fixture(scope="module")
def orbit_problem(robot, human):
    limits = OrbitLimits(torque_limit_nm=1.5, min_normal_force_n=1.0, friction_mu=0.8,
                         head_limits_rad=robot.head_limits_rad)
    return orbit.build(robot, human, limits, OrbitWeights())


def _samples(human):
    return np.hstack([human.theta_rad, human.theta_dot_rad_s])


def test_map_at_the_identity_coefficients_is_the_identity_with_jacobian_i(human):
    smap = state_map(_samples(human), order=5, rank=2)
    assert smap.n_features == 1 + 4 + (3 + 4 + 5 + 6)           # 1, x, x̂² … x̂⁵
    theta0 = smap.identity_coefficients()
    x = np.random.default_rng(3).normal(scale=[0.1, 0.1, 1.0, 1.0], size=(50, 4))
    np.testing.assert_allclose(smap.apply(theta0, x), x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(smap.jacobian(theta0, x), np.broadcast_to(np.eye(4), (50, 4, 4)),
                               rtol=0, atol=1e-12)


def test_reduction_is_q1_transposed_and_keeps_all_of_a_rank_two_motion(human):
    smap = state_map(_samples(human), order=5, rank=2)
    tx = smap.reduction
    np.testing.assert_allclose(tx @ tx.T, np.eye(2), atol=1e-14)
    assert smap.singular_values[2] <= 1e-12 * smap.singular_values[0]   # s_r ≫ s_{r+1}
    x = _samples(human)
    np.testing.assert_allclose((x @ tx.T) @ tx, x, atol=1e-13)          # x = Q1 x̂ on the data


def test_feature_jacobian_equals_central_differences(human):
    smap = state_map(_samples(human), order=5, rank=2)
    x = np.random.default_rng(4).normal(scale=[0.1, 0.1, 1.0, 1.0], size=(5, 4))
    jac = smap.feature_jacobian(x)
    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        numeric = (smap.features(x + e) - smap.features(x - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, j], numeric, rtol=1e-7, atol=1e-9)


def test_batched_dynamics_equal_stance_forward_on_seeded_states(robot):
    rng = np.random.default_rng(5)
    n = 8
    side = np.array([RIGHT, LEFT] * (n // 2))
    th, thd = rng.normal(0, 0.1, (n, 2)), rng.normal(0, 0.7, (n, 2))
    tau = rng.normal(0, 0.5, n)
    batch = thesis_ch4._stance_batch(robot, side, th, thd, tau)
    data = robot.new_data()
    for k in range(n):
        ref = stance.forward(robot, data, int(side[k]), th[k], thd[k], tau[k], derivatives=True)
        np.testing.assert_allclose(batch.theta_ddot[k], ref.theta_ddot, rtol=0, atol=1e-10)
        np.testing.assert_allclose(batch.d_theta[k], ref.d_theta[:2], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(batch.d_theta_dot[k], ref.d_theta_dot[:2], rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(batch.d_tau[k], ref.d_tau[:2], rtol=1e-12, atol=1e-9)
    # the kinetic energy of a body rotating about its pivot does not depend on the tilt θ1
    np.testing.assert_allclose(batch.d_energy[:, 0], 0.0, atol=1e-12)


@pytest.fixture(scope="module")
def small(robot, human):
    return thesis_ch4.build_ch4(robot, human, thesis_ch4.Ch4Params(order=3, representative_points=6))


def test_small_problem_has_the_representative_points_and_key_poses_of_the_thesis(small):
    assert small.t_s.shape == (8,) and small.key.sum() == 2
    np.testing.assert_allclose(small.t_s[small.key], [0.0, 1.27 / 2], atol=1e-15)
    np.testing.assert_array_equal(small.x[small.key, 0], 0.0)          # double support: θ1 = 0
    np.testing.assert_array_equal(small.side, [RIGHT] * 3 + [LEFT] * 3 + [RIGHT, LEFT])


def test_analytic_gradient_of_j_equals_central_differences(small):
    rng = np.random.default_rng(6)
    theta = small.theta0 + 0.01 * rng.standard_normal(small.theta0.shape)
    mu = small.mu0 + 0.1 * rng.standard_normal(small.mu0.shape)
    ev = thesis_ch4.evaluate(small, theta, mu)
    cost = lambda t, m: thesis_ch4.evaluate(small, t, m, gradient=False).cost
    h = 1e-6
    num_t = np.zeros_like(theta)
    for idx in np.ndindex(theta.shape):
        e = np.zeros_like(theta)
        e[idx] = h
        num_t[idx] = (cost(theta + e, mu) - cost(theta - e, mu)) / (2 * h)
    num_m = np.array([(cost(theta, mu + h * e) - cost(theta, mu - h * e)) / (2 * h)
                      for e in np.eye(mu.size)])
    assert np.max(np.abs(ev.grad_theta - num_t)) <= 1e-6 * np.max(np.abs(num_t))
    assert np.max(np.abs(ev.grad_mu - num_m)) <= 1e-6 * np.max(np.abs(num_m))
    assert min(ev.parts.values()) > 0.0                                 # every term is exercised


def test_at_the_identity_map_only_dynamics_and_energy_are_violated(small):
    ev = thesis_ch4.evaluate(small, small.theta0, small.mu0, gradient=False)
    assert ev.parts["J1"] == 0.0                  # T = id: the rate part is the angles' derivative
    assert ev.parts["J3"] <= 1e-30                # the key poses θ1 = 0 are mapped to themselves
    assert ev.acceleration_residual_max > 5.0     # the human's accelerations are not the robot's
    assert ev.parts["J2"] > 1e3 * ev.parts["J4"]


def test_a_short_descent_lowers_j_by_more_than_ten(small):
    params = thesis_ch4.Ch4Params(order=3, representative_points=6, iterations=300)
    seen = []
    result = thesis_ch4.descend(small, params, seen.append)
    cost = result.history["cost"]
    assert len(seen) == cost.size == 301 and result.iterations == 300
    assert cost[-1] < cost[0] / 10.0
    assert np.all(np.diff(cost) <= 0.0)           # δ = 2e-7 is inside the stable step here
    assert result.history["constraint_violation"][-1] < result.history["constraint_violation"][0]


def test_solve_ch4_returns_a_checked_trajectory_at_the_grid_knots(orbit_problem, human):
    params = thesis_ch4.Ch4Params(iterations=200)
    tr = thesis_ch4.solve_ch4(orbit_problem, human, params)
    k = orbit_problem.grid.knots
    assert tr.method == "thesis-ch4" and tr.iterations == 200 and not tr.converged
    assert tr.theta_rad.shape == (k, 2) and tr.tau_nm.shape == (k,)
    assert set(tr.history) >= {"cost", "J1", "J2", "J3", "J4", "constraint_violation", "time_s"}
    assert tr.history["cost"].size == 201 and tr.history["cost"][-1] < tr.history["cost"][0]
    numbers = [v for v in tr.checks.values() if not isinstance(v, list)]
    assert np.all(np.isfinite(numbers)) and np.all(np.isfinite(tr.checks["tracking_rms_rad"]))
    # not forced: the motion violates the dynamics by about what the descent left in J2
    assert tr.checks["eom_residual_max"] > 1e-3
    # the map keeps the stance switches where the human has them (knots at the human's instants)
    assert tr.checks["switch_time_error_s"] <= 1e-12
