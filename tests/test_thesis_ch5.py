"""Thesis ch. 5 ("thesis-ch5") on the core: the periodic filter matrices, and the method on
position and torque series for the tap dancer on a small synthetic human cycle (n = 30 samples)
and for biped7 on the recorded walk.

The filters are checked on sampled sinusoids against their closed-form zero-phase gains. The
human rocks sinusoidally, θ1 = 0.077 sin(2πt/T), θ2 = −0.09 sin(2πt/T), T = 1.27 s (switches at
t = 0 and T/2); the robot's floating base is held by the mode's holds as penalties (J_c), its two
stances from the human's switches (``synthetic_motion.sampled_core_cycle``).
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

import recorded_walk
from synthetic_motion import OMEGA, PERIOD, check_series_result, sampled_core_cycle

TRACKING = np.array([1.0, 0.05])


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


# --- the method on the core (5.21–5.34) ---------------------------------------------------


@pytest.fixture(scope="module")
def cycle():
    return sampled_core_cycle()[0]


def central_differences(f, z, h):
    """(∂f/∂z_j) for every j by central differences of steps h (m,)."""
    cols = []
    for j in range(z.size):
        dz = np.zeros(z.size)
        dz[j] = h[j]
        cols.append((np.asarray(f(z + dz)) - np.asarray(f(z - dz))) / (2 * h[j]))
    return np.array(cols).T


def test_start_is_the_sampled_motion_and_its_series_close_on_themselves(cycle):
    p = ch5.Ch5Problem(cycle, ch5.Ch5Params(), TRACKING)
    Q, V, A, U = p.series(p.z0)
    assert p.m == cycle.n * (p.nq + p.nu)                     # no travel: no d
    assert np.max(np.abs(Q - cycle.q)) <= 1e-12
    assert np.max(np.abs(U)) <= float(np.max(p.torque_limit))
    # V = D1 Q against the start's periodic spline: they agree to 1 % of the peak (measured 0.35 %)
    assert np.max(np.abs(V - cycle.v)) <= 0.01 * np.max(np.abs(cycle.v))
    # periodic by construction: the knots' last state is the first
    q, v, a, u = ch5.knot_series(p, p.z0)
    g = cycle.problem.grid
    first, last = int(g.start[0]), int(g.end[-1])
    for series in (q, v, a, u):
        assert np.max(np.abs(series[last] - series[first])) <= 1e-12
    np.testing.assert_allclose(q[g.start], Q[np.searchsorted(cycle.t_s, g.t_s[g.start])], atol=0.02)


def test_analytic_gradient_and_force_rows_match_central_differences(cycle):
    p = ch5.Ch5Problem(cycle, ch5.Ch5Params(), TRACKING)
    rng = np.random.default_rng(11)
    z = p.z0 + 0.02 * rng.standard_normal(p.m) * np.abs(p.z0).clip(0.05)
    ev = p.evaluate(z)
    h = 1e-6 * np.maximum(1.0, np.abs(z))
    def cost_and_forces(x):
        e = p.evaluate(x, derivatives=False)
        return np.concatenate([[e.cost], e.forces])

    numeric = central_differences(cost_and_forces, z, h)
    grad, forces = numeric[0], numeric[1:]
    assert np.max(np.abs(ev.gradient - grad)) <= 1e-6 * np.max(np.abs(grad))
    analytic = p.row_gradients(ev.force_rows)
    assert np.max(np.abs(analytic - forces)) <= 1e-6 * np.max(np.abs(forces))
    # the residual's Jacobian operator and its adjoint agree: ⟨J dz, w⟩ = ⟨dz, Jᵀ w⟩
    dz, w = rng.standard_normal(p.m), rng.standard_normal(ev.residual.size)
    assert float(p.jvp(ev, dz) @ w) == pytest.approx(float(dz @ p.vjp(ev, w)), rel=1e-12)


def test_spectral_metric_is_the_gauss_newton_curvature_of_each_harmonic(cycle):
    """1/M on coordinate j, harmonic m is 2 |∂R/∂z · e|² for the unit harmonic e_k = e^{iω_m t_k}/√n
    of that coordinate (|J e|² = |J Re e|² + |J Im e|²); 1/M on a torque sample is 2 |∂R/∂u_k|²."""
    p = ch5.Ch5Problem(cycle, ch5.Ch5Params(), TRACKING)
    ev = p.evaluate(p.z0)
    metric = p.metric(ev)
    n = p.n
    for j, m in ((0, 0), (1, 1), (2, 3), (3, 1), (2, 14), (3, 29)):
        e = np.exp(2j * np.pi * m * np.arange(n) / n) / np.sqrt(n)
        parts = []
        for part in (e.real, e.imag):
            P = np.zeros((n, p.nq))
            P[:, j] = part
            parts.append(p.jvp(ev, p.pack(P, np.zeros((n, p.nu)))))
        kappa = 2.0 * sum(float(x @ x) for x in parts)
        if metric.position[m, j] > 0.0:
            assert 1.0 / metric.position[m, j] == pytest.approx(kappa, rel=1e-10)
        else:
            assert kappa <= 1e-9
    for k in (0, 11, 29):
        U = np.zeros((n, p.nu))
        U[k, 0] = 1.0
        ju = p.jvp(ev, p.pack(np.zeros((n, p.nq)), U))
        assert 1.0 / metric.torque[k, 0] == pytest.approx(2.0 * float(ju @ ju), rel=1e-12)


@pytest.fixture(scope="module")
def hundred_steps(cycle):
    p = ch5.Ch5Problem(cycle, ch5.Ch5Params(iterations=100), TRACKING)
    return ch5.descend(p)


def test_hundred_steps_lower_the_cost_and_the_dynamics_residual(hundred_steps):
    _, rows, _ = hundred_steps
    cost = np.array([r.cost for r in rows])
    assert len(rows) == 101
    assert np.all(np.diff(cost) <= 0.0)                    # no correction fired: every step descends
    assert all(r.corrections == 0 for r in rows)
    assert cost[-1] <= 0.01 * cost[0]                      # measured 0.0037
    assert rows[-1].constraint_violation <= 0.05 * rows[0].constraint_violation   # measured 0.027
    assert rows[-1].hold_error_m <= 1e-3                   # measured 1.2e-4 m


def test_the_spectral_metric_beats_the_thesis_single_step_size(cycle, hundred_steps):
    p = ch5.Ch5Problem(cycle, ch5.Ch5Params(iterations=100, step_metric="euclidean"), TRACKING)
    _, rows, _ = ch5.descend(p)
    assert hundred_steps[1][-1].cost <= 0.5 * rows[-1].cost   # measured 1.19 against 6.42


def test_torque_limit_holds_at_every_iterate_when_it_binds():
    cycle, _ = sampled_core_cycle(torque_limit_nm=0.01)
    p = ch5.Ch5Problem(cycle, ch5.Ch5Params(iterations=30), TRACKING)
    assert np.max(np.abs(cycle.u)) > 0.01                  # the inverse dynamics ask for more
    assert np.max(np.abs(p.unpack(p.z0)[1])) == pytest.approx(0.01)
    z, rows, _ = ch5.descend(p)
    assert max(r.max_abs_torque_nm for r in rows) <= 0.01
    assert np.mean(np.abs(p.unpack(z)[1]) >= 0.01 - 1e-12) > 0.2   # the limit binds on the way
    assert rows[-1].cost < 0.1 * rows[0].cost


def test_floor_force_correction_raises_the_smallest_normal_force(cycle):
    start = ch5.Ch5Problem(cycle, ch5.Ch5Params(), TRACKING)
    f_min = start.evaluate(start.z0).normal_force_min + 0.3  # above the start's smallest λ_n
    raised, _ = sampled_core_cycle(min_normal_force_n=f_min)
    p = ch5.Ch5Problem(raised, ch5.Ch5Params(iterations=10), TRACKING)
    # one correction alone, from the start: the violated rows lifted to f_min to first order
    ev = p.evaluate(p.z0)
    grads, values = p.limit_rows(p.z0, ev, np.zeros(p.m))
    assert values.size >= 1 and np.all(values < 0.0)
    dz, count = p.correct(p.z0, ev, np.zeros(p.m), p.metric(ev))
    assert count == values.size
    np.testing.assert_allclose(grads @ dz, -values, rtol=1e-8, atol=1e-9)
    # right to first order: a tenth of it lifts the smallest λ_n by a tenth of the deficit (to 2 %);
    # the whole of it by a third (measured 0.10 N of 0.3 N: in the spectral metric the correction
    # moves the joints' low harmonics, 0.03 rad, where λ_n is far from linear)
    deficit = f_min - ev.normal_force_min
    rise = p.evaluate(p.z0 + 0.1 * dz).normal_force_min - ev.normal_force_min
    assert rise == pytest.approx(0.1 * deficit, rel=0.02)
    assert p.evaluate(p.z0 + dz).normal_force_min > ev.normal_force_min + 0.3 * deficit
    # and along the iterations
    _, rows, _ = ch5.descend(p)
    assert rows[0].min_normal_force_n < f_min - 0.2
    assert rows[1].corrections > 0
    assert rows[-1].min_normal_force_n >= f_min - 0.02


def test_solve_ch5_returns_a_checked_trajectory(cycle):
    problem = cycle.problem
    seen = []
    traj, motion = ch5.solve_ch5(cycle, ch5.Ch5Params(iterations=20), TRACKING,
                                 problem.grid.t0_s + problem.grid.t_s[problem.grid.start], seen.append)
    check_series_result(traj, seen, problem, "thesis-ch5", 20)


@pytest.fixture(scope="module")
def walk():
    """biped7 on the recorded walk, the core problem at N = 12 and its 12-sample cycle."""
    from pipeline.optimise import hybrid_orbit
    from pipeline.optimise.sampled_cycle import sample_cycle
    from pipeline.optimise.transcription import Layout
    experiment = recorded_walk.experiment()
    stride = recorded_walk.stride(experiment)
    problem, x0 = recorded_walk.problem(experiment, stride, samples=12)
    base, _ = hybrid_orbit.unpack(problem, Layout(problem), x0)
    return sample_cycle(problem, base, 12, stride.evaluate, stride.period_s, stride.configuration)


@recorded_walk.needs_data
def test_on_a_walk_the_gradient_in_the_travel_is_exact(walk):
    p = ch5.Ch5Problem(walk, ch5.Ch5Params(), np.ones(len(walk.problem.robot.motion_index)))
    assert walk.problem.travel == "forward" and p.m == 12 * (p.nq + p.nu) + 1
    rng = np.random.default_rng(5)
    z = p.z0 + 1e-3 * rng.standard_normal(p.m)
    ev = p.evaluate(z)
    h = 1e-6 * np.maximum(1.0, np.abs(z))
    grad = central_differences(lambda x: p.evaluate(x, derivatives=False).cost, z, h)
    assert np.max(np.abs(ev.gradient - grad)) <= 1e-6 * np.max(np.abs(grad))
    assert abs(ev.gradient[-1] - grad[-1]) <= 1e-6 * abs(grad[-1])


@recorded_walk.needs_data
def test_a_walking_base_travels_and_the_cycle_closes_modulo_its_travel(walk):
    problem = walk.problem
    p = ch5.Ch5Problem(walk, ch5.Ch5Params(iterations=5), np.ones(len(problem.robot.motion_index)))
    bx = problem.robot.base_index[0]
    # the start's x is the sampled motion: its periodic part plus the start's travel d
    np.testing.assert_allclose(p.series(p.z0)[0], walk.q, rtol=0, atol=1e-12)
    assert float(p.z0[-1]) == walk.travel_m
    z, rows, _ = ch5.descend(p)
    assert rows[-1].cost < rows[0].cost
    assert rows[-1].travel_m != rows[0].travel_m            # d is a design variable
    q, v, a, u = ch5.knot_series(p, z)
    g = problem.grid
    first, last = int(g.start[0]), int(g.end[-1])
    travel = q[last, bx] - q[first, bx]
    assert travel == pytest.approx(rows[-1].travel_m, abs=1e-12)
    assert travel > 0.05                                    # forward, the stride's length or so
    rest = [i for i in range(problem.robot.nq) if i != bx]
    assert np.max(np.abs(q[last, rest] - q[first, rest])) < 1e-9
    assert np.max(np.abs(v[last] - v[first])) < 1e-9


def test_params_reject_an_unknown_metric_a_non_positive_cut_off_and_the_two_link_weights():
    with pytest.raises(ParamError, match="step_metric"):
        ch5.Ch5Params(step_metric="newton")
    with pytest.raises(ParamError, match="cutoff_rad_s"):
        ch5.Ch5Params(cutoff_rad_s=0.0)
    with pytest.raises(ParamError, match="weight_theta1"):
        ch5.Ch5Params(weight_theta1=1.0)
