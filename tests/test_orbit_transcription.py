"""The orbit transcription and its SQP solve on a small synthetic human cycle (N = 30).

The human rocks sinusoidally, θ1 = 0.077 sin(2πt/T), θ2 = −0.09 sin(2πt/T), T = 1.27 s (about the
±4.4° and 1.27 s cycle of the recorded clips), so its switches are at t = 0 (left → right, θ1 rises
through 0) and T/2.
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.optimise import orbit
from pipeline.optimise.orbit_transcription import NVAR, OrbitLimits, OrbitWeights
from pipeline.optimise.sqp import SqpSettings
from pipeline.robots.model import load_robot

from synthetic_motion import AMPLITUDE, PERIOD, SAMPLES, synthetic_human


@pytest.fixture(scope="module")
def problem():
    robot = load_robot("tapdance_small")
    limits = OrbitLimits(torque_limit_nm=1.5, min_normal_force_n=1.0, friction_mu=0.8,
                         head_limits_rad=robot.head_limits_rad)
    return orbit.build(robot, synthetic_human(), limits, OrbitWeights())


@pytest.fixture(scope="module")
def solved(problem):
    iterations = []
    result = orbit.solve_orbit(problem, SqpSettings(), iterations.append)
    return result, iterations


def test_synthetic_human_fourier_series_reproduces_its_samples():
    human = synthetic_human()
    for d, field in enumerate((human.theta_rad, human.theta_dot_rad_s, human.theta_ddot_rad_s2)):
        np.testing.assert_allclose(human.evaluate(human.t_s, d), field, atol=1e-13)
    np.testing.assert_allclose(human.frame_toe_height_m.min(axis=1), 0.0, atol=1e-15)  # stance toe down


def test_grid_puts_the_switches_at_the_human_instants_and_shares_intervals_equally(problem):
    g = problem.grid
    assert g.knots == SAMPLES + 2
    np.testing.assert_array_equal(g.intervals, [15, 15])
    np.testing.assert_allclose(g.dt, PERIOD / SAMPLES, rtol=1e-15)
    np.testing.assert_allclose(g.switch_times_s, [0.0, PERIOD / 2], atol=1e-15)
    np.testing.assert_array_equal(problem.human_theta[g.start, 0], 0.0)
    np.testing.assert_array_equal(problem.human_theta[g.end, 0], 0.0)
    np.testing.assert_allclose(problem.human_amplitude, np.abs(AMPLITUDE), rtol=2e-2)


def test_constraint_jacobian_equals_central_differences_at_a_seeded_point(problem):
    program, layout = orbit.nlp(problem)
    rng = np.random.default_rng(7)
    x = program.x0 + 0.05 * program.variable_scale * rng.standard_normal(program.n)
    c, jac = program.constraints(x)
    jac = jac.toarray()
    assert jac.shape == (c.size, program.n) == (4 * layout.knots + 4, NVAR * layout.knots)
    h = 1e-6 * program.variable_scale
    numeric = np.empty_like(jac)
    for j in range(program.n):
        dx = np.zeros(program.n)
        dx[j] = h[j]
        numeric[:, j] = (program.constraints(x + dx)[0] - program.constraints(x - dx)[0]) / (2 * h[j])
    err = np.abs(jac - numeric)
    scale = np.maximum(1.0, np.abs(numeric))
    assert float(np.max(err / scale)) <= 1e-5
    # the declared sparsity pattern holds every nonzero derivative
    assert float(np.max(np.abs(numeric[jac == 0.0]))) <= 1e-6


def test_linear_constraints_integrate_constant_jerk_exactly(problem):
    """θ̈ piecewise linear ⇒ θ cubic: a cubic sampled on the grid satisfies the integration rows."""
    program, layout = orbit.nlp(problem)
    g = problem.grid
    y = np.zeros((g.knots, NVAR))
    coeff = np.array([[0.01, -0.2, 0.5, 1.3], [-0.03, 0.1, -0.7, 0.4]])   # θ = a + b t + c t² + d t³
    for p in range(2):
        for k in range(int(g.start[p]), int(g.end[p]) + 1):
            t = g.t_s[k]
            for i in range(2):
                a, b, c2, d = coeff[i]
                y[k, i] = a + b * t + c2 * t * t + d * t ** 3
                y[k, 2 + i] = b + 2 * c2 * t + 3 * d * t * t
                y[k, 4 + i] = 2 * c2 + 6 * d * t
    rows = [i for i, name in enumerate(program.eq_labels) if name.startswith("integrate")]
    assert len(rows) == 4 * SAMPLES
    residual = (program.A @ y.reshape(-1) - program.b)[rows]
    assert float(np.max(np.abs(residual))) <= 1e-13


def test_sqp_converges_in_a_few_iterations(solved):
    result, iterations = solved
    assert result.converged
    assert result.iterations == len(iterations) - 1 == len(result.history["cost"]) - 1
    assert 1 <= result.iterations <= SqpSettings().max_iterations
    assert result.history["constraint_violation"][-1] <= SqpSettings().constraint_tolerance


def test_solved_orbit_passes_the_independent_checks(problem, solved):
    result, _ = solved
    c = result.checks
    assert c["eom_residual_max"] <= 1e-6
    assert c["periodicity_error"] <= 1e-6
    assert c["min_normal_force_n"] >= problem.limits.min_normal_force_n
    assert c["max_abs_torque_nm"] <= problem.limits.torque_limit_nm
    assert c["max_friction_ratio"] <= problem.limits.friction_mu
    assert c["switch_time_error_s"] == 0.0
    assert c["stance_foot_drift_m"] <= 1e-12
    assert c["joint_limit_violation_rad"] == 0.0
    assert c["min_impact_normal_impulse_ns"] > 0.0
    # touchdown knots sit on the floor (θ1 = 0): the swing foot's height there is round-off
    assert c["swing_clearance_min_m"] >= -1e-9
    np.testing.assert_allclose(result.eom_residual, 0.0, atol=1e-6)


def test_solved_orbit_rocks_in_step_with_the_human(solved):
    """Same stance as the human at every knot, and θ1 within 40 % RMS of its amplitude.

    The robot cannot follow the human's sway exactly: with feet 0.05 m apart gravity about the
    stance foot makes it rock faster, so at the human's timing it sways wider (measured here:
    θ1 RMS 0.026 rad = 34 % of the 0.077 rad amplitude; see pipeline/robots/tapdance_urdf.py).
    """
    result, _ = solved
    rms = np.array(result.checks["tracking_rms_rad"])
    assert rms[0] <= 0.4 * AMPLITUDE[0] and rms[1] <= np.abs(AMPLITUDE[1])
    inside = np.ones(result.t_s.shape[0], dtype=bool)
    inside[result.phase_start] = inside[result.phase_end] = False
    assert np.all(np.sign(result.theta_rad[inside, 0]) == result.phase[inside])


def test_human_baseline_violates_the_equations_of_motion(problem):
    base = orbit.human_baseline(problem)
    assert base.checks["eom_residual_max"] > 1e-2
    assert not base.converged and base.iterations == 0
