"""Claims about the constrained forward dynamics of a contact mode (``pipeline.dynamics.constrained_forward``),
on the recorded walk's biped7 problem (N = 12) in every one of its five modes (heel and toe of
two feet, a heel alone, a flat foot held at its heel with the toe as a roller):

- the solution satisfies the equations of motion to round-off and holds the held rows at
  acceleration level up to the compliance (ε λ);
- its derivatives in q, v and u agree with central differences of the solution itself;
- a foot flat on two sticking points (four holds on three degrees of freedom) is solved: its
  force split is the minimum-norm one, and its accelerations are the three-hold mode's.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import recorded_walk
from pipeline.contact.kinds import X, Z
from pipeline.dynamics.constrained_forward import ConstrainedForward
from pipeline.optimise import hybrid_orbit
from pipeline.optimise.transcription import Layout

pytestmark = recorded_walk.needs_data


@pytest.fixture(scope="module")
def walk():
    experiment = recorded_walk.experiment()
    problem, x0 = recorded_walk.problem(experiment, recorded_walk.stride(experiment), samples=12)
    motion, _ = hybrid_orbit.unpack(problem, Layout(problem), x0)
    return problem, motion, ConstrainedForward(problem.robot, problem.frame_ids)


def _knot_of_each_mode(problem):
    g = problem.grid
    return [int(g.start[p]) + 1 for p in range(g.phases)]


def _state(problem, motion, k):
    return motion.q[k], motion.v[k], motion.u[k]


def test_the_solution_satisfies_the_equations_of_motion_and_the_holds(walk):
    problem, motion, fwd = walk
    robot = problem.robot
    data = robot.new_data()
    for k in _knot_of_each_mode(problem):
        T = problem.terms[problem.grid.phase[k]]
        q, v, u = _state(problem, motion, k)
        step = fwd(T.holds, T.forces, q, v, u, derivatives=False)
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        generalised = np.zeros(robot.nv)
        for f in T.forces:
            J = pin.getFrameJacobian(robot.model, data, problem.frame_ids[f.point], pin.LOCAL_WORLD_ALIGNED)
            generalised += J[f.axis] * float(f.coef @ step.lam)
        residual = (pin.rnea(robot.model, data, q, v, step.a) + robot.damping * v - robot.S @ u
                    - generalised)
        assert np.max(np.abs(residual)) < 1e-9
        pin.forwardKinematics(robot.model, data, q, v, step.a)
        pin.updateFramePlacements(robot.model, data)
        for h, lam in zip(T.holds, step.lam):
            acc = pin.getFrameClassicalAcceleration(robot.model, data, problem.frame_ids[h.a],
                                                    pin.LOCAL_WORLD_ALIGNED).linear[h.axis]
            if h.b >= 0:
                acc -= pin.getFrameClassicalAcceleration(robot.model, data, problem.frame_ids[h.b],
                                                         pin.LOCAL_WORLD_ALIGNED).linear[h.axis]
            assert abs(acc) <= fwd.compliance * np.max(np.abs(step.lam)) * len(T.holds) + 1e-9


def test_the_derivatives_are_those_of_the_solution(walk):
    problem, motion, fwd = walk
    h = 1e-6
    for k in _knot_of_each_mode(problem):
        T = problem.terms[problem.grid.phase[k]]
        q, v, u = _state(problem, motion, k)
        step = fwd(T.holds, T.forces, q, v, u)
        for which, x in enumerate((q, v, u)):
            numeric_a, numeric_l = np.zeros_like(step.da[which]), np.zeros_like(step.dlam[which])
            for i in range(x.size):
                args = [q.copy(), v.copy(), u.copy()]
                args[which][i] += h
                plus = fwd(T.holds, T.forces, *args, derivatives=False)
                args[which][i] -= 2 * h
                minus = fwd(T.holds, T.forces, *args, derivatives=False)
                numeric_a[:, i] = (plus.a - minus.a) / (2 * h)
                numeric_l[:, i] = (plus.lam - minus.lam) / (2 * h)
            scale_a = max(1.0, np.max(np.abs(numeric_a)))
            scale_l = max(1.0, np.max(np.abs(numeric_l)))
            assert np.max(np.abs(step.da[which] - numeric_a)) < 1e-5 * scale_a, (k, which)
            assert np.max(np.abs(step.dlam[which] - numeric_l)) < 1e-5 * scale_l, (k, which)


def test_a_foot_flat_on_two_sticking_points_shares_its_load_by_the_minimum_norm_split(walk):
    problem, motion, fwd = walk
    # heel and toe of the right foot both sticking: four holds on a rigid foot (the schedule
    # itself holds the toe as a roller, three holds); the forces are then not unique
    names = problem.robot.description.contact_names
    heel, toe = names.index("right_heel"), names.index("right_toe")
    holds = tuple(SimpleNamespace(a=p, b=-1, axis=axis) for p in (heel, toe) for axis in (X, Z))
    forces = tuple(SimpleNamespace(point=h.a, axis=h.axis, coef=np.eye(4)[i]) for i, h in enumerate(holds))
    k = int(problem.grid.start[2]) + 1                     # a knot of the right foot's flat phase
    q, v, u = _state(problem, motion, k)
    step = fwd(holds, forces, q, v, u, derivatives=False)
    robot, data = problem.robot, problem.robot.new_data()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    F = np.column_stack([pin.getFrameJacobian(robot.model, data, problem.frame_ids[f.point],
                                              pin.LOCAL_WORLD_ALIGNED)[f.axis] for f in forces])
    # the generalised force of the four forces has a one-dimensional null space: the internal
    # squeeze between heel and toe along the foot; the minimum-norm split has no part along it
    _, s, vt = np.linalg.svd(F)
    assert s[-1] < 1e-9 * s[0]
    squeeze = vt[-1]
    assert abs(float(squeeze @ step.lam)) < 1e-6 * np.linalg.norm(step.lam)
    # and it carries the body: the normal forces sum to what the three-hold mode gives
    T = problem.terms[2]
    rigid = fwd(T.holds, T.forces, q, v, u, derivatives=False)
    assert np.allclose(step.a, rigid.a, atol=1e-6)
