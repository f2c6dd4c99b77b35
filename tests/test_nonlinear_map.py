"""Claims about the nonlinear structure-matching map ξ = T(x) of thesis ch. 3.3 (eqs. 3.30–3.33):
the split of the stance flow into F + G u, the polynomial map and its fit, and the
Gauss–Newton/Levenberg–Marquardt solve of ∂T/∂x F = f(T), ∂T/∂x G = g(T) from Small to Large, and
its optional hybrid rows: the guard T1(x⁻) = 0 and the impact T(Δ_S(x⁻)) = Δ_L(T(x⁻)); and the
per-stance maps T_R, T_L(x) = −T_R(−x) that the bodies' left–right symmetry allows.

The reference orbit is synthetic (an ellipse with the tap-dance orbit's amplitudes: θ1 ±0.1 rad,
θ2 ±0.3 rad, rates ±1 and ±3 rad/s, side = sign θ1) so that no pipeline run is needed."""
from __future__ import annotations

from math import comb

import numpy as np
import pytest

from pipeline.errors import MappingError
from pipeline.polynomials import monomial_exponents
from pipeline.mapping.impact_matching import guard_points, impact_state, pre_impact_states
from pipeline.mapping.nonlinear_map import (StructureMapSettings, build_structure_problem,
                                            representative_points, solve_structure_map)
from pipeline.mapping.polynomial_map import PolynomialMap, fit_polynomial_map
from pipeline.mapping.stance_maps import StanceMaps, fold_to_right, stance_of
from pipeline.mapping.vector_fields import stance_vector_field_jacobians, stance_vector_fields
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.sim import flow



def central_differences(f, C: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """∂f/∂C by central differences, one column per entry of C (row-major), for f: C → (m,)."""
    cols = []
    for k in range(C.size):
        e = np.zeros(C.size)
        e[k] = h
        cols.append((f(C + e.reshape(C.shape)) - f(C - e.reshape(C.shape))) / (2 * h))
    return np.stack(cols, axis=1)

@pytest.fixture(scope="module")
def small():
    return load_robot("tapdance_small")


@pytest.fixture(scope="module")
def large():
    return load_robot("tapdance_large")


@pytest.fixture(scope="module")
def orbit():
    """(x_ref (24, 4), side (24,)): an ellipse through both stances, never on the guard."""
    phase = 2.0 * np.pi * (np.arange(24) + 0.5) / 24
    x_ref = np.column_stack([0.1 * np.sin(phase), 0.3 * np.sin(phase + 0.4),
                             1.0 * np.cos(phase), 3.0 * np.cos(phase + 0.4)])
    return x_ref, np.where(x_ref[:, 0] > 0.0, RIGHT, LEFT)


def _settings(**kw) -> StructureMapSettings:
    base = dict(degree=3, points=20, held_out_points=20, inverse_points=200, impact_points=10)
    base.update(kw)
    return StructureMapSettings(**base)


# --- the stance flow split as F + G u -------------------------------------------------------

@pytest.mark.parametrize("side", [RIGHT, LEFT])
def test_the_stance_flow_is_exactly_affine_in_the_torque(large, side):
    data = large.new_data()
    x = np.array([0.05 * side, 0.2, -0.5, 1.5])
    F, G = stance_vector_fields(large, data, side, x)
    assert G[:2].tolist() == [0.0, 0.0]                     # torque changes accelerations only
    assert np.abs(G[2:]).min() > 10.0                       # [rad/s² per N·m]
    for u in (-1.5, 0.3, 1.2):
        assert np.abs(flow.flow(large, data, side, x, u).f - (F + G * u)).max() <= 1e-12
    assert np.abs(G - flow.flow(large, data, side, x, 0.0, derivatives=True).fu).max() <= 1e-11


@pytest.mark.parametrize("side", [RIGHT, LEFT])
def test_the_jacobians_of_F_and_G_match_central_differences(small, side):
    data = small.new_data()
    x = np.array([0.04 * side, -0.15, 0.7, -2.0])
    F, G, dF, dG = stance_vector_field_jacobians(small, data, side, x)
    h = 1e-6
    num_F, num_G = np.zeros((4, 4)), np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        Fp, Gp = stance_vector_fields(small, data, side, x + e)
        Fm, Gm = stance_vector_fields(small, data, side, x - e)
        num_F[:, j], num_G[:, j] = (Fp - Fm) / (2 * h), (Gp - Gm) / (2 * h)
    assert np.abs(dF - num_F).max() <= 1e-6 * np.abs(dF).max()
    assert np.abs(dG - num_G).max() <= 1e-6 * np.abs(dG).max()
    # the pinned body's inertia depends on the head angle θ2 only, so G does too
    assert np.abs(dG[:, [0, 2, 3]]).max() <= 1e-12 * np.abs(dG).max()


# --- the polynomial map -----------------------------------------------------------------------

@pytest.mark.parametrize("degree", [1, 2, 3, 4])
def test_the_identity_polynomial_map_is_the_identity_and_its_jacobian_is_I(degree):
    mean = np.array([0.01, -0.02, 0.1, 0.3])
    scale = np.array([0.1, 0.3, 1.0, 3.0])
    ident = PolynomialMap.identity(degree, mean, scale)
    assert ident.coefficients.shape == (comb(4 + degree, degree), 4)
    x = np.random.default_rng(degree).normal(0.0, 1.0, (50, 4)) * scale * 2.0
    assert np.abs(ident(x) - x).max() <= 1e-14
    assert np.abs(ident.jacobian(x) - np.eye(4)).max() <= 1e-14


def test_the_polynomial_maps_jacobian_matches_central_differences():
    rng = np.random.default_rng(3)
    exps = monomial_exponents(4, 3)
    T = PolynomialMap(degree=3, exponents=exps, x_mean=np.array([0.0, 0.1, -0.2, 0.5]),
                      x_scale=np.array([0.1, 0.3, 1.0, 3.0]), coefficients=rng.normal(0, 1, (35, 4)))
    x = np.array([0.03, 0.2, -0.4, 1.1])
    h = 1e-6
    num = np.column_stack([(T(x + h * e) - T(x - h * e)) / (2 * h) for e in np.eye(4)])
    assert np.abs(T.jacobian(x) - num).max() <= 1e-7 * np.abs(num).max()
    assert T.jacobian(np.stack([x, x])).shape == (2, 4, 4)


def test_fitting_samples_of_a_polynomial_map_recovers_it():
    rng = np.random.default_rng(4)
    exps = monomial_exponents(4, 2)
    X = rng.uniform(-1.0, 1.0, (300, 4)) * np.array([0.1, 0.3, 1.0, 3.0])
    truth = PolynomialMap(degree=2, exponents=exps, x_mean=X.mean(axis=0),
                          x_scale=0.5 * (X.max(axis=0) - X.min(axis=0)),
                          coefficients=rng.normal(0, 1, (15, 4)))
    fitted = fit_polynomial_map(X, truth(X), degree=2, ridge=0.0)
    assert np.abs(fitted(X) - truth(X)).max() <= 1e-10


# --- the representative points and the settings ---------------------------------------------

def test_representative_points_lie_near_the_orbit_inside_their_stance(orbit):
    x_ref, side = orbit
    X, sides = representative_points(x_ref, side, count=50, spread=0.05, seed=0)
    assert X.shape == (50, 4) and sides.shape == (50,)
    assert np.all(sides * X[:, 0] >= 0.05 * 0.1 - 1e-12)        # ≥ spread·amplitude(θ1) inside
    amp = 0.5 * (x_ref.max(axis=0) - x_ref.min(axis=0))
    # nearest chord point of the ellipse within a few spreads (normal draws, transverse)
    dense = np.concatenate([x_ref + s * (np.roll(x_ref, -1, axis=0) - x_ref)
                            for s in np.linspace(0, 1, 20)])
    dist = np.sqrt((((X[:, None] - dense[None]) / amp) ** 2).sum(-1)).min(axis=1)
    assert dist.max() <= 4 * 0.05 and dist.mean() <= 2 * 0.05
    again, _ = representative_points(x_ref, side, count=50, spread=0.05, seed=0)
    other, _ = representative_points(x_ref, side, count=50, spread=0.05, seed=1)
    assert np.array_equal(X, again) and not np.allclose(X, other)


@pytest.mark.parametrize("field_name,value", [("degree", 0), ("points", 0), ("spread", -0.1),
                                              ("spread", 1.5), ("tolerance", 0.0),
                                              ("initial_damping", -1.0), ("inverse_points", 20),
                                              ("max_iterations", 2.5), ("impact_weight", -1.0),
                                              ("impact_points", 0), ("match_impacts", 1),
                                              ("per_stance", 1)])
def test_bad_settings_raise_a_value_error_naming_the_field(field_name, value):
    with pytest.raises(ValueError, match=field_name):
        StructureMapSettings(**{field_name: value})


def test_bad_references_raise_a_mapping_error_that_says_what_is_wrong(small, large, orbit):
    x_ref, side = orbit
    with pytest.raises(MappingError, match=r"shape \(24, 3\)"):
        solve_structure_map(small, large, x_ref[:, :3], side, _settings())
    bad = side.copy()
    bad[5] = 0
    with pytest.raises(MappingError, match=r"side\[5\] = 0") as err:
        solve_structure_map(small, large, x_ref, bad, _settings())
    assert err.value.details["bad_indices"] == [5]


def test_a_map_that_sends_points_across_the_guard_is_refused(small, large, orbit):
    x_ref, side = orbit
    problem = build_structure_problem(small, large, x_ref, side, _settings(points=6))
    flipped = problem.template.coefficients.copy()
    flipped[:, 0] *= -1.0                                     # θ1 ↦ −θ1: every point changes stance
    with pytest.raises(MappingError, match="out of their stance") as err:
        problem.residuals(flipped, problem.points)
    assert len(err.value.details["indices"]) == 6


# --- the solve ----------------------------------------------------------------------------------

def test_mapping_a_robot_onto_itself_the_identity_solves_the_equations(small, orbit):
    x_ref, side = orbit
    m = solve_structure_map(small, small, x_ref, side, _settings(match_impacts=True))
    assert m.solved and m.iterations == 0 and m.history.shape == (1,)
    assert m.history[0] <= 1e-12
    assert max(m.residual_drift_max, m.residual_input_max, m.held_out_drift_max,
               m.held_out_input_max, m.identity_drift_rms, m.identity_input_rms) <= 1e-12
    # ... and it maps the guard onto itself and commutes with the (same) impact map
    assert max(m.impact_residual_max, m.guard_residual_max, m.held_out_impact_residual_max,
               m.held_out_guard_residual_max, m.identity_impact_residual_rms) <= 1e-12
    assert np.abs(m.impact_residual_max_per_coordinate).max() <= 1e-12
    assert np.abs(m.forward.coefficients - m.forward.identity(3, m.forward.x_mean,
                                                              m.forward.x_scale).coefficients).max() == 0.0
    assert m.round_trip_max <= 1e-6                           # the ridge's shrinkage only


def test_the_analytic_jacobian_of_the_residual_matches_finite_differences(small, large, orbit):
    x_ref, side = orbit
    problem = build_structure_problem(small, large, x_ref, side, _settings(degree=2, points=6))
    C0 = problem.template.coefficients
    rng = np.random.default_rng(5)
    C = C0 + 0.01 * rng.normal(0.0, 1.0, C0.shape) * problem.template.x_scale
    res = problem.residuals(C, problem.points, jacobian=True)
    assert res.jacobian.shape == (6 * 8, 15 * 4)
    num = central_differences(lambda c: problem.residuals(c, problem.points).vector, C)
    assert np.abs(res.jacobian - num).max() <= 1e-5 * np.abs(num).max()


def test_small_to_large_with_few_points_the_equations_are_solved_to_tolerance(small, large, orbit):
    x_ref, side = orbit
    m = solve_structure_map(small, large, x_ref, side, _settings(points=5))   # 40 equations, 140 unknowns
    assert m.solved and m.stop_reason.startswith("tolerance")
    assert m.history[-1] <= 1e-8 and m.residual_drift_max <= 1e-8 and m.residual_input_max <= 1e-8
    # Small and Large differ: the identity leaves 0.084 (drift) and 0.79 (input) of the amplitude
    assert 0.04 <= m.identity_drift_rms <= 0.15 and 0.5 <= m.identity_input_rms <= 1.2
    assert m.history[0] / m.history[-1] >= 1e7                # measured 1.0e10
    assert m.iterations <= 10                                 # measured 3
    # ... but so few points do not pin T down between them: held-out residuals stay at 5–9 %
    assert m.held_out_drift_rms >= 0.01 and m.held_out_input_rms >= 0.01


def test_small_to_large_with_very_many_points_at_degree_1_is_not_solved_and_says_so(small, large, orbit):
    x_ref, side = orbit
    m = solve_structure_map(small, large, x_ref, side, _settings(degree=1, points=80))  # 640 eq., 20 unknowns
    assert not m.solved and m.stop_reason.startswith("stationary")
    # the least-squares point still removes 98 % of the mismatch (0.56 → 0.0095, 59×, measured)
    assert m.history[0] / m.history[-1] >= 30.0
    assert 1e-3 <= m.history[-1] <= 0.02
    assert np.all(np.diff(m.history) <= 0.0)
    assert 1e-3 <= m.held_out_drift_rms <= 0.02 and 1e-3 <= m.held_out_input_rms <= 0.02


def test_at_degree_3_with_40_points_the_map_generalises_and_its_inverse_round_trips(small, large, orbit):
    x_ref, side = orbit
    m = solve_structure_map(small, large, x_ref, side, _settings(points=40))  # 320 eq., 140 unknowns
    assert not m.solved                                       # overdetermined: no exact solution
    assert m.history[0] / m.history[-1] >= 200.0              # measured 0.564 → 0.00143 (394×)
    assert m.held_out_drift_rms <= 0.005 and m.held_out_input_rms <= 0.005   # 0.0027, 0.0019
    assert m.round_trip_max <= 2e-3                           # measured 4.8e-4 of the amplitude
    assert m.round_trip_max_per_coordinate.shape == (4,)
    assert m.points.shape == (40, 4) and m.held_out.shape == (20, 4)


# --- the hybrid part: guard and impact ------------------------------------------------------

def test_the_pre_impact_states_of_the_orbit_are_its_guard_crossings(orbit):
    x_ref, side = orbit
    X, old = pre_impact_states(x_ref, side)
    assert old.tolist() == [RIGHT, LEFT] and np.all(X[:, 0] == 0.0)
    # the ellipse crosses θ1 = 0 at phase π (right → left) and 2π: (0, ∓0.117, ∓1, ∓2.763)
    exact = np.array([[0.0, 0.3 * np.sin(np.pi + 0.4), -1.0, 3.0 * np.cos(np.pi + 0.4)]])
    exact = np.vstack([exact, -exact])
    amp = np.array([0.1, 0.3, 1.0, 3.0])
    assert np.abs((X - exact) / amp).max() <= 0.03           # the last chord, extended: 0.026 measured


def test_guard_points_lie_on_the_guard_and_start_with_the_pre_impact_states(orbit):
    x_ref, side = orbit
    X0, old = pre_impact_states(x_ref, side)
    amp = np.array([0.1, 0.3, 1.0, 3.0])
    X, sides = guard_points(X0, old, amp, count=12, spread=0.05, seed=0)
    assert np.all(X[:, 0] == 0.0) and sides.tolist() == [RIGHT, LEFT] * 6
    assert np.array_equal(X[:2], X0)
    d = (X[2:] - X0[np.arange(2, 12) % 2]) / amp
    assert 0.01 <= np.sqrt(np.mean(d[:, 1:] ** 2)) <= 0.1    # displaced ~ spread, within the guard
    held, _ = guard_points(X0, old, amp, count=2, spread=0.05, seed=1, include_states=False)
    assert np.abs(held - X0).max() > 0.0


@pytest.mark.parametrize("old", [RIGHT, LEFT])
def test_the_impact_jacobian_matches_central_differences(large, old):
    data = large.new_data()
    x = np.array([0.002 * old, -0.03 * old, -0.93 * old, -0.04 * old])    # near the guard, off it
    xp, D = impact_state(large, data, old, x, derivatives=True)
    assert np.array_equal(xp[:2], x[:2])                      # angles do not jump
    h = 1e-6
    num = np.column_stack([(impact_state(large, data, old, x + h * e)[0]
                            - impact_state(large, data, old, x - h * e)[0]) / (2 * h) for e in np.eye(4)])
    assert np.abs(D - num).max() <= 1e-7 * np.abs(D).max()


def test_the_analytic_jacobian_of_the_guard_and_impact_rows_matches_finite_differences(small, large, orbit):
    x_ref, side = orbit
    problem = build_structure_problem(small, large, x_ref, side,
                                      _settings(degree=2, points=6, impact_points=6, match_impacts=True,
                                                impact_weight=3.0))
    C0 = problem.template.coefficients
    rng = np.random.default_rng(6)
    C = C0 + 0.01 * rng.normal(0.0, 1.0, C0.shape) * problem.template.x_scale
    hyb = problem.hybrid_residuals(C, problem.guard, jacobian=True)
    assert hyb.jacobian.shape == (6 * 5, 15 * 4)
    num = central_differences(lambda c: problem.hybrid_residuals(c, problem.guard).vector, C)
    assert np.abs(hyb.jacobian - num).max() <= 1e-6 * np.abs(num).max()
    # the solve's stack: the 8·6 flow rows, then the 5·6 hybrid rows times impact_weight
    stacked = problem.stacked(C, jacobian=True)
    assert stacked.jacobian.shape == (6 * 8 + 6 * 5, 15 * 4)
    assert np.array_equal(stacked.jacobian[48:], 3.0 * hyb.jacobian)
    assert np.array_equal(stacked.vector[48:], 3.0 * hyb.vector)


def test_small_to_large_matching_the_impacts_cuts_the_impact_and_guard_residuals(small, large, orbit):
    x_ref, side = orbit
    off = solve_structure_map(small, large, x_ref, side, _settings(points=40))
    on = solve_structure_map(small, large, x_ref, side,
                             _settings(points=40, match_impacts=True, impact_weight=10.0))
    # eqs. 3.30–3.31 alone make the impacts disagree more than the identity does (0.0087 → 0.016)
    # and send the guard to 7.8 % of amplitude(θ1) — they say nothing about the switch
    assert off.identity_impact_residual_rms == on.identity_impact_residual_rms
    assert 0.006 <= off.identity_impact_residual_rms <= 0.012
    assert off.impact_residual_rms >= 1.5 * off.identity_impact_residual_rms
    assert off.guard_residual_max >= 0.05
    # matched (weight 10): impact 0.016 → 0.0008 (20×), guard 0.078 → 0.00067 (116×), held out too
    assert off.impact_residual_rms / on.impact_residual_rms >= 15.0
    assert off.held_out_impact_residual_rms / on.held_out_impact_residual_rms >= 15.0
    assert off.guard_residual_max / on.guard_residual_max >= 50.0
    assert off.held_out_guard_residual_max / on.held_out_guard_residual_max >= 15.0
    # ... at a price on the flow rows: drift 0.0016 → 0.0097 (6×) at the points
    assert 3.0 <= on.residual_drift_rms / off.residual_drift_rms <= 10.0
    assert on.guard_points.shape == (10, 4) and on.guard_sides.shape == (10,)


# --- one map per stance, by the bodies' left–right symmetry -------------------------------------

@pytest.mark.parametrize("name", ["tapdance_small", "tapdance_large"])
def test_the_left_stance_at_minus_x_is_the_right_stance_at_x_with_the_torque_mirrored(name):
    robot = load_robot(name)
    data = robot.new_data()
    rng = np.random.default_rng(7)
    scale = np.array([0.1, 0.3, 1.0, 3.0])
    worst_F = worst_G = worst_impact = worst_D = 0.0
    for _ in range(20):
        x = rng.normal(0.0, 1.0, 4) * scale
        x[0] = abs(x[0])
        F_R, G_R = stance_vector_fields(robot, data, RIGHT, x)
        F_L, G_L = stance_vector_fields(robot, data, LEFT, -x)
        worst_F = max(worst_F, np.abs(F_L + F_R).max())        # F_L(−x) = −F_R(x)
        worst_G = max(worst_G, np.abs(G_L - G_R).max())        # G_L(−x) = +G_R(x): u ↦ −u
        assert np.abs(G_L + G_R).max() >= 100.0                # so the torque does flip [rad/s² per N·m]
        x[0] = 0.0
        plus_R, D_R = impact_state(robot, data, RIGHT, x, derivatives=True)
        plus_L, D_L = impact_state(robot, data, LEFT, -x, derivatives=True)
        worst_impact = max(worst_impact, np.abs(plus_L + plus_R).max())   # Δ_L(−x⁻) = −Δ_R(x⁻)
        worst_D = max(worst_D, np.abs(D_L - D_R).max())
    # measured: 0 for F and Δ, ≤ 2e-12 for G (fields of order 10–300)
    assert worst_F <= 1e-10 and worst_G <= 1e-10 and worst_impact <= 1e-12 and worst_D <= 1e-10


def test_the_stance_of_a_state_is_the_sign_of_theta1_and_on_the_guard_where_it_heads():
    x = np.array([[0.02, 0.0, -1.0, 0.0], [-0.02, 0.0, 1.0, 0.0], [0.0, 0.1, 0.5, 0.0],
                  [0.0, 0.1, -0.5, 0.0], [0.0, 0.0, 0.0, 0.0]])
    assert stance_of(x).tolist() == [RIGHT, LEFT, RIGHT, LEFT, RIGHT]
    assert fold_to_right(x[:2], np.array([RIGHT, LEFT]))[1].tolist() == [0.02, 0.0, -1.0, 0.0]


def test_stance_maps_apply_t_r_in_right_stance_and_its_mirror_in_left():
    rng = np.random.default_rng(8)
    exps = monomial_exponents(4, 2)
    right = PolynomialMap(degree=2, exponents=exps, x_mean=np.array([0.05, 0.0, 0.0, 0.0]),
                          x_scale=np.array([0.1, 0.3, 1.0, 3.0]), coefficients=rng.normal(0, 1, (15, 4)))
    T = StanceMaps(right=right)
    x = np.array([[0.03, 0.2, -0.4, 1.1], [-0.03, -0.2, 0.4, -1.1]])
    y = T(x)
    assert np.abs(y[0] - right(x[0])).max() <= 1e-14 and np.abs(y[1] + right(-x[1])).max() <= 1e-14
    assert np.abs(T(x[1]) - T.left(x[1])).max() <= 1e-14 and T(x[0]).shape == (4,)
    assert np.array_equal(T.jacobian(x[1]), right.jacobian(-x[1]))


def test_per_stance_maps_of_a_robot_onto_itself_are_the_identity_with_zero_residuals(small, orbit):
    x_ref, side = orbit
    m = solve_structure_map(small, small, x_ref, side, _settings(match_impacts=True, per_stance=True))
    assert isinstance(m.forward, StanceMaps) and isinstance(m.inverse, StanceMaps)
    assert m.solved and m.iterations == 0 and m.history[0] <= 1e-12
    # the points were folded into the right stance: θ1 > 0 for all, sides all +1
    assert np.all(m.points[:, 0] > 0.0) and np.all(m.sides == RIGHT) and np.all(m.guard_sides == RIGHT)
    assert max(m.residual_drift_max, m.residual_input_max, m.held_out_drift_max,
               m.held_out_input_max, m.identity_drift_rms, m.identity_input_rms) <= 1e-12
    # T_L(Δ(x⁻)) = Δ(T_R(x⁻)): the mirrored new-stance map commutes with the impact
    assert max(m.impact_residual_max, m.guard_residual_max, m.held_out_impact_residual_max,
               m.held_out_guard_residual_max, m.identity_impact_residual_rms) <= 1e-12
    assert np.abs(m.forward(x_ref) - x_ref).max() <= 1e-14          # both stances
    assert np.abs(m.inverse(x_ref) - x_ref).max() <= 1e-6


def test_the_analytic_jacobian_of_the_per_stance_guard_and_impact_rows_matches_finite_differences(
        small, large, orbit):
    x_ref, side = orbit
    problem = build_structure_problem(small, large, x_ref, side,
                                      _settings(degree=2, points=6, impact_points=6, match_impacts=True,
                                                per_stance=True))
    assert problem.guard.new_map_sign == -1 and np.all(problem.guard.sides == RIGHT)
    C0 = problem.template.coefficients
    rng = np.random.default_rng(9)
    C = C0 + 0.01 * rng.normal(0.0, 1.0, C0.shape) * problem.template.x_scale
    hyb = problem.hybrid_residuals(C, problem.guard, jacobian=True)
    # the impact row is −T_R(−x⁺) − Δ_L(T_R(x⁻)), x⁺ = Δ_S(x⁻)
    T_R = problem.template.with_coefficients(C)
    data = large.new_data()
    x_minus, x_plus = problem.guard.x_minus[1], problem.guard.x_plus[1]
    landed = impact_state(large, data, RIGHT, T_R(x_minus))[0]
    assert np.allclose(hyb.impact[1] * problem.template.x_scale, -T_R(-x_plus) - landed, atol=1e-14)
    num = central_differences(lambda c: problem.hybrid_residuals(c, problem.guard).vector, C)
    assert np.abs(hyb.jacobian - num).max() <= 1e-6 * np.abs(num).max()


def test_small_to_large_per_stance_maps_match_the_impacts_and_their_inverse_round_trips(small, large, orbit):
    x_ref, side = orbit
    m = solve_structure_map(small, large, x_ref, side,
                            _settings(points=40, per_stance=True, match_impacts=True, impact_weight=10.0))
    single = solve_structure_map(small, large, x_ref, side,
                                 _settings(points=40, match_impacts=True, impact_weight=10.0))
    # per stance, the guard and impact rows fight the flow rows far less than a single map's do:
    # drift 0.0023 against 0.0097, impact 4.6e-5 against 8.0e-4 (measured)
    assert m.residual_drift_rms <= 0.35 * single.residual_drift_rms
    assert m.impact_residual_rms <= 0.1 * single.impact_residual_rms
    assert m.held_out_drift_rms <= 0.005 and m.impact_residual_max <= 5e-4 and m.guard_residual_max <= 1e-3
    # the inverse: T_R⁻¹ and its mirror, chosen by the stance of ξ (round trip 5.1e-4, measured)
    assert m.round_trip_max <= 2e-3
    X, S = representative_points(x_ref, side, count=40, spread=0.05, seed=11)
    assert set(S.tolist()) == {RIGHT, LEFT}
    xi = m.forward(X)
    assert np.array_equal(stance_of(xi), S)                   # T keeps each point in its stance
    amp = 0.5 * (x_ref.max(axis=0) - x_ref.min(axis=0))
    assert np.abs((m.inverse(xi) - X) / amp).max() <= 2e-3
    assert np.abs(m.forward(-X) + xi).max() <= 1e-14          # T(−x) = −T(x): T_L is T_R's mirror
