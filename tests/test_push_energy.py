"""What a push gives a body standing on one point, against its tipping barrier
(``pipeline.sim.push_energy``)."""
from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

from pipeline.dynamics.mode_rows import ModeRows
from pipeline.robots.multibody import load_multibody
from pipeline.sim.push_energy import (GRAVITY_M_S2, PushEnergy, base_body_joint, kinetic_energy_added_j, push_energy,
                                      push_point_jacobian, standing_contact, tipping_barrier_j)

Q = np.array([0.004, 0.19, 0.06, 0.25])            # x, z, tilt, head: leaning over the right foot
V = np.array([0.01, -0.02, 0.3, -0.8])
NAMES = ("right_foot", "left_foot")
SCHEDULE = SimpleNamespace(modes=(SimpleNamespace(name="right stance", contacts=("right_foot",), kinds=("point",)),
                                  SimpleNamespace(name="flight", contacts=(), kinds=())))


@pytest.fixture(scope="module")
def mb():
    return load_multibody("tapdance_small")


def test_the_push_point_is_the_base_bodys_centre_of_mass(mb):
    # against a frame placed at the body's centre of mass: the same world-aligned Jacobian
    model = mb.model.copy()
    j = base_body_joint(mb)
    f = model.addFrame(pin.Frame("com", j, 0, pin.SE3(np.eye(3), model.inertias[j].lever), pin.FrameType.OP_FRAME))
    data = model.createData()
    pin.computeJointJacobians(model, data, Q)
    pin.updateFramePlacements(model, data)
    expected = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3]
    assert np.abs(push_point_jacobian(mb, mb.new_data(), Q) - expected).max() <= 1e-12


def test_in_the_air_a_push_changes_the_x_momentum_by_its_impulse(mb):
    rows = ModeRows(mb, NAMES, SCHEDULE.modes)
    data = mb.new_data()
    mass = pin.computeTotalMass(mb.model)
    for impulse in (0.05, -0.2):
        added = kinetic_energy_added_j(mb, rows, 1, Q, V, impulse)
        M = pin.crba(mb.model, data, Q)
        Jp = push_point_jacobian(mb, data, Q)
        v_plus = V + np.linalg.solve(M, Jp.T @ np.array([impulse, 0.0, 0.0]))
        pin.centerOfMass(mb.model, data, Q, V)
        before = mass * float(data.vcom[0][0])
        pin.centerOfMass(mb.model, data, Q, v_plus)
        assert mass * float(data.vcom[0][0]) - before == pytest.approx(impulse, rel=1e-12)
        assert added == pytest.approx(0.5 * v_plus @ M @ v_plus - 0.5 * V @ M @ V, rel=1e-12)


def test_on_the_stance_foot_the_push_leaves_it_at_rest_and_grows_with_the_impulse(mb):
    rows = ModeRows(mb, NAMES, SCHEDULE.modes)
    e = push_energy(mb, "right_foot", Q, rows.project(Q, V, 0), [0.05, 0.1, 0.2, 0.4], knot=7)
    assert e.contact == "right_foot" and e.knot == 7 and e.outward == 1.0      # the foot is at +x of the CoM
    assert e.added_mj(0.2) == e.added_outward_mj[2] and e.added_mj(-0.1) == e.added_inward_mj[1]
    assert np.all(np.diff(e.added_outward_mj) > 0.0)
    # ΔT = a P + b P² (v⁺ is linear in P): the even part, outward plus inward, is 2 b P²
    even = e.added_outward_mj + e.added_inward_mj
    assert np.allclose(even / e.impulses_ns ** 2, even[0] / 0.05 ** 2, rtol=1e-9) and even[0] > 0.0
    # the foot held: the pushed velocity has no component along the stance rows
    v0 = rows.project(Q, V, 0)
    data = mb.new_data()
    Jp = push_point_jacobian(mb, data, Q)
    v_plus = rows.project(Q, v0 + np.linalg.solve(pin.crba(mb.model, data, Q), Jp.T @ [0.2, 0.0, 0.0]), 0)
    J, _ = rows.rows(Q, v_plus, 0, velocity_terms=False)
    assert np.abs(J @ v_plus).max() <= 1e-12
    # the reach: the smallest impulse that leaves more kinetic energy than the barrier (the orbit's
    # mid-stance figures, benchmarks/push_energy.py)
    table = PushEnergy(50, "right_foot", 0.501, 3.26, 1.0, np.array([0.1, 0.133, 0.2]),
                       np.array([2.29, 3.69, 7.52]), np.array([0.65, 1.51, 4.24]))
    assert table.outward_reach_ns() == 0.133
    assert np.isnan(replace(table, barrier_mj=10.0).outward_reach_ns())


def test_the_barrier_is_zero_with_the_centre_of_mass_over_the_point_and_the_rigid_lift_otherwise(mb):
    data = mb.new_data()
    frame = mb.contact_frame["right_foot"]
    barrier, outward = tipping_barrier_j(mb, Q, frame)
    c = pin.centerOfMass(mb.model, data, Q)
    pin.framesForwardKinematics(mb.model, data, Q)
    p = data.oMf[frame].translation
    lift = np.hypot(c[0] - p[0], c[2] - p[2]) - (c[2] - p[2])
    assert barrier == pytest.approx(pin.computeTotalMass(mb.model) * GRAVITY_M_S2 * lift, rel=1e-12)
    assert barrier > 0.0 and outward == (1.0 if p[0] > c[0] else -1.0)
    # tilt the base until the centre of mass is over the foot: no barrier left
    def offset(tilt):
        q = Q.copy()
        q[2] = tilt
        c = pin.centerOfMass(mb.model, data, q)
        pin.framesForwardKinematics(mb.model, data, q)
        return float(c[0] - data.oMf[frame].translation[0])

    q = Q.copy()
    q[2] = brentq(offset, -0.6, 0.6, xtol=1e-14)
    assert tipping_barrier_j(mb, q, frame)[0] <= 1e-9


def test_only_one_sticking_point_has_a_barrier(mb):
    assert standing_contact(mb, ("left_foot",)) == "left_foot"
    assert standing_contact(mb, NAMES) is None and standing_contact(mb, ()) is None
    biped = load_multibody("biped7_moonwalk")     # its heels are rollers
    rollers = [c.name for c in biped.description.contacts if c.kind != "point"]
    assert rollers and standing_contact(biped, rollers[:1]) is None
    with pytest.raises(ValueError, match="needs a sticking point"):
        push_energy(biped, rollers[0], np.zeros(biped.nq), np.zeros(biped.nv), [0.1])


def test_a_push_search_reads_the_energy_off_the_unpushed_runs_state_at_the_push(mb):
    from pipeline.sim.core_pushes import push_state_energy
    t = np.array([0.0, 0.5, 1.0])
    q, v = np.tile(Q, (3, 1)), np.tile(V, (3, 1))
    q[1, 3] = 0.1                                       # the state at 0.5 s differs in its head
    one = np.array([[30.0, 0.0], [31.0, 0.0], [0.0, 0.0]])
    run = SimpleNamespace(t_s=t, q=q, v=v, contact_names=NAMES, normal_force_n=one)
    e = push_state_energy("tapdance_small", SimpleNamespace(run=run), 0.7, (0.1, float("nan"), -0.2))
    expected = push_energy(mb, "right_foot", q[1], v[1], [0.1, 0.2])
    assert e.contact == "right_foot" and np.array_equal(e.impulses_ns, [0.1, 0.2])
    assert np.array_equal(e.added_outward_mj, expected.added_outward_mj) and e.barrier_mj == expected.barrier_mj
    both = SimpleNamespace(run=replace_forces(run, np.full((3, 2), 20.0)))
    assert push_state_energy("tapdance_small", both, 0.7, (0.1,)) is None
    assert push_state_energy("tapdance_small", SimpleNamespace(run=run), 0.7, (0.0, float("nan"))) is None


def replace_forces(run, forces):
    return SimpleNamespace(**{**vars(run), "normal_force_n": forces})
