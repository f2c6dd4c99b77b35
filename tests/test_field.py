"""Claims about the trajectory-attractor field (thesis ch. 2) and the maths it is built on:
polynomial features and fit, the pull-back law of eq. 2.21, the RK4 and impact linearisations,
the linearised real cycle, and the closed-loop metrics."""
from __future__ import annotations

from math import comb

import numpy as np
import pytest
from scipy.optimize import brentq

from pipeline.field.attractor import AttractorField
from pipeline.field.linearise import LinearisedCycle, linearise_cycle
from pipeline.polynomials import monomial_exponents, ridge_fit
from pipeline.field.pullback import pullback, pullback_law, stack
from pipeline.optimise import orbit
from pipeline.optimise.orbit_transcription import OrbitLimits, OrbitWeights
from pipeline.optimise.sqp import SqpSettings
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.sim import flow
from pipeline.sim.metrics import cycles_and_period, orbit_rms_fraction, rising_crossings
from stages.import_motion import ImportParams, import_motion


# --- polynomial features and fit ----------------------------------------------------------------

@pytest.mark.parametrize("degree", range(0, 7))
def test_monomial_exponents_lists_each_monomial_of_degree_at_most_d_once_constant_first(degree):
    e = monomial_exponents(4, degree)
    assert e.shape == (comb(4 + degree, degree), 4)
    assert len({tuple(row) for row in e}) == e.shape[0]
    assert e[0].tolist() == [0, 0, 0, 0]
    assert np.all(e >= 0) and e.sum(axis=1).max() == degree
    assert np.all(np.diff(e.sum(axis=1)) >= 0)  # grouped by total degree


def _field(exps: np.ndarray, coef: np.ndarray, mean: np.ndarray, scale: np.ndarray) -> AttractorField:
    return AttractorField(degree=int(exps.sum(axis=1).max()), exponents=exps, x_mean=mean, x_scale=scale,
                          coefficients=coef, ridge=0.0, fit_rms_nm=0.0, n_pairs=0,
                          reference_x=np.zeros((2, 4)), reference_u_nm=np.zeros(2),
                          source_method="test", settings={})


def test_the_field_evaluates_theta_phi_equal_to_the_hand_written_polynomial():
    exps = monomial_exponents(4, 3)
    coef = np.zeros(exps.shape[0])
    terms = {(0, 0, 0, 0): 1.5, (1, 0, 0, 0): -2.0, (0, 1, 0, 1): 0.7, (0, 0, 2, 0): 3.0,
             (1, 1, 1, 0): -0.25, (0, 0, 0, 3): 0.125}
    for powers, c in terms.items():
        coef[[tuple(r) for r in exps].index(powers)] = c
    mean = np.array([0.01, -0.02, 0.1, 0.3])
    scale = np.array([0.1, 0.09, 0.9, 0.6])
    h = _field(exps, coef, mean, scale)

    x = np.array([0.05, 0.04, -0.5, 0.9])
    z = (x - mean) / scale
    by_hand = 1.5 - 2.0 * z[0] + 0.7 * z[1] * z[3] + 3.0 * z[2] ** 2 - 0.25 * z[0] * z[1] * z[2] + 0.125 * z[3] ** 3
    assert h(x) == pytest.approx(by_hand, abs=1e-12)
    # z = (0.4, 2/3, −2/3, 1): 1.5 − 0.8 + 0.7·2/3 + 3·4/9 + 0.25·0.4·4/9 + 0.125
    assert by_hand == pytest.approx(2.6694444444, abs=1e-9)

    many = np.stack([x, mean, mean + scale])
    expected_at_mean = 1.5
    expected_at_mean_plus_scale = 1.5 - 2.0 + 0.7 + 3.0 - 0.25 + 0.125
    assert h(many) == pytest.approx([by_hand, expected_at_mean, expected_at_mean_plus_scale], abs=1e-12)
    assert h.features(many).shape == (3, comb(7, 3))


def test_ridge_fit_with_zero_ridge_recovers_a_polynomials_exact_coefficients():
    rng = np.random.default_rng(7)
    exps = monomial_exponents(4, 4)
    z = rng.uniform(-1.5, 1.5, size=(600, 4))
    phi = np.prod(z[:, None, :] ** exps[None], axis=-1)
    theta = rng.normal(0.0, 1.0, exps.shape[0])
    coef = ridge_fit(phi, phi @ theta, 0.0)
    assert np.abs(coef - theta).max() <= 1e-8


def test_ridge_fit_shrinks_the_coefficients_as_the_ridge_grows():
    rng = np.random.default_rng(8)
    phi = rng.normal(size=(200, 10))
    u = phi @ rng.normal(size=10) + 0.1 * rng.normal(size=200)
    norms = [np.linalg.norm(ridge_fit(phi, u, r)) for r in (0.0, 1e-2, 1.0, 1e2)]
    assert all(a > b for a, b in zip(norms, norms[1:]))
    # the closed form of |Φθ − u|² + ridge·n·|θ|²
    r = 0.5
    closed = np.linalg.solve(phi.T @ phi + r * 200 * np.eye(10), phi.T @ u)
    assert np.abs(ridge_fit(phi, u, r) - closed).max() <= 1e-10


# --- the pull-back law (eq. 2.21) on a synthetic, exactly consistent cycle ----------------------

M_SYN, J_SYN = 12, 8
WEIGHT = np.array([1.0, 1.0, 0.3, 0.3])
RIDGE = 0.1


@pytest.fixture(scope="module")
def synthetic_cycle() -> LinearisedCycle:
    """Random A_i (some steps unstable), B_i, and C_i chosen so x_{i+1} = A_i x_i + B_i u_i + C_i
    holds exactly on the reference, around the wrap-around too."""
    rng = np.random.default_rng(42)
    M = M_SYN
    x = rng.normal(0.0, [0.1, 0.1, 0.8, 0.6], size=(M, 4))
    u = rng.normal(0.0, 0.3, size=M)
    A = np.eye(4)[None] + 0.15 * rng.normal(size=(M, 4, 4))
    B = rng.normal(0.0, 0.5, size=(M, 4))
    C = np.array([x[(i + 1) % M] - A[i] @ x[i] - B[i] * u[i] for i in range(M)])
    rho = max(abs(np.linalg.eigvals(A[i])).max() for i in range(M))
    assert rho > 1.0  # some steps are unstable
    return LinearisedCycle(x_ref=x, u_ref=u, A=A, B=B, C=C, dt_s=np.full(M, 0.01),
                           side=np.ones(M, dtype=int), switch_after=np.zeros(M, dtype=bool),
                           defect=np.zeros(M))


@pytest.mark.parametrize("start", [0, M_SYN - 3])  # the second one wraps around the cycle
def test_the_pullback_of_the_reference_state_is_the_reference_input_and_path(synthetic_cycle, start):
    lin = synthetic_cycle
    st = stack(lin, start, J_SYN)
    U, X = pullback(st, lin.x_ref[start], WEIGHT, RIDGE)
    idx = [(start + s) % M_SYN for s in range(J_SYN)]
    assert np.abs(U - lin.u_ref[idx]).max() <= 1e-9
    nxt = [(start + s + 1) % M_SYN for s in range(J_SYN)]
    assert np.abs(X - lin.x_ref[nxt]).max() <= 1e-9


def _weighted_error(st, X: np.ndarray) -> float:
    return float(np.sum((np.tile(WEIGHT, J_SYN) * (st.X_r - X.reshape(-1))) ** 2))


def test_the_pullback_of_a_perturbed_start_minimises_the_weighted_objective(synthetic_cycle):
    lin = synthetic_cycle
    rng = np.random.default_rng(3)
    start = 5
    st = stack(lin, start, J_SYN)
    law = pullback_law(st, WEIGHT, RIDGE)
    for _ in range(5):
        x0 = lin.x_ref[start] + rng.normal(0.0, [0.02, 0.02, 0.2, 0.2])
        U = law.inputs(x0)
        e_opt = _weighted_error(st, law.predicted(x0, U))
        e_ref = _weighted_error(st, law.predicted(x0, st.U_r))
        assert e_opt <= e_ref
        assert e_opt <= 0.75 * e_ref  # by a margin (measured ratios 0.10–0.68): the inputs pull back

        def objective(V):
            return _weighted_error(st, law.predicted(x0, V)) + RIDGE * np.sum((V - st.U_r) ** 2)

        j_opt = objective(U)
        for _ in range(10):
            assert j_opt <= objective(U + 1e-3 * rng.normal(size=J_SYN))
        # stationarity: the gradient of the (quadratic) objective vanishes at U
        h = 1e-6
        grad = [(objective(U + h * e) - objective(U - h * e)) / (2 * h) for e in np.eye(J_SYN)]
        assert np.abs(grad).max() <= 1e-6


def test_the_first_gain_is_the_derivative_of_the_first_input_with_respect_to_the_state(synthetic_cycle):
    lin = synthetic_cycle
    law = pullback_law(stack(lin, 2, J_SYN), WEIGHT, RIDGE)
    x0 = lin.x_ref[2] + np.array([0.01, -0.01, 0.05, 0.02])
    h = 1e-6
    fd = np.array([(law.inputs(x0 + h * e)[0] - law.inputs(x0 - h * e)[0]) / (2 * h) for e in np.eye(4)])
    assert law.first_gain.shape == (4,)
    assert np.abs(law.first_gain - fd).max() <= 1e-7 * max(1.0, np.abs(fd).max())
    assert np.abs(fd).max() > 1e-2  # a non-trivial gain


# --- RK4 and impact linearisations on tapdance_small ---------------------------------------------

@pytest.fixture(scope="module")
def small():
    robot = load_robot("tapdance_small")
    return robot, robot.new_data()


@pytest.mark.parametrize("side", [RIGHT, LEFT])
def test_rk4_step_jacobians_match_central_finite_differences(small, side):
    robot, data = small
    rng = np.random.default_rng(10 + side)
    worst_a = worst_b = 0.0
    for _ in range(3):
        x = np.array([side * 0.05, 0.0, 0.0, 0.0]) + rng.normal(0.0, [0.03, 0.1, 0.2, 0.5])
        u, h = rng.uniform(-0.3, 0.3), 0.01
        step = flow.rk4_step(robot, data, side, x, u, h, jacobian=True)
        eps = 1e-6
        a_fd = np.column_stack([(flow.rk4_step(robot, data, side, x + eps * e, u, h).x
                                 - flow.rk4_step(robot, data, side, x - eps * e, u, h).x) / (2 * eps)
                                for e in np.eye(4)])
        b_fd = (flow.rk4_step(robot, data, side, x, u + eps, h).x
                - flow.rk4_step(robot, data, side, x, u - eps, h).x) / (2 * eps)
        worst_a = max(worst_a, np.abs(step.A - a_fd).max())
        worst_b = max(worst_b, np.abs(step.B - b_fd).max())
        assert np.abs(step.A - np.eye(4)).max() > 1e-3 and np.abs(step.B).max() > 1e-3
    # measured ≤ 1e-9 (finite-difference round-off, |A|, |B| ~ 1)
    assert worst_a <= 1e-7 and worst_b <= 1e-7


U_SALT, T_SALT, H_PRE, N_POST = 0.1, 0.2, 1e-3, 160
X0_SALT = np.array([0.02, 0.05, -0.25, 0.3])  # right stance, falling toward the left foot


def _hybrid(robot, data, x0: np.ndarray):
    """RK4 (step H_PRE) on the right foot until θ1 = 0 (the crossing located inside the last step),
    the impact map, then N_POST RK4 steps on the left foot up to t = T_SALT. Returns the end state,
    and the chained Jacobian Φ_post · S · Φ_pre with the saltation matrix S."""
    x, A, t = np.array(x0, dtype=float), np.eye(4), 0.0
    while True:
        s = flow.rk4_step(robot, data, RIGHT, x, U_SALT, H_PRE, jacobian=True)
        if s.x[0] < 0.0:
            break
        x, A, t = s.x, s.A @ A, t + H_PRE
    tau = brentq(lambda r: flow.rk4_step(robot, data, RIGHT, x, U_SALT, r).x[0], 0.0, H_PRE,
                 xtol=1e-16, rtol=1e-15)
    s = flow.rk4_step(robot, data, RIGHT, x, U_SALT, tau, jacobian=True)
    x_minus, phi_pre = s.x.copy(), s.A @ A
    x_minus[0] = 0.0
    reset = flow.impact_reset(robot, data, RIGHT, x_minus, U_SALT)
    post = flow.integrate(robot, data, LEFT, reset.x, U_SALT, T_SALT - (t + tau), N_POST, jacobian=True)
    return post.x, post.A @ reset.saltation @ phi_pre, post.A @ reset.jacobian @ phi_pre


def test_the_saltation_matrix_maps_perturbations_across_the_impact_like_the_hybrid_step(small):
    """Tolerance: the saltation formula is the derivative of the continuous hybrid flow; the finite
    difference is of its RK4 discretisation. The gap shrinks with the steps (relative error 1.4e-6
    at 2 ms / 20 post-impact steps, 1.1e-7 at 1 ms / 40, 2.4e-8 at 1 ms / 160, where the O(ε²)
    finite-difference truncation takes over); over these four directions it is 0.7–4.2e-8, so
    1e-6 leaves a 24× margin. Using DΔ alone (no event-timing term) is off by 83–169 %."""
    robot, data = small
    x_end, chained, impact_only = _hybrid(robot, data, X0_SALT)
    assert np.abs(chained).max() > 10.0  # the map is strongly sensitive: a meaningful check
    rng = np.random.default_rng(5)
    eps = 1e-5
    worst, worst_d = 0.0, np.inf
    for _ in range(4):
        d = rng.standard_normal(4)
        d /= np.linalg.norm(d)
        fd = (_hybrid(robot, data, X0_SALT + eps * d)[0] - _hybrid(robot, data, X0_SALT - eps * d)[0]) / (2 * eps)
        scale = np.abs(fd).max()
        worst = max(worst, np.abs(fd - chained @ d).max() / scale)
        worst_d = min(worst_d, np.abs(fd - impact_only @ d).max() / scale)
    assert worst <= 1e-6
    assert worst_d >= 0.3


def test_the_impact_reset_keeps_the_angles_and_its_saltation_differs_from_the_impact_jacobian(small):
    robot, data = small
    x_minus = np.array([0.0, 0.05, -0.3, 0.2])
    r = flow.impact_reset(robot, data, RIGHT, x_minus, U_SALT)
    assert r.x[:2].tolist() == x_minus[:2].tolist()
    assert r.jacobian[:2].tolist() == np.hstack([np.eye(2), np.zeros((2, 2))]).tolist()
    # S − DΔ has rank one, along e1 (the guard normal)
    diff = r.saltation - r.jacobian
    assert np.abs(diff[:, 1:]).max() <= 1e-12
    f_minus = flow.flow(robot, data, RIGHT, x_minus, U_SALT).f
    f_plus = flow.flow(robot, data, LEFT, r.x, U_SALT).f
    # S maps the pre-impact vector field onto the post-impact one
    assert np.abs(r.saltation @ f_minus - f_plus).max() <= 1e-10


# --- the linearised real cycle ------------------------------------------------------------------

def _optimised(samples: int):
    human, _ = import_motion(ImportParams(samples_per_cycle=samples))
    robot = load_robot("tapdance_small")
    limits = OrbitLimits(torque_limit_nm=robot.torque_limit_nm, min_normal_force_n=1.0,
                         friction_mu=0.8, head_limits_rad=robot.head_limits_rad)
    weights = OrbitWeights(theta1=1.0, theta2=0.05, effort=0.1, torque_rate=10.0)
    traj = orbit.solve_orbit(orbit.build(robot, human, limits, weights), SqpSettings())
    return robot, traj


@pytest.fixture(scope="module")
def cycle50():
    robot, traj = _optimised(50)
    return robot, traj, linearise_cycle(robot, traj, substeps=2)


def test_the_optimised_orbit_at_n50_is_a_converged_exact_periodic_solution(cycle50):
    _, traj, lin = cycle50
    assert traj.converged
    assert traj.checks["eom_residual_max"] <= 1e-9      # measured 3.3e-12
    assert traj.checks["periodicity_error"] <= 1e-9     # measured 3.5e-12
    assert lin.size == 50
    assert np.nonzero(lin.switch_after)[0].tolist() == [24, 49]
    assert lin.A.shape == (50, 4, 4) and lin.B.shape == (50, 4) and lin.C.shape == (50, 4)


def test_the_linearised_cycle_is_exact_at_the_reference_and_its_one_step_defects_are_small(cycle50):
    """The defect |F(x_r,i, u_r,i) − x_r,i+1|∞ measures how far the zero-order-hold RK4 step (plus
    the impact at a switch) lands from the next knot of the collocated orbit (piecewise-linear
    accelerations, inputs linear between knots). Measured at N = 50: 0.0923 rad/s, all of it in
    θ̇2 (15 % of its 0.63 rad/s amplitude); θ1 1.0e-4 rad, θ2 7.8e-4 rad, θ̇1 0.0126 rad/s."""
    robot, traj, lin = cycle50
    amp = 0.5 * (lin.x_ref.max(axis=0) - lin.x_ref.min(axis=0))
    assert lin.defect.max() <= 0.095
    data = robot.new_data()
    per_component = np.zeros(4)
    for i in range(lin.size):
        step = flow.integrate(robot, data, int(lin.side[i]), lin.x_ref[i], float(lin.u_ref[i]),
                              float(lin.dt_s[i]), 2)
        xn = step.x
        if lin.switch_after[i]:
            xn = flow.impact_reset(robot, data, int(lin.side[i]), xn, float(lin.u_ref[i])).x
        # the affine model reproduces the nonlinear step exactly at the reference
        assert np.abs(lin.A[i] @ lin.x_ref[i] + lin.B[i] * lin.u_ref[i] + lin.C[i] - xn).max() <= 1e-12
        per_component = np.maximum(per_component, np.abs(xn - lin.x_ref[(i + 1) % lin.size]))
    assert per_component[:2].max() <= 1e-3                      # angles [rad]
    assert per_component[2] <= 0.015 and per_component[3] <= 0.095  # rates [rad/s]
    assert np.all(per_component / amp <= [2e-3, 1e-2, 2e-2, 0.16])


def test_the_linearisation_defects_shrink_with_the_knot_spacing(cycle50):
    """A discretisation mismatch, not a modelling error: measured 0.0923 → 0.0319 rad/s from N = 50
    to N = 100 (and 0.0106 at N = 200)."""
    _, _, lin50 = cycle50
    robot, traj100 = _optimised(100)
    lin100 = linearise_cycle(robot, traj100, substeps=2)
    assert lin100.defect.max() <= 0.035
    assert lin100.defect.max() <= lin50.defect.max() / 2.5


# --- closed-loop metrics ------------------------------------------------------------------------

def test_rising_crossings_of_a_sine_are_at_whole_periods():
    T = 1.27
    t = np.linspace(0.3 * T, 5.3 * T, 3001)
    crossings = rising_crossings(t, np.sin(2 * np.pi * t / T))
    assert np.abs(crossings - T * np.arange(1, 6)).max() <= 1e-6 * T
    assert rising_crossings(t, -np.abs(np.sin(2 * np.pi * t / T)) - 0.1).size == 0


def test_cycles_and_period_counts_intervals_and_averages_the_steady_half():
    cycles, period = cycles_and_period(np.array([0.0, 1.0, 2.1, 3.0, 4.2]))
    assert cycles == 4
    assert period == pytest.approx((0.9 + 1.2) / 2, abs=1e-12)
    cycles, period = cycles_and_period(np.array([0.0, 1.0]))
    assert cycles == 1 and np.isnan(period)
    assert cycles_and_period(np.zeros(0))[0] == 0


def _ellipse(M: int = 200) -> np.ndarray:
    phase = 2 * np.pi * np.arange(M) / M
    amp = np.array([0.08, 0.1, 0.6, 0.9])
    return np.column_stack([np.cos(phase), np.sin(phase), -np.sin(phase), np.cos(phase)]) * amp


def test_orbit_rms_fraction_is_zero_on_the_reference_itself():
    ref = _ellipse()
    assert orbit_rms_fraction(ref, ref) == 0.0
    assert orbit_rms_fraction(ref[::7], ref) == 0.0  # clock-free: any subset, any order
    assert np.isnan(orbit_rms_fraction(np.zeros((0, 4)), ref))


@pytest.mark.parametrize("growth", [0.02, 0.05, 0.1])
def test_orbit_rms_fraction_of_a_uniformly_scaled_copy_is_the_growth_over_root_two(growth):
    """x = (1 + g) x_ref around a centred ellipse: each state's nearest reference point is its own,
    the θ1 error is g·A1·cos φ, RMS g·A1/√2, and likewise for θ2: the fraction is g/√2."""
    ref = _ellipse()
    assert orbit_rms_fraction((1 + growth) * ref, ref) == pytest.approx(growth / np.sqrt(2), rel=1e-9)


# --- choosing the field by its basin ------------------------------------------------------------

def test_field_selection_ranks_candidates_by_basin_share_before_the_reference_trial(monkeypatch):
    """Candidates differing in j: the one with the larger basin wins even though another has a
    better reference-start score; every combination of the candidate lists is fitted."""
    from types import SimpleNamespace

    from pipeline.field import selection
    from pipeline.field.build import FieldSettings

    fitted = []

    def fake_fit(robot, traj, settings):
        fitted.append((settings.degree, settings.j, settings.input_ridge))
        field = SimpleNamespace(settings={"j": settings.j, "input_ridge": settings.input_ridge,
                                          "spread": settings.spread}, reference_x=np.zeros((200, 4)))
        return field, SimpleNamespace(size=200, x_ref=np.zeros((200, 4)))

    shares = {40: 0.2, 60: 0.5, 80: 0.7}
    scores = {40: 0.01, 60: 0.02, 80: 0.5}
    monkeypatch.setattr(selection, "fit_field", fake_fit)
    walking = SimpleNamespace(fell=False, period_s=1.2666)
    monkeypatch.setattr(selection, "simulate_hybrid", lambda *a, **k: walking)
    monkeypatch.setattr(selection, "score", lambda rolls, period, duration: scores[fitted[-1][1]])
    monkeypatch.setattr(selection, "basin_share", lambda robot, field, period, trials: shares[field.settings["j"]])
    traj = SimpleNamespace(period_s=1.2666)
    best, trials = selection.select_field(None, traj, FieldSettings(), (4, 5), (1.0,), 2, 3, "t",
                                          perturbed_starts=0, js=(40, 60, 80), input_ridges=(10.0,),
                                          basin=selection.BasinTrials(basin_starts=5))
    assert len(trials) == 6 and sorted(fitted) == sorted((d, j, 10.0) for d in (4, 5) for j in (40, 60, 80))
    assert best.field.settings["j"] == 80 and best.basin_share == 0.7
    # without basin trials the reference-start score decides
    best, _ = selection.select_field(None, traj, FieldSettings(), (4,), (1.0,), 2, 3, "t",
                                     perturbed_starts=0, js=(40, 60, 80))
    assert best.field.settings["j"] == 40
    # a larger basin around a gait 10 % slower does not count: j = 80 loses to j = 60
    monkeypatch.setattr(selection, "simulate_hybrid", lambda *a, **k: SimpleNamespace(
        fell=False, period_s=1.2666 * (1.1 if fitted[-1][1] == 80 else 1.0)))
    best, _ = selection.select_field(None, traj, FieldSettings(), (4,), (1.0,), 2, 3, "t",
                                     perturbed_starts=0, js=(40, 60, 80),
                                     basin=selection.BasinTrials(basin_starts=5))
    assert best.field.settings["j"] == 60
