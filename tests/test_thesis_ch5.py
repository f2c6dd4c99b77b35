"""Thesis chapter 5 ("thesis-ch5"): the periodic filter matrices and the gradient method.

The filters are checked on sampled sinusoids against their closed-form zero-phase gains; the
method on a small synthetic human (n = 30) that rocks sinusoidally, θ1 = 0.077 sin(2πt/T),
θ2 = −0.09 sin(2πt/T), T = 1.27 s (switches at t = 0 and T/2).
"""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import ParamError
from pipeline.optimise import thesis_ch5 as ch5
from pipeline.optimise.periodic_filters import (periodic_filters, periodic_interpolation,
                                                pseudo_derivative_response,
                                                zero_phase_derivative_gain,
                                                zero_phase_second_derivative_gain)

from synthetic_motion import OMEGA, PERIOD, orbit_problem, synthetic_human


# --- the filter matrices (5.3–5.15) ---------------------------------------------------------


@pytest.mark.parametrize("harmonic", [1, 5, 13, 31])
def test_zero_phase_filters_differentiate_a_sinusoid_with_the_known_gain_and_no_phase_error(harmonic):
    n, f, phase = 64, 20.0, 0.3
    fl = periodic_filters(n, PERIOD, f)
    t = np.arange(n) * PERIOD / n
    w = harmonic * OMEGA
    x = np.sin(w * t + phase)
    d1, d2 = fl.d1 @ x, fl.d2 @ x
    g1, g2 = zero_phase_derivative_gain(w, f), zero_phase_second_derivative_gain(w, f)
    # the gains are the derivative's times f²/(f² + ω²): well below 1 for the higher harmonics here
    assert g1 / w == pytest.approx(f ** 2 / (f ** 2 + w ** 2), rel=1e-15)
    np.testing.assert_allclose(d1, g1 * np.cos(w * t + phase), rtol=0, atol=1e-10 * g1)
    np.testing.assert_allclose(d2, -g2 * np.sin(w * t + phase), rtol=0, atol=1e-10 * g2)
    # zero phase: no in-phase (sin) part in D1 x, no quadrature (cos) part in D2 x
    assert abs(d1 @ np.sin(w * t + phase)) / (n * g1) < 1e-12
    assert abs(d2 @ np.cos(w * t + phase)) / (n * g2) < 1e-12
    # the causal pseudo-derivative alone lags: its phase is exactly arg G_sf(jω) = 90° − atan(ω/f)
    y = fl.f_sf @ x
    response = pseudo_derivative_response(w, f)
    expected = abs(response) * np.sin(w * t + phase + np.angle(response))
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-10 * abs(response))
    assert np.angle(response) == pytest.approx(np.pi / 2 - np.arctan(w / f), abs=1e-15)


def test_d1_of_a_constant_is_zero_and_every_matrix_is_circulant():
    fl = periodic_filters(40, PERIOD, 50.0)
    assert float(np.max(np.abs(fl.d1 @ np.ones(40)))) < 1e-12
    assert float(np.max(np.abs(fl.d2 @ np.ones(40)))) < 1e-9
    assert float(np.max(np.abs(fl.f_f @ np.ones(40) - 1.0))) < 1e-13   # unit DC gain of G_f
    for m in (fl.f_sf, fl.f_f):                                       # built from g: exactly
        for k in range(1, 40):
            np.testing.assert_array_equal(m[k], np.roll(m[k - 1], 1))
    for m in (fl.d1, fl.d2):                                          # products: to round-off
        for k in range(1, 40):
            np.testing.assert_allclose(m[k], np.roll(m[k - 1], 1), rtol=0, atol=1e-13 * np.max(np.abs(m)))
    # reversing time turns a circulant into its transpose: D1 = F_fᵀ F_sf, D2 = −F_sfᵀ F_sf
    r = fl.reverse
    np.testing.assert_allclose(r @ fl.f_f @ r, fl.f_f.T, atol=1e-15)
    np.testing.assert_allclose(fl.d1, fl.f_f.T @ fl.f_sf, atol=1e-12)
    np.testing.assert_allclose(fl.d2, -fl.f_sf.T @ fl.f_sf, atol=1e-9)
    # the thesis' row form (Θ D1 with Θ = [θ_1 … θ_n]) holds the transposes
    thesis = fl.thesis_form()
    np.testing.assert_allclose(thesis["D1"], fl.d1.T, atol=1e-12)
    np.testing.assert_allclose(thesis["D2"], fl.d2.T, atol=1e-9)
    np.testing.assert_array_equal(thesis["F_sf"][0], fl.f_sf[:, 0])   # (5.6): first row is g


def test_periodic_interpolation_reproduces_the_samples_and_a_harmonic_between_them():
    n = 30
    t = np.arange(n) * PERIOD / n
    np.testing.assert_allclose(periodic_interpolation(n, PERIOD, t), np.eye(n), atol=1e-13)
    t_mid = np.array([0.0123, 0.5, 1.2, 1.27 + 0.3])          # includes a time past the period
    x = np.cos(3 * OMEGA * t) + 0.2 * np.sin(7 * OMEGA * t)
    exact = np.cos(3 * OMEGA * t_mid) + 0.2 * np.sin(7 * OMEGA * t_mid)
    np.testing.assert_allclose(periodic_interpolation(n, PERIOD, t_mid) @ x, exact, atol=1e-13)


# --- the method (5.21–5.34) ----------------------------------------------------------------


@pytest.fixture(scope="module")
def problem():
    return orbit_problem()


def test_analytic_gradient_equals_central_differences_at_a_seeded_point(problem):
    params = ch5.Ch5Params(cutoff_rad_s=60.0, tracking_weight=50.0, weight_theta2=0.3)
    built = ch5.build_ch5(problem, synthetic_human(), params)
    rng = np.random.default_rng(3)
    theta = built.theta0 + 0.01 * rng.standard_normal(built.theta0.shape)
    tau = built.tau0 + 0.02 * rng.standard_normal(built.n)
    ev = ch5.evaluate(built, theta, tau)
    assert ev.cost > ev.j_m > 0.0
    # central differences along the coordinate axes of a few samples and along random directions
    h = 1e-6

    def cost(th, ta):
        return ch5.evaluate(built, th, ta).cost

    scale = max(np.max(np.abs(ev.grad_theta)), np.max(np.abs(ev.grad_tau)))
    for k in (0, 7, 15, 29):
        for i in range(2):
            d = np.zeros_like(theta)
            d[k, i] = h
            numeric = (cost(theta + d, tau) - cost(theta - d, tau)) / (2 * h)
            assert abs(ev.grad_theta[k, i] - numeric) <= 1e-6 * scale
        d = np.zeros_like(tau)
        d[k] = h
        numeric = (cost(theta, tau + d) - cost(theta, tau - d)) / (2 * h)
        assert abs(ev.grad_tau[k] - numeric) <= 1e-6 * scale
    for _ in range(4):
        u, v = rng.standard_normal(theta.shape), rng.standard_normal(tau.shape)
        numeric = (cost(theta + h * u, tau + h * v) - cost(theta - h * u, tau - h * v)) / (2 * h)
        analytic = float(np.sum(ev.grad_theta * u) + ev.grad_tau @ v)
        assert analytic == pytest.approx(numeric, rel=1e-7)


def test_initial_point_is_the_human_angles_with_inverse_dynamics_inside_the_limit(problem):
    built = ch5.build_ch5(problem, synthetic_human(), ch5.Ch5Params())
    human = synthetic_human()
    np.testing.assert_array_equal(built.theta0, human.theta_rad)
    np.testing.assert_array_equal(built.sides, human.stance)          # condition (a)
    assert float(np.max(np.abs(built.tau0))) <= 1.5


def test_short_run_lowers_the_cost_monotonically_with_the_torque_held_inside_its_limit():
    tight = orbit_problem(torque_limit_nm=0.005)
    params = ch5.Ch5Params(iterations=10, cutoff_rad_s=60.0)
    built = ch5.build_ch5(tight, synthetic_human(), params)
    free = ch5.build_ch5(orbit_problem(), synthetic_human(), params)
    assert float(np.max(np.abs(free.tau0))) > 0.005                   # the limit bites at the start
    rows = []
    theta, tau, history, converged = ch5.optimise(built, params, rows.append)
    cost = np.array([r.cost for r in rows])
    assert len(rows) == 11 and not converged
    assert np.all(np.diff(cost) < 0.0)
    assert cost[-1] < 1e-5 * cost[0]                                  # measured: 7e-7
    assert max(r.max_abs_torque_nm for r in rows) <= 0.005
    assert float(np.max(np.abs(tau))) <= 0.005
    assert float(np.mean(np.abs(tau) >= 0.005 - 1e-12)) > 0.5          # saturated most of the cycle (0.8)


def test_floor_force_correction_raises_the_violating_normal_forces(problem):
    built = ch5.build_ch5(problem, synthetic_human(), ch5.Ch5Params(cutoff_rad_s=60.0))
    ev = ch5.evaluate(built, built.theta0, built.tau0)
    lam_n = ev.lam[:, 1]
    f_min = float(np.min(lam_n)) + 0.2                                # a few samples violate it
    demanding = ch5.build_ch5(orbit_problem(min_normal_force_n=f_min), synthetic_human(),
                              ch5.Ch5Params(cutoff_rad_s=60.0))
    p_theta, step_tau = ch5.step_sizes(demanding, ev, 0.9)
    d_theta, d_tau, count = ch5.floor_force_correction(demanding, ev, p_theta, step_tau, 1.0)
    violating = lam_n < f_min
    assert count == int(np.count_nonzero(violating)) >= 1
    after = ch5.evaluate(demanding, built.theta0 + d_theta, built.tau0 + d_tau).lam[:, 1]
    rise = after[violating] - lam_n[violating]
    deficit = f_min - lam_n[violating]
    assert np.all(rise > 0.5 * deficit)
    assert float(np.min(after[violating])) > f_min - 0.05


def test_solve_ch5_returns_a_thesis_ch5_trajectory_with_finite_checks(problem):
    params = ch5.Ch5Params(cutoff_rad_s=60.0, iterations=200)
    calls = []
    result = ch5.solve_ch5(problem, synthetic_human(), params, calls.append)
    assert result.method == "thesis-ch5"
    assert result.converged and 0 < result.iterations < 200
    assert len(calls) == result.iterations + 1
    for key in ("cost", "j_m", "constraint_violation", "time_s", "min_normal_force_n"):
        assert result.history[key].shape == (result.iterations + 1,)
    assert result.history["constraint_violation"][-1] <= params.acceleration_tolerance_rad_s2
    assert result.theta_rad.shape == (problem.grid.knots, 2)
    for name, value in result.checks.items():
        assert np.all(np.isfinite(value)), name
    assert result.checks["max_abs_torque_nm"] <= 1.5
    assert result.checks["min_normal_force_n"] > 1.0


def test_params_reject_an_unknown_metric_and_a_non_positive_cut_off():
    with pytest.raises(ParamError, match="step_metric"):
        ch5.Ch5Params(step_metric="newton")
    with pytest.raises(ParamError, match="cutoff_rad_s"):
        ch5.Ch5Params(cutoff_rad_s=0.0)
