"""Thesis ch. 4 ("thesis-ch4") on the core: the polynomial state map, and the method on n uniform
samples of the core's problem for the tap dancer on the synthetic rocking human.

The human rocks sinusoidally, θ1 = 0.077 sin(2πt/T), θ2 = −0.09 sin(2πt/T), T = 1.27 s (switches at
t = 0 and T/2): its states (θ1, θ2, θ̇1, θ̇2) span exactly two directions, so the 4 → 2 reduction
loses nothing. The robot's state is the core's (q, v), floating base included, its two stances
from the human's switches (``synthetic_motion.sampled_core_cycle``, here with n = 12 samples).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pipeline.errors import ParamError
from pipeline.optimise import thesis_ch4 as ch4
from pipeline.optimise.state_map import state_map

from synthetic_motion import sampled_core_cycle, synthetic_human

N = 12
QUICK = dict(order=3, representative_points=N)


@pytest.fixture(scope="module")
def cycle():
    return sampled_core_cycle(samples=N)[0]


def _samples(human):
    return np.hstack([human.theta_rad, human.theta_dot_rad_s])


# -- the state map (4.8–4.14) -----------------------------------------------------------------------

@pytest.mark.parametrize("dimension", [4, 6])
def test_map_at_the_identity_coefficients_is_the_identity_with_jacobian_i(dimension):
    rng = np.random.default_rng(3)
    samples = rng.normal(size=(40, dimension))
    smap = state_map(samples, order=5, rank=2)
    assert smap.n_features == 1 + dimension + (3 + 4 + 5 + 6)        # 1, x, x̂² … x̂⁵
    theta0 = smap.identity_coefficients()
    x = rng.normal(size=(50, dimension))
    np.testing.assert_allclose(smap.apply(theta0, x), x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(smap.jacobian(theta0, x), np.broadcast_to(np.eye(dimension), (50,) + (dimension,) * 2),
                               rtol=0, atol=1e-12)


def test_reduction_is_q1_transposed_and_keeps_all_of_a_rank_two_motion():
    x = _samples(synthetic_human())
    smap = state_map(x, order=5, rank=2)
    tx = smap.reduction
    np.testing.assert_allclose(tx @ tx.T, np.eye(2), atol=1e-14)
    assert smap.singular_values[2] <= 1e-12 * smap.singular_values[0]   # s_r ≫ s_{r+1}
    np.testing.assert_allclose((x @ tx.T) @ tx, x, atol=1e-13)          # x = Q1 x̂ on the data


def test_feature_jacobian_equals_central_differences():
    smap = state_map(_samples(synthetic_human()), order=5, rank=2)
    x = np.random.default_rng(4).normal(scale=[0.1, 0.1, 1.0, 1.0], size=(5, 4))
    jac = smap.feature_jacobian(x)
    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        numeric = (smap.features(x + e) - smap.features(x - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, j], numeric, rtol=1e-7, atol=1e-9)


# -- the problem on the core ------------------------------------------------------------------------

def test_start_is_the_identity_on_the_motion_joints_and_the_start_torques(cycle):
    p = ch4.Ch4Problem(cycle, ch4.Ch4Params(**QUICK))
    ev = p.evaluate(p.pack(p.theta0, p.mu0), derivatives=False)
    mi = list(cycle.problem.robot.motion_index)
    np.testing.assert_allclose(ev.q[:, mi], cycle.reference, rtol=0, atol=1e-12)       # T0(x) = x (4.33)
    np.testing.assert_array_equal(p.mu0, cycle.u)                                     # least-squares ID
    assert np.max(np.abs(ev.key)) <= 1e-12          # θ1 = 0 at the human's switches: J3 = 0 already
    np.testing.assert_allclose(p.key_t_s, [0.0, cycle.problem.grid.period_s / 2], atol=1e-12)
    # the base rows: an affine function of x cannot put the base where either foot holds it (the
    # held base bends at each switch), so the start's holds are off by about a millimetre
    assert 1e-4 < ev.hold_error_m < 2e-3


def test_analytic_gradient_matches_central_differences_of_the_cost(cycle):
    p = ch4.Ch4Problem(cycle, ch4.Ch4Params(**QUICK))
    rng = np.random.default_rng(11)
    z0 = p.pack(p.theta0, p.mu0)
    z = z0 + 0.01 * rng.standard_normal(z0.size) * np.abs(z0).clip(0.05)
    grad = p.evaluate(z).gradient
    numeric = np.empty(z.size)
    for j in range(z.size):
        h = 1e-6 * max(1.0, abs(z[j]))
        dz = np.zeros(z.size)
        dz[j] = h
        numeric[j] = (p.evaluate(z + dz, derivatives=False).cost - p.evaluate(z - dz, derivatives=False).cost) / (2 * h)
    assert np.max(np.abs(grad - numeric)) <= 1e-5 * np.max(np.abs(numeric))


def test_the_cost_and_the_dynamics_residual_fall_and_scaling_beats_the_thesis_fixed_step(cycle):
    seen = []
    scaled = ch4.Ch4Problem(cycle, ch4.Ch4Params(**QUICK, iterations=60))
    _, rows, _ = ch4.descend(scaled, seen.append)
    assert len(seen) == len(rows) == 61
    cost = np.array([r.cost for r in rows])
    assert np.all(np.diff(cost) <= 1e-12 * cost[:-1])                   # monotone (backtracking)
    assert cost[-1] < 0.05 * cost[0]
    assert rows[-1].constraint_violation < 0.3 * rows[0].constraint_violation
    fixed = ch4.Ch4Problem(cycle, ch4.Ch4Params(**QUICK, iterations=60, step_rule="fixed"))
    _, rows_fixed, _ = ch4.descend(fixed)
    assert rows_fixed[-1].cost < rows_fixed[0].cost
    assert cost[-1] < 0.2 * rows_fixed[-1].cost


def test_the_key_pose_term_vanishes_at_the_optimum_of_a_key_pose_only_cost(cycle):
    """Only J3 weighted and the start's leg angle offset by 0.05 rad: J3 = 2 × 0.05² at the start,
    and the descent drives it to zero (a linear least-squares problem in Θ_T)."""
    weights = ch4.Ch4Weights(velocity=0.0, acceleration=0.0, key_pose=1.0, energy=0.0, hold_position=0.0,
                             hold_velocity=0.0)
    p = ch4.Ch4Problem(cycle, ch4.Ch4Params(**QUICK, weights=weights, iterations=50, step_fraction=1.0))
    tilt = cycle.problem.robot.motion_index[0]
    p.theta0[tilt, 0] += 0.05
    _, rows, converged = ch4.descend(p)
    assert rows[0].J3 == pytest.approx(2 * 0.05 ** 2, rel=1e-9)
    # stopped by the gradient tolerance (|∇J| ≤ 1e-6 of the start's) in a dozen steps
    assert converged and len(rows) < 20
    assert rows[-1].J3 <= 1e-10 * rows[0].J3 and rows[-1].max_abs_key <= 1e-6


def test_solve_ch4_returns_a_checked_trajectory_whose_checks_are_recomputed(cycle):
    problem = cycle.problem
    seen = []
    params = ch4.Ch4Params(**QUICK, iterations=30)
    traj, motion = ch4.solve_ch4(cycle, params, np.array([1.0, 0.05]),
                                 problem.grid.t0_s + problem.grid.t_s[problem.grid.start], seen.append)
    assert traj.method == "thesis-ch4" and not traj.converged
    assert traj.iterations == 30 == len(seen) - 1 == len(traj.history["cost"]) - 1
    assert traj.q.shape == (problem.grid.knots, problem.robot.nq)
    assert traj.history["cost"][-1] < 0.05 * traj.history["cost"][0]
    for key, value in traj.checks.items():
        assert np.all(np.isfinite(value)), key
    # holds as penalties at 12 samples, impacts not modelled: measured 3.1 mm of foot drift at the
    # knots (0.5 mm at the samples), a 0.02 velocity jump at the switches, λn ≥ 32 N
    assert 1e-4 < traj.checks["stance_foot_drift_m"] < 5e-3
    assert traj.checks["periodicity_error"] > 1e-4
    assert traj.checks["min_normal_force_n"] > 20.0
    # the knots are the human's knot states through the final map, a its rate along the human flow
    p = ch4.Ch4Problem(cycle, params)
    z = p.pack(*[np.asarray(x) for x in (p.theta0, p.mu0)])
    assert not np.allclose(ch4.knot_motion(p, z)[0], traj.q)             # the map moved
    # the checks are the core's, not the descent's: the EoM residual is not forced to zero
    assert traj.checks["eom_residual_max"] > 1e-3
    assert traj.history["constraint_violation"][-1] == pytest.approx(seen[-1].constraint_violation)


# -- what it refuses --------------------------------------------------------------------------------

def test_it_refuses_what_it_cannot_do_with_a_clear_error(cycle):
    with pytest.raises(ParamError, match='initial_inputs = "human".*no human torques'):
        ch4.Ch4Problem(cycle, ch4.Ch4Params(**QUICK, initial_inputs="human"))
    with pytest.raises(ParamError, match="key_pose_joints names 'knee'.*motion joints: tilt, head_joint"):
        ch4.Ch4Problem(cycle, ch4.Ch4Params(**QUICK, key_pose_joints=("knee",)))
    with pytest.raises(ParamError, match="reduced_dimension = 5.*has 4 dimensions"):
        ch4.Ch4Problem(cycle, ch4.Ch4Params(**QUICK, reduced_dimension=5))
    walking = replace(cycle, problem=replace(cycle.problem, travel="forward"))
    with pytest.raises(ParamError, match="cannot convert a schedule that travels"):
        ch4.Ch4Problem(walking, ch4.Ch4Params(**QUICK))
    with pytest.raises(ParamError, match="step_rule"):
        ch4.Ch4Params(step_rule="newton")
    with pytest.raises(ParamError, match="representative_points"):
        ch4.Ch4Params(representative_points=3)
