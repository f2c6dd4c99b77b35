"""Physics of the touchdown impact map, checked with Pinocchio quantities computed here.

The foot velocities use Pinocchio's frame Jacobians (LOCAL_WORLD_ALIGNED, rows x and z) and the
angular momentum Pinocchio's centroidal momentum, not the closed forms the impact module uses.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.robots import impact as impact_map
from pipeline.robots import stance
from pipeline.robots.model import LEFT, RIGHT, load_robot

SIDES = pytest.mark.parametrize("old", [RIGHT, LEFT], ids=["right_to_left", "left_to_right"])
ROBOTS = pytest.mark.parametrize("name", ["tapdance_small", "tapdance_large", "human_2link"])


def foot_velocity(robot, data, side, q, v):
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    jac = pin.getFrameJacobian(robot.model, data, robot.foot_frame[side], pin.LOCAL_WORLD_ALIGNED)
    return jac[[0, 2], :] @ v


def foot_position(robot, data, side, q):
    pin.framesForwardKinematics(robot.model, data, q)
    p = data.oMf[robot.foot_frame[side]].translation
    return np.array([p[0], p[2]])


def angular_momentum_about(robot, data, q, v, point_xz):
    """y-component of the angular momentum about a world point (x, z) [kg·m²/s]."""
    pin.computeCentroidalMomentum(robot.model, data, q, v)
    com = np.array(data.com[0])
    lin, ang = np.array(data.hg.linear), np.array(data.hg.angular)
    r = com - np.array([point_xz[0], 0.0, point_xz[1]])
    return float(ang[1] + np.cross(r, lin)[1])


def kinetic_energy(robot, data, q, v):
    pin.crba(robot.model, data, q)
    return 0.5 * float(v @ stance.symmetric_mass(data) @ v)


def seeded_states(seed, count=100):
    rng = np.random.default_rng(seed)
    return zip(rng.uniform(-0.5, 0.5, (count, 2)), rng.uniform(-3, 3, (count, 2)))


def touchdown_states(old, seed, count=50):
    """θ1 = 0 (both feet on the floor), θ̇1 falling onto the other foot, head anywhere moderate."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (np.array([0.0, rng.uniform(-0.5, 0.5)]),
               np.array([-old * rng.uniform(0.01, 3.0), rng.uniform(-3.0, 3.0)]))


@ROBOTS
@SIDES
def test_post_impact_velocity_leaves_the_new_foot_at_rest(name, old):
    robot = load_robot(name)
    data = robot.new_data()
    worst = 0.0
    for th, thd in seeded_states(1 + old):
        q, v_minus, _ = stance.pinned_state(robot, old, th, thd)
        imp = impact_map.impact(robot, data, old, th, thd)
        # before: the old foot was the pivot; after: the new foot is
        assert np.max(np.abs(foot_velocity(robot, data, old, q, v_minus))) <= 1e-12
        worst = max(worst, float(np.max(np.abs(foot_velocity(robot, data, -old, q, imp.v_plus)))))
        # the minimal velocity is the post-impact tilt and head rates
        np.testing.assert_array_equal(imp.theta_dot_plus, imp.v_plus[2:4])
        np.testing.assert_allclose(imp.old_foot_velocity, foot_velocity(robot, data, old, q, imp.v_plus),
                                   atol=1e-12)
    assert worst <= 1e-12


@ROBOTS
@SIDES
def test_impact_conserves_angular_momentum_about_the_new_contact_point(name, old):
    robot = load_robot(name)
    data = robot.new_data()
    worst, size, about_old = 0.0, 0.0, 0.0
    for th, thd in seeded_states(11 + old):
        q, v_minus, _ = stance.pinned_state(robot, old, th, thd)
        imp = impact_map.impact(robot, data, old, th, thd)
        p = foot_position(robot, data, -old, q)
        before = angular_momentum_about(robot, data, q, v_minus, p)
        after = angular_momentum_about(robot, data, q, imp.v_plus, p)
        worst, size = max(worst, abs(after - before)), max(size, abs(before))
        # about the old contact point the new foot's impulse has a moment: not conserved there
        p_old = foot_position(robot, data, old, q)
        about_old = max(about_old, abs(angular_momentum_about(robot, data, q, imp.v_plus, p_old)
                                       - angular_momentum_about(robot, data, q, v_minus, p_old)))
    assert worst <= 1e-12 * max(1.0, size)
    assert about_old > 1e-3 * size


@ROBOTS
@SIDES
def test_impact_linear_momentum_changes_by_the_impulse(name, old):
    robot = load_robot(name)
    data = robot.new_data()
    mass = sum(i.mass for i in robot.model.inertias)
    for th, thd in seeded_states(21 + old, 30):
        q, v_minus, _ = stance.pinned_state(robot, old, th, thd)
        imp = impact_map.impact(robot, data, old, th, thd)
        pin.centerOfMass(robot.model, data, q, v_minus)
        vc_minus = np.array(data.vcom[0])
        pin.centerOfMass(robot.model, data, q, imp.v_plus)
        vc_plus = np.array(data.vcom[0])
        np.testing.assert_allclose(mass * (vc_plus - vc_minus)[[0, 2]], imp.impulse_ns,
                                   rtol=1e-10, atol=1e-12)


@ROBOTS
@SIDES
def test_kinetic_energy_never_increases_and_the_loss_is_the_relative_velocity_energy(name, old):
    robot = load_robot(name)
    data = robot.new_data()
    worst_gain, worst_identity = -np.inf, 0.0
    for th, thd in list(seeded_states(31 + old)) + list(touchdown_states(old, 41 + old)):
        q, v_minus, _ = stance.pinned_state(robot, old, th, thd)
        imp = impact_map.impact(robot, data, old, th, thd)
        t_minus = kinetic_energy(robot, data, q, v_minus)
        t_plus = kinetic_energy(robot, data, q, imp.v_plus)
        worst_gain = max(worst_gain, (t_plus - t_minus) / max(t_minus, 1e-300))
        # plastic impact: T⁻ − T⁺ = ½ (v⁻ − v⁺)ᵀ M (v⁻ − v⁺)
        loss = kinetic_energy(robot, data, q, v_minus - imp.v_plus)
        worst_identity = max(worst_identity, abs((t_minus - t_plus) - loss) / max(t_minus, 1e-300))
    assert worst_gain <= 1e-12
    assert worst_identity <= 1e-10


@ROBOTS
@SIDES
def test_old_foot_lifts_and_new_foot_is_pushed_up_at_rocking_touchdowns(name, old):
    robot = load_robot(name)
    data = robot.new_data()
    lift, push = np.inf, np.inf
    for th, thd in touchdown_states(old, 51 + old):
        imp = impact_map.impact(robot, data, old, th, thd)
        lift, push = min(lift, imp.old_foot_velocity[1]), min(push, imp.impulse_ns[1])
    assert lift >= 0.0
    assert push > 0.0


@SIDES
def test_typical_rocking_touchdown_transfers_the_rate_and_lifts_the_old_foot(old):
    """θ1 = 0, θ̇1 = ∓0.4 rad/s (the human's rocking scale: 0.077 rad · 2π/1.27 s), head still."""
    robot = load_robot("tapdance_small")
    data = robot.new_data()
    th, thd = np.zeros(2), np.array([-old * 0.4, 0.0])
    imp = impact_map.impact(robot, data, old, th, thd)
    q, _, _ = stance.pinned_state(robot, old, th, thd)
    old_vel = foot_velocity(robot, data, old, q, imp.v_plus)
    assert old_vel[1] > 0.0
    # the tilt keeps its direction but slows: the impulse at the new foot opposes the fall
    assert 0.0 < imp.theta_dot_plus[0] / thd[0] < 1.0
    assert imp.impulse_ns[1] > 0.0
