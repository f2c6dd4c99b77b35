"""The smooth bodies of thesis ch. 3.2 / appendix A: files, Pinocchio models against the appendix's
matrices, and PyBullet against Pinocchio.

Hand-written appendix matrices (g = 9.81 m/s²):

    cart-pole (A.3–A.5)  E ẋ = F x + G u,  E = blkdiag(I₂, M),  M = [[m_c+m, mℓ], [mℓ, I+mℓ²]],
                         F = [[0,0,1,0], [0,0,0,1], [0,0,−d_c,0], [0,mgℓ,0,−d_ℓ]],  G = (0,0,1,0)
    two-mass (A.8–A.10)  ẋ = A x + B u with the rows of m1 ÿ1 = −k1 y1 − k2 (y1−y2) − c1 ẏ1 − c2 (ẏ1−ẏ2)
                         and m2 ÿ2 = −k2 (y2−y1) − c2 (ẏ2−ẏ1) + u.

Controllers are written here: zero input, a held constant, and an LQR gain computed on the
linearisation, so no claim depends on a fitted field.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from pipeline.errors import UnknownNameError
from pipeline.robots import cartpole_urdf, two_mass_urdf
from pipeline.robots.cartpole_urdf import CART_POLES, CartPoleBody
from pipeline.robots.registry import ASSETS_DIR
from pipeline.robots.smooth_system import (flow, generalised_force, linearise, load_smooth_system,
                                           rk4_step)
from pipeline.robots.two_mass_urdf import TWO_MASSES
from pipeline.sim.smooth_bullet import SmoothBulletSettings, simulate_smooth_pybullet
from pipeline.sim.smooth_model import simulate_smooth_model

G = 9.81
CART_POLE_NAMES = ("cartpole_small", "cartpole_large")
SMOOTH_NAMES = ("cartpole_large", "cartpole_small", "two_mass_spring")
SETTINGS = SmoothBulletSettings(duration_s=2.0, control_period_s=0.01, substeps=10)


def thesis_cart_pole(b: CartPoleBody) -> tuple[np.ndarray, np.ndarray]:
    """A, B of A.3–A.5 written out from the body's numbers."""
    m, ell, inertia = b.pole_mass_kg, b.com_length_m, b.pole_inertia_kgm2
    mass = np.array([[b.cart_mass_kg + m, m * ell], [m * ell, inertia + m * ell ** 2]])
    e = scipy.linalg.block_diag(np.eye(2), mass)
    f = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, -b.cart_damping_n_s_m, 0],
                  [0, m * G * ell, 0, -b.pole_damping_n_m_s_rad]], dtype=float)
    return np.linalg.solve(e, f), np.linalg.solve(e, np.array([0.0, 0.0, 1.0, 0.0]))


def thesis_two_mass(b) -> tuple[np.ndarray, np.ndarray]:
    """A, B of A.8–A.10 written out from the body's numbers."""
    m1, m2, k1, k2, c1, c2 = b.m1_kg, b.m2_kg, b.k1_n_m, b.k2_n_m, b.c1_n_s_m, b.c2_n_s_m
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-(k1 + k2) / m1, k2 / m1, -(c1 + c2) / m1, c2 / m1],
                  [k2 / m2, -k2 / m2, c2 / m2, -c2 / m2]])
    return a, np.array([0.0, 0.0, 0.0, 1.0 / m2])


def lqr_law(name: str):
    """u = −K x, K the continuous LQR gain of the upright linearisation, Q = diag(1, 10, 0.1, 0.1), R = 1."""
    a, b = linearise(load_smooth_system(name))
    p = scipy.linalg.solve_continuous_are(a, b[:, None], np.diag([1.0, 10.0, 0.1, 0.1]), np.eye(1))
    gain = b @ p
    return lambda x: float(-gain @ x)


def zero(x: np.ndarray) -> float:
    return 0.0


# --- files -------------------------------------------------------------------------------------

@pytest.mark.parametrize("name, generator, bodies", [
    ("cartpole_small", cartpole_urdf.urdf_text, CART_POLES),
    ("cartpole_large", cartpole_urdf.urdf_text, CART_POLES),
    ("two_mass_spring", two_mass_urdf.urdf_text, TWO_MASSES)])
def test_the_smooth_urdf_files_are_the_generators_output_byte_for_byte(name, generator, bodies):
    assert (ASSETS_DIR / f"{name}.urdf").read_bytes() == generator(bodies[name]).encode("utf-8")


def test_the_cart_poles_carry_the_documented_parameters_and_differ_only_in_pole_length():
    small, large = CART_POLES["cartpole_small"], CART_POLES["cartpole_large"]
    assert (small.cart_mass_kg, small.pole_mass_kg, small.pole_length_m) == (1.0, 0.1, 0.5)
    assert (small.cart_damping_n_s_m, small.pole_damping_n_m_s_rad) == (0.1, 0.001)
    assert (small.rail_limit_m, small.force_limit_n) == (3.0, 20.0)
    assert large == dataclasses.replace(small, name="cartpole_large", pole_length_m=1.0)
    assert (small.com_length_m, large.com_length_m) == (0.25, 0.5)
    assert small.pole_inertia_kgm2 == pytest.approx(0.1 * 0.5 ** 2 / 12, rel=1e-15)
    with pytest.raises(ValueError, match="pole_length_m = -1.0: must be > 0 m"):
        dataclasses.replace(small, pole_length_m=-1.0)


# --- Pinocchio models against appendix A ---------------------------------------------------------

@pytest.mark.parametrize("name", CART_POLE_NAMES)
def test_pinocchio_linearisation_of_the_cart_pole_is_thesis_a3_to_a5(name):
    a, b = linearise(load_smooth_system(name))
    a_thesis, b_thesis = thesis_cart_pole(CART_POLES[name])
    assert np.abs(a - a_thesis).max() < 1e-10
    assert np.abs(b - b_thesis).max() < 1e-10
    assert a[3, 1] > 0.0  # gravity tips the pole further: upright is unstable


def test_pinocchio_linearisation_of_the_two_mass_chain_is_thesis_a8_to_a10():
    system = load_smooth_system("two_mass_spring")
    a, b = linearise(system)
    a_thesis, b_thesis = thesis_two_mass(TWO_MASSES["two_mass_spring"])
    assert np.abs(a - a_thesis).max() < 1e-10 and np.abs(b - b_thesis).max() < 1e-10
    # with our numbers: rows (0 0 1 0), (0 0 0 1), (−30 10 −0.4 0.2), (10 −10 0.2 −0.2); B = e4
    assert a[2:] == pytest.approx(np.array([[-30, 10, -0.4, 0.2], [10, -10, 0.2, -0.2]]), abs=1e-12)
    assert b == pytest.approx([0, 0, 0, 1], abs=1e-15)


def test_the_large_pole_differs_only_in_the_pendulum_terms_and_falls_more_slowly():
    (a_s, b_s), (a_l, b_l) = (linearise(load_smooth_system(n)) for n in CART_POLE_NAMES)
    # a uniform rod (I = mℓ²/3): the cart row's gravity coupling, friction and input gain do not
    # depend on ℓ; the pole row's gravity and input terms go as 1/ℓ, halved by doubling ℓ
    assert (a_l[2, 1], a_l[2, 2], b_l[2]) == pytest.approx((a_s[2, 1], a_s[2, 2], b_s[2]), rel=1e-12)
    assert a_s[2, 1] == pytest.approx(-0.717805, rel=1e-6)
    assert (a_l[3, 1] / a_s[3, 1], b_l[3] / b_s[3]) == pytest.approx((0.5, 0.5), rel=1e-12)
    assert (a_s[3, 1], a_l[3, 1]) == pytest.approx((31.5834, 15.7917), rel=1e-5)
    unstable = []
    for name in CART_POLE_NAMES:
        b = CART_POLES[name]
        m, mt = b.pole_mass_kg, b.cart_mass_kg + b.pole_mass_kg
        ell_eff = b.com_length_m * (4.0 / 3.0 - m / mt)  # undamped: λ² = g / ℓ_eff
        lam = max(np.linalg.eigvals(linearise(load_smooth_system(name))[0]).real)
        assert lam == pytest.approx(np.sqrt(G / ell_eff), rel=0.015)  # damping lowers it slightly
        unstable.append(lam)
    assert unstable == pytest.approx([5.5527, 3.9546], abs=1e-4)
    assert unstable[0] / unstable[1] == pytest.approx(np.sqrt(2.0), rel=0.01)


def test_the_two_mass_chain_has_two_lightly_damped_modes():
    eig = np.linalg.eigvals(linearise(load_smooth_system("two_mass_spring"))[0])
    upper = sorted(eig[eig.imag > 0], key=lambda z: z.imag)
    assert [z.imag for z in upper] == pytest.approx([2.42012, 5.83700], abs=1e-5)
    assert [z.real for z in upper] == pytest.approx([-0.043934, -0.256066], abs=1e-6)


def test_the_cart_pole_flow_is_the_nonlinear_lagrangian_away_from_upright():
    """(m_c+m) ÿ + mℓ cos θ θ̈ − mℓ sin θ θ̇² = u − d_c ẏ,  mℓ cos θ ÿ + (I+mℓ²) θ̈ = mgℓ sin θ − d_ℓ θ̇."""
    system, b = load_smooth_system("cartpole_small"), CART_POLES["cartpole_small"]
    m, ell, inertia, mt = b.pole_mass_kg, b.com_length_m, b.pole_inertia_kgm2, b.cart_mass_kg + b.pole_mass_kg
    x, u = np.array([0.3, 0.4, -0.5, 1.2]), 2.5
    th, yd, thd = x[1], x[2], x[3]
    mass = np.array([[mt, m * ell * np.cos(th)], [m * ell * np.cos(th), inertia + m * ell ** 2]])
    rhs = np.array([u - b.cart_damping_n_s_m * yd + m * ell * np.sin(th) * thd ** 2,
                    m * G * ell * np.sin(th) - b.pole_damping_n_m_s_rad * thd])
    expected = np.concatenate([x[2:], np.linalg.solve(mass, rhs)])
    assert np.abs(flow(system, system.new_data(), x, u) - expected).max() < 1e-12
    assert generalised_force(system, x[:2], x[2:], u) == pytest.approx([2.5 + 0.05, -0.0012], abs=1e-15)


@pytest.mark.parametrize("name", SMOOTH_NAMES)
def test_the_linearisation_away_from_equilibrium_matches_finite_differences_of_the_flow(name):
    system = load_smooth_system(name)
    data = system.new_data()
    x0, u0, eps = np.array([0.05, 0.3, 0.2, -0.4]), 1.5, 1e-6
    a, b = linearise(system, x0, u0)
    a_fd = np.column_stack([(flow(system, data, x0 + eps * e, u0) - flow(system, data, x0 - eps * e, u0))
                            / (2 * eps) for e in np.eye(4)])
    b_fd = (flow(system, data, x0, u0 + eps) - flow(system, data, x0, u0 - eps)) / (2 * eps)
    assert np.abs(a - a_fd).max() < 1e-6 and np.abs(b - b_fd).max() < 1e-6


def test_rk4_reproduces_the_exact_linear_response_of_the_two_mass_chain():
    system = load_smooth_system("two_mass_spring")
    a, b = linearise(system)
    x, h = np.array([0.01, 0.0, 0.0, 0.0]), 1e-3
    for _ in range(1000):
        x = rk4_step(system, system.new_data(), x, 0.5, h)
    # exact: x(1 s) from the augmented exponential with u = 0.5 N held
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4] = a, b * 0.5
    exact = (scipy.linalg.expm(aug) @ np.array([0.01, 0, 0, 0, 1.0]))[:4]
    assert np.abs(x - exact).max() < 1e-11  # measured 3.5e-12 m, m/s


def test_only_smooth_bodies_load_and_an_unknown_name_lists_them():
    for bad in ("tapdance_small", "nope"):
        with pytest.raises(UnknownNameError) as err:
            load_smooth_system(bad)
        assert str(err.value) == (f"unknown smooth robot {bad!r}; valid choices: "
                                  "cartpole_large, cartpole_small, two_mass_spring")
        assert err.value.choices == SMOOTH_NAMES


def test_the_smooth_systems_expose_their_state_input_and_limits():
    cart, chain = load_smooth_system("cartpole_small"), load_smooth_system("two_mass_spring")
    assert (cart.kind, cart.n_states, cart.input_limit) == ("cartpole", 4, 20.0)
    assert cart.state_names == ("y", "theta", "y_dot", "theta_dot")
    assert cart.state_units == ("m", "rad", "m/s", "rad/s")
    assert cart.actuation.tolist() == [1.0, 0.0] and cart.stiffness.tolist() == [[0, 0], [0, 0]]
    assert cart.position_limits == pytest.approx(np.array([[-3.0, 3.0], [-np.pi, np.pi]]))
    assert (chain.kind, chain.state_names) == ("two_mass", ("y1", "y2", "y1_dot", "y2_dot"))
    assert chain.actuation.tolist() == [0.0, 1.0]
    assert chain.stiffness.tolist() == [[30.0, -10.0], [-10.0, 10.0]]
    assert chain.damping == pytest.approx(np.array([[0.4, -0.2], [-0.2, 0.2]]), abs=1e-15)
    assert chain.position_limits.tolist() == [[-0.2, 0.2], [-0.2, 0.2]]
    with pytest.raises(ValueError):
        chain.stiffness[0, 0] = 1.0  # shared by the cache: read-only


# --- PyBullet against Pinocchio ------------------------------------------------------------------

@pytest.mark.parametrize("name", CART_POLE_NAMES)
@pytest.mark.parametrize("how", ["held", "continuous"])
def test_pybullet_and_pinocchio_agree_on_an_lqr_balanced_cart_pole(name, how):
    law = lqr_law(name)
    kw = {"field": law} if how == "held" else {"field": zero, "continuous": law}
    x0 = np.array([0.0, 0.02, 0.0, 0.0])
    bullet = simulate_smooth_pybullet(name, x0=x0, settings=SETTINGS, **kw)
    model = simulate_smooth_model(load_smooth_system(name), x0=x0, settings=SETTINGS, **kw)
    assert (bullet.engine, model.engine) == ("pybullet", "pinocchio")
    assert not bullet.diverged and not model.diverged and bullet.reason == model.reason == ""
    assert len(bullet.t_s) == len(model.t_s) == 2000
    assert np.array_equal(bullet.t_s, model.t_s) and bullet.t_s[-1] == pytest.approx(1.999)
    # upright and back: the pole is brought from 0.02 rad to 1.2–2.4 mrad, the cart swings 4–6.4 cm
    assert np.abs(model.x[-1, 1]) < 3e-3 and 0.03 < np.abs(model.x[:, 0]).max() < 0.08
    # measured: ≤ 1.5e-4 m, 3e-5 rad, 1.9e-4 m/s, 1.5e-4 rad/s; inputs ≤ 6.5e-4 N of ~0.6 N
    err = np.abs(bullet.x - model.x).max(axis=0)
    assert np.all(err < [2e-4, 4e-5, 2.5e-4, 2e-4]), err
    assert np.abs(bullet.u - model.u).max() < 1e-3
    assert bullet.u[0] == model.u[0] == pytest.approx(law(x0), rel=1e-12)


def test_the_engines_differ_by_pybullets_first_order_integration_error_only():
    """Halving the physics step halves the PyBullet–Pinocchio gap: it is the semi-implicit Euler
    step's error, not a difference in the bodies."""
    name, law, x0 = "cartpole_small", lqr_law("cartpole_small"), np.array([0.0, 0.02, 0.0, 0.0])
    gaps = []
    for substeps in (10, 20):
        settings = SmoothBulletSettings(duration_s=2.0, control_period_s=0.01, substeps=substeps,
                                        log_every=substeps)
        bullet = simulate_smooth_pybullet(name, law, x0, settings)
        model = simulate_smooth_model(load_smooth_system(name), law, x0, settings)
        gaps.append(np.abs(bullet.x - model.x).max())
    assert gaps[0] / gaps[1] == pytest.approx(2.0, rel=0.02)
    assert gaps[1] < 1e-4


def test_both_engines_see_an_unbalanced_pole_fall_at_the_same_time():
    x0 = np.array([0.0, 0.02, 0.0, 0.0])
    runs = [simulate_smooth_pybullet("cartpole_small", zero, x0, SETTINGS),
            simulate_smooth_model(load_smooth_system("cartpole_small"), zero, x0, SETTINGS)]
    for r in runs:
        assert r.diverged and r.reason.startswith("|theta| = 1.0") and "past 1.0 rad" in r.reason
        assert abs(r.x[-1, 1]) > 1.0 and np.isnan(r.u[-1])
    # linear: 0.02·cosh(λt) reaches 1 rad at arccosh(50)/5.55 = 0.83 s; measured 0.834 s
    assert 0.80 < runs[0].t_s[-1] < 0.87
    assert abs(runs[0].t_s[-1] - runs[1].t_s[-1]) <= 2 * SETTINGS.physics_step_s


def test_the_input_is_clipped_to_the_force_limit_and_the_clipped_value_is_logged():
    settings = SmoothBulletSettings(duration_s=0.05, control_period_s=0.01)
    push = lambda x: 100.0  # noqa: E731
    for r in (simulate_smooth_pybullet("two_mass_spring", push, np.zeros(4), settings),
              simulate_smooth_model(load_smooth_system("two_mass_spring"), push, np.zeros(4), settings)):
        assert np.all(r.u == 20.0) and not r.diverged
        # 20 N on 1 kg from rest: y2 ≈ ½·20·t² (springs barely loaded after 49 ms)
        assert r.x[-1, 1] == pytest.approx(0.5 * 20.0 * r.t_s[-1] ** 2, rel=0.02)


def test_the_two_mass_chain_in_pybullet_rings_at_the_linear_models_damped_frequencies():
    """Released from y1 = 0.01 m, the PyBullet motion is fitted by a linear map x⁺ = Φ x over one
    physics step (exact for a linear system); its eigenvalues, log(μ)/h, are the measured modes."""
    settings = SmoothBulletSettings(duration_s=10.0, control_period_s=0.01)
    r = simulate_smooth_pybullet("two_mass_spring", zero, np.array([0.01, 0.0, 0.0, 0.0]), settings)
    assert not r.diverged and len(r.t_s) == 10000
    assert np.abs(r.x[:, 0]).max() == pytest.approx(0.01, rel=1e-9)  # it starts there and decays
    phi = np.linalg.lstsq(r.x[:-1], r.x[1:], rcond=None)[0].T
    measured = np.log(np.linalg.eigvals(phi).astype(complex)) / settings.physics_step_s
    measured = sorted(measured[measured.imag > 0].imag)
    eig = np.linalg.eigvals(linearise(load_smooth_system("two_mass_spring"))[0])
    model = sorted(eig[eig.imag > 0].imag)
    assert measured == pytest.approx(model, rel=0.01)
    # measured: 2.42 and 5.84 rad/s, off the model's by < 0.1 %
    assert measured == pytest.approx([2.4201, 5.8370], rel=1e-3)
    # and the motion is the model's: the zero-input Pinocchio run stays within 1e-4 m, m/s over 10 s
    # (measured 5.5e-5 against a 0.01 m, 0.05 m/s motion: semi-implicit Euler's O(h) drift)
    model_run = simulate_smooth_model(load_smooth_system("two_mass_spring"), zero,
                                      np.array([0.01, 0.0, 0.0, 0.0]), settings)
    assert np.abs(r.x - model_run.x).max() < 1e-4


def test_bad_settings_and_a_bad_start_are_refused_by_name():
    with pytest.raises(ValueError, match=r"SmoothBulletSettings.substeps = 0: must be an integer ≥ 1"):
        SmoothBulletSettings(duration_s=1.0, control_period_s=0.01, substeps=0)
    with pytest.raises(ValueError, match=r"SmoothBulletSettings.control_period_s = -0.01: must be > 0 s"):
        SmoothBulletSettings(duration_s=1.0, control_period_s=-0.01)
    assert SETTINGS.physics_step_s == pytest.approx(1e-3) and SETTINGS.control_steps == 200
    with pytest.raises(ValueError, match=r"x0 for 'cartpole_small' has shape \(2,\), expected \(4,\)"):
        simulate_smooth_pybullet("cartpole_small", zero, np.zeros(2), SETTINGS)
