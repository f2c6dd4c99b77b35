"""Analytic derivatives of the dynamics against central finite differences on seeded states.

Central differences with step h have truncation error O(h²) and round-off O(ε|f|/h); with
h = 1e-5 ≈ ε^(1/3) both stay near 1e-10·|f| for these O(1–300) quantities (θ̈ reaches a few
hundred rad/s² at 3 rad/s on the small robot), so every tolerance is a small multiple of
√ε ≈ 1.5e-8 times the size of the quantity and of its derivative.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.robots import impact as impact_map
from pipeline.robots import stance
from pipeline.robots.model import LEFT, RIGHT, load_robot

H = 1e-5
SQRT_EPS = np.sqrt(np.finfo(float).eps)
SIDES = pytest.mark.parametrize("side", [RIGHT, LEFT], ids=["right", "left"])


def central(f, x, h=H):
    """Central-difference Jacobian of f at x (columns: the entries of x)."""
    x = np.asarray(x, dtype=float)
    cols = []
    for j in range(x.size):
        dx = np.zeros_like(x)
        dx[j] = h
        cols.append((np.asarray(f(x + dx)) - np.asarray(f(x - dx))) / (2 * h))
    return np.column_stack(cols)


def seeded(seed, count):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-0.5, 0.5, 2), rng.uniform(-3, 3, 2), rng.uniform(-20, 20, 2),
             float(rng.uniform(-1.5, 1.5)), rng.uniform(-5, 30, 2)) for _ in range(count)]


def assert_close_scaled(analytic, numeric, factor, what, value=0.0):
    """|analytic − numeric| ≤ factor·√ε·max(1, |derivative|, |value|) (value: the function's size)."""
    scale = max(1.0, float(np.max(np.abs(numeric))), float(np.max(np.abs(value))))
    err = float(np.max(np.abs(np.atleast_1d(analytic) - np.atleast_1d(numeric))))
    assert err <= factor * SQRT_EPS * scale, f"{what}: max error {err:.3e} (scale {scale:.3g})"
    return err / scale


@SIDES
def test_stance_residual_jacobian_blocks_match_central_differences(side):
    robot = load_robot("tapdance_small")
    data = robot.new_data()

    def e(th, thd, thdd, tau, lam):
        return stance.residual(robot, data, side, th, thd, thdd, tau, lam, jacobian=False)

    for th, thd, thdd, tau, lam in seeded(100 + side, 20):
        r = stance.residual(robot, data, side, th, thd, thdd, tau, lam)
        np.testing.assert_allclose(r.e, e(th, thd, thdd, tau, lam), rtol=0, atol=1e-12)
        blocks = {
            "d_theta": (r.d_theta, central(lambda z: e(z, thd, thdd, tau, lam), th)),
            "d_theta_dot": (r.d_theta_dot, central(lambda z: e(th, z, thdd, tau, lam), thd)),
            "d_theta_ddot": (r.d_theta_ddot, central(lambda z: e(th, thd, z, tau, lam), thdd)),
            "d_tau": (r.d_tau, central(lambda z: e(th, thd, thdd, z[0], lam), [tau])[:, 0]),
            "d_lambda": (r.d_lambda, central(lambda z: e(th, thd, thdd, tau, z), lam)),
        }
        for name, (analytic, numeric) in blocks.items():
            assert analytic.shape == numeric.shape, name
            assert_close_scaled(analytic, numeric, 10.0, name, value=r.e)


@SIDES
def test_stance_forward_derivatives_match_central_differences(side):
    robot = load_robot("tapdance_small")
    data = robot.new_data()

    def sol(th, thd, tau):
        f = stance.forward(robot, data, side, th, thd, tau)
        return np.concatenate([f.theta_ddot, f.lam])

    for th, thd, _, tau, _ in seeded(200 + side, 20):
        f = stance.forward(robot, data, side, th, thd, tau, derivatives=True)
        np.testing.assert_allclose(np.concatenate([f.theta_ddot, f.lam]), sol(th, thd, tau), atol=1e-13)
        value = sol(th, thd, tau)
        assert_close_scaled(f.d_theta, central(lambda z: sol(z, thd, tau), th), 10.0, "d_theta", value=value)
        assert_close_scaled(f.d_theta_dot, central(lambda z: sol(th, z, tau), thd), 10.0, "d_theta_dot",
                            value=value)
        assert_close_scaled(f.d_tau, central(lambda z: sol(th, thd, z[0]), [tau])[:, 0], 10.0, "d_tau", value=value)


@SIDES
def test_impact_map_derivatives_match_central_differences(side):
    robot = load_robot("tapdance_small")
    data = robot.new_data()

    def plus(th, thd):
        return impact_map.impact(robot, data, side, th, thd).theta_dot_plus

    for th, thd, _, _, _ in seeded(300 + side, 20):
        imp = impact_map.impact(robot, data, side, th, thd, derivatives=True)
        np.testing.assert_allclose(imp.theta_dot_plus, plus(th, thd), atol=1e-14)
        assert_close_scaled(imp.d_theta, central(lambda z: plus(z, thd), th), 10.0, "d_theta")
        assert_close_scaled(imp.d_theta_dot, central(lambda z: plus(th, z), thd), 10.0, "d_theta_dot")


@SIDES
def test_impact_map_derivatives_match_at_touchdown_states(side):
    """The orbit uses the impact map at θ1 = 0 with θ̇1 of the falling sign: check there too."""
    robot = load_robot("tapdance_small")
    data = robot.new_data()
    rng = np.random.default_rng(310 + side)
    for _ in range(10):
        th = np.array([0.0, rng.uniform(-0.3, 0.3)])
        thd = np.array([-side * rng.uniform(0.05, 1.0), rng.uniform(-1, 1)])
        imp = impact_map.impact(robot, data, side, th, thd, derivatives=True)
        f = lambda z_th, z_thd: impact_map.impact(robot, data, side, z_th, z_thd).theta_dot_plus
        assert_close_scaled(imp.d_theta, central(lambda z: f(z, thd), th), 10.0, "d_theta")
        assert_close_scaled(imp.d_theta_dot, central(lambda z: f(th, z), thd), 10.0, "d_theta_dot")


def manifold_state(model, rng):
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    return q, rng.uniform(-3, 3, model.nv), rng.uniform(-2, 2, model.nv)


def test_pinocchio_aba_derivatives_match_finite_differences_on_the_manifold():
    robot = load_robot("tapdance_small")
    model = robot.model
    data, fd_data = model.createData(), model.createData()
    rng = np.random.default_rng(400)
    pin.seed(400)
    for _ in range(20):
        q, v, tau = manifold_state(model, rng)
        ddq_dq, ddq_dv, minv = (np.array(m) for m in pin.computeABADerivatives(model, data, q, v, tau))
        aba = lambda qq, vv, tt: np.array(pin.aba(model, fd_data, qq, vv, tt))
        num_dq = np.column_stack([
            (aba(pin.integrate(model, q, H * e), v, tau) - aba(pin.integrate(model, q, -H * e), v, tau)) / (2 * H)
            for e in np.eye(model.nv)])
        num_dv = central(lambda z: aba(q, z, tau), v)
        num_dtau = central(lambda z: aba(q, v, z), tau)
        value = aba(q, v, tau)
        assert_close_scaled(ddq_dq, num_dq, 10.0, "ddq_dq", value=value)
        assert_close_scaled(ddq_dv, num_dv, 10.0, "ddq_dv", value=value)
        # Pinocchio may fill only the upper triangle of Minv: compare it symmetrised
        minv_full = np.triu(minv) + np.triu(minv, 1).T
        assert_close_scaled(minv_full, num_dtau, 10.0, "Minv", value=value)


def test_rnea_inverts_aba_to_1e_10_on_seeded_states():
    model = load_robot("tapdance_small").model
    data = model.createData()
    rng = np.random.default_rng(500)
    pin.seed(500)
    worst = 0.0
    for _ in range(100):
        q, v, tau = manifold_state(model, rng)
        a = pin.aba(model, data, q, v, tau)
        worst = max(worst, float(np.max(np.abs(pin.rnea(model, data, q, v, a) - tau))))
    assert worst <= 1e-10


def test_rnea_derivative_of_the_mass_term_matches_the_impact_helper():
    """∂(M(q) w)/∂q from the impact module's RNEA difference equals finite differences of M(q) w."""
    robot = load_robot("tapdance_small")
    model, data = robot.model, robot.new_data()
    rng = np.random.default_rng(600)
    for _ in range(10):
        q, w = rng.uniform(-0.5, 0.5, 4), rng.uniform(-3, 3, 4)

        def mw(z):
            pin.crba(model, data, z)
            return stance.symmetric_mass(data) @ w

        analytic = impact_map._mass_times_dq(robot, data, q, w)
        assert_close_scaled(analytic, central(mw, q), 10.0, "d(Mw)/dq")
