"""Claims about ``pipeline.dynamics.point_kinematics``: point positions, Jacobians and the Jacobians'
derivatives agree with finite differences on every robot's contact frames (seeded states), and the
batched RNEA agrees with Pinocchio's single calls."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.dynamics.eom import mass_matrix, mass_times_dq, rnea_batch
from pipeline.dynamics.point_kinematics import PointEvaluator
from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import family_names

STEP = 1e-6


def _states(robot, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -0.5)
    hi = np.where(np.isfinite(robot.upper), robot.upper, 0.5)
    return lo + (hi - lo) * (0.25 + 0.5 * rng.random((count, robot.nq)))


@pytest.mark.parametrize("name", family_names("legged"))
def test_jacobians_and_their_derivatives_match_finite_differences(name):
    robot = load_multibody(name)
    frames = tuple(robot.contact_frame.values())
    ev = PointEvaluator(robot, frames)
    Q = _states(robot, 5, seed=1)
    kin = ev.evaluate(Q)
    worst_J = worst_dJ = 0.0
    for j in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[j] = STEP
        plus, minus = ev.evaluate(Q + dq), ev.evaluate(Q - dq)
        worst_J = max(worst_J, np.max(np.abs((plus.p - minus.p) / (2 * STEP) - kin.J[..., j])))
        worst_dJ = max(worst_dJ, np.max(np.abs((plus.J - minus.J) / (2 * STEP) - kin.dJ[..., j])))
    assert worst_J < 1e-8
    assert worst_dJ < 1e-7


def test_the_jacobian_is_pinocchios_frame_jacobian_in_world_aligned_axes():
    robot = load_multibody("tapdance_small")
    fid = robot.contact_frame["right_foot"]
    q = _states(robot, 1, seed=2)[0]
    kin = PointEvaluator(robot, (fid,)).evaluate(q[None])
    data = robot.new_data()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    J = pin.getFrameJacobian(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    np.testing.assert_allclose(kin.J[0, 0], J, atol=1e-14)
    np.testing.assert_allclose(kin.p[0, 0], data.oMf[fid].translation, atol=1e-15)


def test_batched_rnea_and_the_impact_mass_derivative_agree_with_pinocchio():
    robot = load_multibody("tapdance_small")
    rng = np.random.default_rng(3)
    Q, V, A = _states(robot, 4, 3), rng.normal(size=(4, robot.nv)), rng.normal(size=(4, robot.nv))
    data = robot.new_data()
    batch = rnea_batch(robot, data, Q, V, A)
    for k in range(4):
        np.testing.assert_allclose(batch.tau[k], pin.rnea(robot.model, robot.new_data(), Q[k], V[k], A[k]),
                                   atol=1e-12)
        np.testing.assert_allclose(batch.M[k], mass_matrix(robot, robot.new_data(), Q[k]), atol=1e-12)
    w = rng.normal(size=robot.nv)
    fd = np.column_stack([(mass_matrix(robot, data, Q[0] + STEP * e) @ w
                           - mass_matrix(robot, data, Q[0] - STEP * e) @ w) / (2 * STEP)
                          for e in np.eye(robot.nv)])
    np.testing.assert_allclose(mass_times_dq(robot, data, Q[0], w), fd, atol=1e-8)
