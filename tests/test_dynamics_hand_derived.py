"""The Pinocchio stance dynamics against a pivot model derived by hand, and against appendix B.

Hand derivation (minimal coordinates θ = (θ1, θ2), stance foot s = ±1 a fixed pivot at the origin,
world x to the body's right, z up; a rotation by φ about +y maps a point (x, z) of a link to
(cos φ x + sin φ z, −sin φ x + cos φ z)). With a = −s·w/2 (leg-frame x of the leg axis seen from
the pivot), c = cos θ1, s1 = sin θ1, φ = θ1 + θ2:

    leg CoM      r1 = (a c + l2 s1, −a s1 + l2 c)
    head joint   rj = (a c + l1 s1, −a s1 + l1 c)
    head CoM     r2 = rj + l3 (sin φ, cos φ)

    ∂r1/∂θ1 = u1 = (−a s1 + l2 c, −a c − l2 s1),       |u1|² = a² + l2²
    ∂r2/∂θ1 = uj + e, ∂r2/∂θ2 = e,  uj = (−a s1 + l1 c, −a c − l1 s1), e = l3 (cos φ, −sin φ)
    uj·e = l3 (l1 cos θ2 + a sin θ2) =: β(θ2)/m2

Kinetic energy ½ Σ m |ṙ|² + ½ I1 θ̇1² + ½ I2 φ̇² gives

    M11 = I1 + I2 + m1 (a² + l2²) + m2 (a² + l1² + l3²) + 2β,   M12 = I2 + m2 l3² + β,
    M22 = I2 + m2 l3²,      β = m2 l3 (l1 cos θ2 + a sin θ2),   β' = m2 l3 (a cos θ2 − l1 sin θ2)

M depends on θ2 only, so the Christoffel symbols give the velocity terms

    c1 = β' (2 θ̇1 θ̇2 + θ̇2²),     c2 = −β' θ̇1²

and V = g (m1 z1 + m2 z2) gives the gravity terms

    G1 = g [m1 (−a c − l2 s1) + m2 (−a c − l1 s1 − l3 sin φ)],   G2 = −g m2 l3 sin φ.

Equations: M θ̈ + c + G = (0, τ − D2 θ̇2). The floor force on the stance foot is Newton's law on
the whole body, λ = Σ m_i r̈_i − m_total g_vec with r̈1 = u1 θ̈1 − r1 θ̇1²,
r̈2 = uj θ̈1 − rj θ̇1² + e φ̈ − l3 (sin φ, cos φ) φ̇².

Appendix B of the thesis (seed text, B.1–B.33) writes the same model in other symbols: its l0,
θ0 are the distance and elevation angle of the leg CoM seen from the pivot, l1, θ̂1 those of the
head joint, l2 the head joint → head CoM distance (= our l3), and its x axis points to the body's
LEFT (x_thesis = −x_ours) in both stances. Its rows are not the Lagrangian rows: (B.9)/(B.27) is the
leg alone about the pivot (hence −τ and +D2 θ̇2), (B.10)/(B.28) the head about its joint; the
Lagrangian θ1 row is their sum. Re-deriving every one of B.1–B.33 from B.1–B.6 / B.19–B.24
reproduces the printed formulas except for one garble:

    (B.8), first line, prints  ÿ2 = l1 θ̇1 cos(θ̂1 + θ1) − l2 (θ̇1 + θ̇2) sin(θ1 + θ2) − …
    the derivative of (B.6) is ÿ2 = l1 θ̈1 cos(θ̂1 + θ1) − l2 (θ̈1 + θ̈2) sin(θ1 + θ2) − …
    (first derivatives where second derivatives belong; compare the left-stance (B.26)).

B.8 only feeds the derivation of (B.9)/(B.10), which are printed correctly, so the comparison
below uses (B.12)–(B.14), (B.17)–(B.18) for right stance and (B.30)–(B.33) for left stance as
printed, with D1 = 0 (the model has no pivot damping).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from pipeline.robots import stance
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.robots.registry import urdf_path
from pipeline.robots.tapdance_urdf import BODIES

GRAVITY = 9.81
ROBOTS = sorted(BODIES)
STATES = 100
TOL = 1e-9


class HandParams:
    """Masses, lengths and inertias of one body as its URDF file stores them (read with ElementTree,
    not with Pinocchio): the URDF writes 6 significant digits, which matters at 1e-9."""

    def __init__(self, name: str):
        root = ET.parse(urdf_path(name)).getroot()
        links = {l.get("name"): l for l in root.findall("link")}
        joints = {j.get("name"): j for j in root.findall("joint")}

        def inertial(link):
            node = links[link].find("inertial")
            com = [float(v) for v in node.find("origin").get("xyz").split()]
            assert com[0] == 0.0 and com[1] == 0.0
            return float(node.find("mass").get("value")), com[2], float(node.find("inertia").get("iyy"))

        self.m1, self.l2, self.I1 = inertial("leg")
        self.m2, self.l3, self.I2 = inertial("head")
        self.l1 = float(joints["head_joint"].find("origin").get("xyz").split()[2])
        self.D2 = float(joints["head_joint"].find("dynamics").get("damping"))
        right = [float(v) for v in joints["right_foot_fixed"].find("origin").get("xyz").split()]
        left = [float(v) for v in joints["left_foot_fixed"].find("origin").get("xyz").split()]
        assert right[1:] == [0.0, 0.0] and left[1:] == [0.0, 0.0] and right[0] == -left[0]
        self.w = right[0] - left[0]


def hand_kinematics(p: HandParams, side: int, th):
    a = -side * p.w / 2.0
    c, s1 = np.cos(th[0]), np.sin(th[0])
    phi = th[0] + th[1]
    r1 = np.array([a * c + p.l2 * s1, -a * s1 + p.l2 * c])
    rj = np.array([a * c + p.l1 * s1, -a * s1 + p.l1 * c])
    r2 = rj + p.l3 * np.array([np.sin(phi), np.cos(phi)])
    u1 = np.array([-a * s1 + p.l2 * c, -a * c - p.l2 * s1])
    uj = np.array([-a * s1 + p.l1 * c, -a * c - p.l1 * s1])
    e = p.l3 * np.array([np.cos(phi), -np.sin(phi)])
    return a, r1, rj, r2, u1, uj, e


def hand_forward(p: HandParams, side: int, th, thd, tau):
    """θ̈ and the floor force λ = (λ_x, λ_z) of the hand-derived Lagrangian model."""
    a, r1, rj, r2, u1, uj, e = hand_kinematics(p, side, th)
    phi = th[0] + th[1]
    beta = p.m2 * p.l3 * (p.l1 * np.cos(th[1]) + a * np.sin(th[1]))
    dbeta = p.m2 * p.l3 * (a * np.cos(th[1]) - p.l1 * np.sin(th[1]))
    m22 = p.I2 + p.m2 * p.l3 ** 2
    m11 = p.I1 + p.I2 + p.m1 * (a * a + p.l2 ** 2) + p.m2 * (a * a + p.l1 ** 2 + p.l3 ** 2) + 2 * beta
    m12 = m22 + beta
    M = np.array([[m11, m12], [m12, m22]])
    cor = np.array([dbeta * (2 * thd[0] * thd[1] + thd[1] ** 2), -dbeta * thd[0] ** 2])
    c, s1 = np.cos(th[0]), np.sin(th[0])
    grav = GRAVITY * np.array([
        p.m1 * (-a * c - p.l2 * s1) + p.m2 * (-a * c - p.l1 * s1 - p.l3 * np.sin(phi)),
        -p.m2 * p.l3 * np.sin(phi)])
    rhs = np.array([0.0, tau - p.D2 * thd[1]]) - cor - grav
    thdd = np.linalg.solve(M, rhs)
    phid, phidd = thd[0] + thd[1], thdd[0] + thdd[1]
    acc1 = u1 * thdd[0] - r1 * thd[0] ** 2
    acc2 = uj * thdd[0] - rj * thd[0] ** 2 + e * phidd - p.l3 * np.array([np.sin(phi), np.cos(phi)]) * phid ** 2
    lam = p.m1 * acc1 + p.m2 * acc2 + (p.m1 + p.m2) * np.array([0.0, GRAVITY])
    return thdd, lam, M


def thesis_appendix_b(p: HandParams, side: int, th, thd, tau):
    """θ̈ and N_y from (B.12)–(B.18) (right) or (B.30)–(B.33) (left), thesis symbols, D1 = 0."""
    l0, th0 = np.hypot(p.w / 2, p.l2), np.arctan2(p.l2, p.w / 2)
    L1, th1h = np.hypot(p.w / 2, p.l1), np.arctan2(p.l1, p.w / 2)
    L2 = p.l3
    m1, m2, g, D1, D2 = p.m1, p.m2, GRAVITY, 0.0, p.D2
    I1h, I2h = p.I1 + m1 * l0 ** 2 + m2 * L1 ** 2, p.I2 + m2 * L2 ** 2
    t1, t2 = th
    d1, d2 = thd
    k = m2 * L1 * L2
    if side == RIGHT:
        sn, cs = np.sin(t2 - th1h), np.cos(t2 - th1h)
        M = np.array([[I1h - k * sn, -k * sn], [I2h - k * sn, I2h]])                        # (B.13)
        C = np.array([-m1 * g * l0 * np.cos(th0 + t1) - m2 * g * L1 * np.cos(th1h + t1)
                      + k * (d1 + d2) ** 2 * cs - D1 * d1 + D2 * d2,
                      m2 * g * L2 * np.sin(t1 + t2) - k * d1 ** 2 * cs - D2 * d2])           # (B.14)
    else:
        sn, cs = np.sin(t2 + th1h), np.cos(t2 + th1h)
        M = np.array([[I1h + k * sn, k * sn], [I2h + k * sn, I2h]])                         # (B.30)
        C = np.array([m1 * g * l0 * np.cos(th0 - t1) + m2 * g * L1 * np.cos(th1h - t1)
                      - k * (d1 + d2) ** 2 * cs - D1 * d1 + D2 * d2,
                      m2 * g * L2 * np.sin(t1 + t2) + k * d1 ** 2 * cs - D2 * d2])           # (B.31)
    thdd = np.linalg.solve(M, C + np.array([-1.0, 1.0]) * tau)                              # (B.12)
    a1, a2 = thdd
    if side == RIGHT:
        y1dd = l0 * a1 * np.cos(th0 + t1) - l0 * d1 ** 2 * np.sin(th0 + t1)                  # (B.18)
        # (B.8) with the garble corrected (θ̈ in the first line)
        y2dd = (L1 * a1 * np.cos(th1h + t1) - L2 * (a1 + a2) * np.sin(t1 + t2)
                - L1 * d1 ** 2 * np.sin(th1h + t1) - L2 * (d1 + d2) ** 2 * np.cos(t1 + t2))
    else:
        y1dd = -l0 * a1 * np.cos(th0 - t1) - l0 * d1 ** 2 * np.sin(th0 - t1)                 # (B.33)
        y2dd = (-L1 * a1 * np.cos(th1h - t1) - L2 * (a1 + a2) * np.sin(t1 + t2)
                - L1 * d1 ** 2 * np.sin(th1h - t1) - L2 * (d1 + d2) ** 2 * np.cos(t1 + t2))  # (B.26)
    n_y = m1 * y1dd + m2 * y2dd + (m1 + m2) * g                                              # (B.17)
    return thdd, n_y


def seeded_states(seed: int, count: int = STATES):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-0.5, 0.5, (count, 2)), rng.uniform(-3.0, 3.0, (count, 2)),
            rng.uniform(-1.5, 1.5, count))


@pytest.mark.parametrize("name", ROBOTS)
def test_urdf_file_stores_the_body_parameters_and_the_model_conventions(name):
    p, b, robot = HandParams(name), BODIES[name], load_robot(name)
    for stored, given in ((p.m1, b.leg_mass_kg), (p.m2, b.head_mass_kg), (p.l1, b.leg_length_m),
                          (p.l2, b.leg_com_m), (p.l3, b.head_com_m), (p.w, b.foot_spacing_m),
                          (p.I1, b.leg_inertia_kgm2), (p.I2, b.head_inertia_kgm2),
                          (p.D2, b.head_damping_nms)):
        assert stored == pytest.approx(given, rel=1e-5, abs=1e-12)
    np.testing.assert_array_equal(robot.damping, [0.0, 0.0, 0.0, p.D2])
    np.testing.assert_array_equal(np.array(robot.model.gravity.linear), [0.0, 0.0, -GRAVITY])
    np.testing.assert_allclose(robot.foot_local[RIGHT], [p.w / 2, 0.0], atol=1e-15)
    np.testing.assert_allclose(robot.foot_local[LEFT], [-p.w / 2, 0.0], atol=1e-15)


@pytest.mark.parametrize("side", [RIGHT, LEFT], ids=["right", "left"])
@pytest.mark.parametrize("name", ROBOTS)
def test_pinocchio_forward_matches_hand_derived_pivot_model_on_100_seeded_states(name, side):
    robot, p = load_robot(name), HandParams(name)
    data = robot.new_data()
    ths, thds, taus = seeded_states(11 + side)
    worst_acc, worst_force, worst_res = 0.0, 0.0, 0.0
    for th, thd, tau in zip(ths, thds, taus):
        fwd = stance.forward(robot, data, side, th, thd, tau)
        thdd, lam, M = hand_forward(p, side, th, thd, tau)
        worst_acc = max(worst_acc, float(np.max(np.abs(fwd.theta_ddot - thdd))))
        # (b) the floor force is Newton's law on the total CoM: λ = m_total (a_com − g)
        worst_force = max(worst_force, float(np.max(np.abs(fwd.lam - lam))))
        # (c) the full residual (base rows included) vanishes at the forward solution
        e = stance.residual(robot, data, side, th, thd, fwd.theta_ddot, tau, fwd.lam).e
        e_plain = stance.residual(robot, data, side, th, thd, fwd.theta_ddot, tau, fwd.lam,
                                  jacobian=False)
        worst_res = max(worst_res, float(np.max(np.abs(e))), float(np.max(np.abs(e_plain))))
    assert worst_acc <= TOL, f"θ̈ error {worst_acc:.3e} rad/s²"
    assert worst_force <= TOL, f"λ error {worst_force:.3e} N"
    assert worst_res <= TOL, f"residual {worst_res:.3e}"


@pytest.mark.parametrize("side", [RIGHT, LEFT], ids=["right", "left"])
@pytest.mark.parametrize("name", ROBOTS)
def test_stance_inertia_psi_t_m_psi_equals_hand_derived_mass_matrix(name, side):
    robot, p = load_robot(name), HandParams(name)
    data = robot.new_data()
    ths, thds, taus = seeded_states(23 + side, 20)
    for th in ths:
        res = stance.residual(robot, data, side, th, np.zeros(2), np.zeros(2), 0.0, np.zeros(2))
        reduced = stance.psi(robot, side, th[0]).T @ res.d_theta_ddot   # Ψᵀ M Ψ
        _, _, M = hand_forward(p, side, th, np.zeros(2), 0.0)
        np.testing.assert_allclose(reduced, M, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("side", [RIGHT, LEFT], ids=["right", "left"])
@pytest.mark.parametrize("name", ROBOTS)
def test_thesis_appendix_b_equations_agree_with_hand_derived_model(name, side):
    p = HandParams(name)
    ths, thds, taus = seeded_states(37 + side)
    for th, thd, tau in zip(ths, thds, taus):
        thdd, lam, _ = hand_forward(p, side, th, thd, tau)
        thdd_b, n_y = thesis_appendix_b(p, side, th, thd, tau)
        np.testing.assert_allclose(thdd_b, thdd, rtol=1e-10, atol=1e-10)
        assert n_y == pytest.approx(lam[1], rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("side", [RIGHT, LEFT], ids=["right", "left"])
def test_pinocchio_forward_matches_thesis_appendix_b_for_tapdance_small(side):
    robot, p = load_robot("tapdance_small"), HandParams("tapdance_small")
    data = robot.new_data()
    ths, thds, taus = seeded_states(41 + side)
    worst = 0.0
    for th, thd, tau in zip(ths, thds, taus):
        fwd = stance.forward(robot, data, side, th, thd, tau)
        thdd_b, n_y = thesis_appendix_b(p, side, th, thd, tau)
        worst = max(worst, float(np.max(np.abs(fwd.theta_ddot - thdd_b))), abs(fwd.lam[1] - n_y))
    assert worst <= TOL


def test_upright_at_rest_the_stance_foot_carries_the_whole_weight():
    robot = load_robot("tapdance_small")
    b = robot.params
    fwd = stance.forward(robot, robot.new_data(), RIGHT, [0.0, 0.0], [0.0, 0.0], 0.0)
    # upright on the right foot, the CoM is w/2 to the pivot's left: the body tips left (θ̈1 < 0)
    assert fwd.theta_ddot[0] < 0.0
    assert fwd.lam[1] > 0.0
    # torque balance about the pivot at rest: (Ψᵀ M Ψ θ̈)_1 = m_total g w/2
    p = HandParams("tapdance_small")
    _, _, M = hand_forward(p, RIGHT, [0.0, 0.0], [0.0, 0.0], 0.0)
    assert (M @ fwd.theta_ddot)[0] == pytest.approx(-(b.leg_mass_kg + b.head_mass_kg) * GRAVITY * b.foot_spacing_m / 2,
                                                    rel=1e-12)
