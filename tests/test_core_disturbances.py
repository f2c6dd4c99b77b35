"""Pushes and model errors in any robot description's PyBullet world, and the bisection of the
largest recovered push (``pipeline.sim.core_disturbances``, ``pipeline.sim.core_pushes``)."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pipeline.sim.core_disturbances import (CoreModelError, CorePush, PushHook, apply_model_error,
                                            core_model_errors, push_time_s, world_mass)
from pipeline.sim.core_pushes import (CorePushTask, FieldTrial, ModelErrorTask, bisect_impulse,
                                      run_core_push_search, run_model_error, run_unpushed)
from pipeline.sim.multibody_bullet import BulletWorld, WorldSettings, simulate


def _com_vx(mb, q, v) -> float:
    data = mb.new_data()
    pin.centerOfMass(mb.model, data, q, v)
    return float(data.vcom[0][0])


@pytest.mark.parametrize("robot, link", [("tapdance_small", ""), ("biped7", ""), ("tapdance_small", "head")])
def test_an_impulse_in_the_air_changes_the_centre_of_mass_velocity_by_j_over_m(robot, link):
    """1 m above the floor, motors off: the x momentum changes only on the push's step, by J: to
    1e-6 of it on the base link; a push on the head sets it spinning about its joint, and PyBullet's
    explicit velocity terms then keep the momentum to 1e-4 of it (measured 3e-5 on the push's
    step, 6e-5 over the next 10 ms)."""
    j = 0.3
    with BulletWorld(robot) as world:
        mb = world.multibody
        q = world.rest_configuration()
        q[mb.base_index[1]] += 1.0
        hook = PushHook(CorePush(j, 0.01, link))
        run = simulate(world, lambda t, q, v: np.zeros(mb.nu), q, np.zeros(mb.nv), 0.02,
                       before_step=hook)
        mass = pin.computeTotalMass(mb.model)
    assert hook.applied_time_s == pytest.approx(0.01)
    vx = np.array([_com_vx(mb, run.q[k], run.v[k]) for k in range(len(run.t_s))])
    before, after = vx[run.t_s <= 0.01], vx[run.t_s > 0.01]
    assert np.abs(before).max() < 1e-12
    assert after == pytest.approx(np.full(after.shape, j / mass), rel=1e-4 if link else 1e-6)


def test_a_push_waits_for_its_time_and_acts_once():
    assert push_time_s(3, 0.25, 1.2) == pytest.approx(3.9)
    with pytest.raises(ValueError):
        push_time_s(3, 1.0, 1.2)
    with BulletWorld("tapdance_small") as world:
        mb = world.multibody
        q = world.rest_configuration()
        q[mb.base_index[1]] += 1.0
        hook = PushHook(CorePush(-0.33, 0.0101))
        run = simulate(world, lambda t, q, v: np.zeros(mb.nu), q, np.zeros(mb.nv), 0.03, before_step=hook)
    assert hook.applied_time_s == pytest.approx(0.0105)   # the first 0.5 ms step at or after it
    assert _com_vx(mb, run.q[-1], run.v[-1]) == pytest.approx(-0.1, rel=1e-6)   # −0.33 N·s / 3.3 kg


def test_mass_errors_scale_the_total_mass_and_the_base_link_alone_moves_it():
    with BulletWorld("biped7") as world:
        m0 = world_mass(world)
        base = world.base_link
        import pybullet as p
        m_base, inertia = (lambda i: (i[0], np.array(i[2])))(p.getDynamicsInfo(world.body, base,
                                                                               physicsClientId=world.client))
        apply_model_error(world, CoreModelError(mass_scale=1.1))
        assert world_mass(world) == pytest.approx(1.1 * m0, rel=1e-12)
        info = p.getDynamicsInfo(world.body, base, physicsClientId=world.client)
        assert np.array(info[2]) == pytest.approx(1.1 * inertia, rel=1e-12)
    with BulletWorld("biped7") as world:
        apply_model_error(world, CoreModelError(base_mass_scale=0.9))
        assert world_mass(world) == pytest.approx(m0 - 0.1 * m_base, rel=1e-12)
    assert m0 == pytest.approx(3.5) and m_base < m0


def test_friction_errors_scale_every_contact_and_keep_rollers_frictionless():
    settings = WorldSettings(contact_kinds={"left_heel": "roller", "right_heel": "roller"})
    with BulletWorld("biped7", settings) as world:
        apply_model_error(world, CoreModelError(friction_scale=0.7))
        mu = {c: world.lateral_friction(c) for c in world.contact_link}
        floor = world.floor_friction
    assert mu["left_heel"] == 0.0 and mu["right_heel"] == 0.0
    assert mu["left_toe"] == pytest.approx(0.8 * 0.7) and mu["right_toe"] == pytest.approx(0.56)
    assert floor == 1.0


def test_the_six_model_errors():
    labels = [e.label for e in core_model_errors(0.1, 0.3)]
    assert labels == ["masses ×0.9", "masses ×1.1", "base link ×0.9", "base link ×1.1",
                      "friction ×0.7", "friction ×1.3"]


@pytest.mark.parametrize("threshold", [0.0, 0.0312, 0.3137, 0.49])
def test_the_bisection_brackets_a_threshold_to_max_over_two_to_the_iterations(threshold):
    b = bisect_impulse(lambda j: (j <= threshold, f"{j} > {threshold}"), 0.5, 6)
    assert b.largest_recovered <= threshold < b.smallest_failed
    assert b.smallest_failed - b.largest_recovered == pytest.approx(0.5 / 64)
    assert b.trials.shape == (7, 2) and b.trials[0, 0] == 0.5 and b.trials[0, 1] == 0.0
    assert b.reason == f"{b.smallest_failed} > {threshold}"


def test_a_bisection_whose_largest_push_is_recovered_stops_there():
    b = bisect_impulse(lambda j: (True, ""), 0.5, 6)
    assert b.largest_recovered == 0.5 and math.isnan(b.smallest_failed) and b.trials.shape == (1, 2)


class _HoldHead:
    """u = −5 θ_head − 0.2 θ̇_head [N·m]: the tap dancer standing on both feet (a field of q, v)."""

    def __init__(self, index: int):
        self.index = index

    def __call__(self, q, v):
        return np.array([-5.0 * q[self.index] - 0.2 * v[self.index]])


def _standing_trial() -> FieldTrial:
    with BulletWorld("tapdance_small") as world:
        q0 = world.rest_configuration()
        head = world.multibody.index("head_joint")
    return FieldTrial("tapdance_small", _HoldHead(head), 0.01, q0, np.zeros(q0.size), 0.5, 0.0, None, 100)


def test_the_standing_tap_dancer_recovers_pushes_below_the_bracket_and_falls_above():
    """Measured: it stands through 0.8125 N·s at 0.375 s and falls over at 0.875 N·s."""
    r = run_core_push_search(CorePushTask(_standing_trial(), 1, 0.25, 2.0, 5, 1, 2))
    assert r.unpushed_cycles == 4                       # 4 periods run, counted by time
    assert r.largest_recovered_ns == pytest.approx(0.8125) and r.smallest_failed_ns == pytest.approx(0.875)
    assert "touched the floor" in r.fall_reason
    assert [tuple(t) for t in r.trials] == [(2.0, 0), (1.0, 0), (0.5, 1), (0.75, 1), (0.875, 0), (0.8125, 1)]


def test_a_shared_unpushed_run_gives_the_bisection_the_task_would_find_alone():
    trial = _standing_trial()
    unpushed = run_unpushed(trial, 1, 2)
    assert unpushed.cycles == 4 and not unpushed.run.fell
    alone = run_core_push_search(CorePushTask(trial, -1, 0.5, 2.0, 3, 1, 2))
    shared = run_core_push_search(CorePushTask(trial, -1, 0.5, 2.0, 3, 1, 2, unpushed=unpushed))
    assert np.array_equal(shared.trials, alone.trials) and shared.trials.shape[0] >= 2
    assert (shared.largest_recovered_ns, shared.fall_reason, shared.unpushed_cycles) == \
        (alone.largest_recovered_ns, alone.fall_reason, alone.unpushed_cycles)


def test_a_model_error_run_is_the_field_in_the_scaled_world():
    r = run_model_error(ModelErrorTask(_standing_trial(), CoreModelError(base_mass_scale=1.1), 4.0))
    assert r.label == "base link ×1.1" and not r.run.fell and r.cycles == 4


def test_the_mid_stance_phases_are_the_middles_of_the_phases_on_one_sticking_point():
    # the tap dancer's cycle as its motion has it: right stance over knots 0–100 (0.0098 … 0.643 s),
    # left stance 101–201, an impact between knots 100 and 101 at one instant; a third, double
    # support phase (both feet loaded) has no single point to stand on
    from types import SimpleNamespace

    from stages.validate_field import mid_stance_phases
    t = np.concatenate([np.linspace(0.0098, 0.643, 101), np.linspace(0.643, 1.2764, 101)])
    forces = np.zeros((202, 2, 2))
    forces[:101, 0, 1] = 30.0
    forces[101:, 1, 1] = 30.0
    motion = SimpleNamespace(robot="tapdance_small", t_s=t, period_s=1.2666, phase_start=np.array([0, 101]),
                             phase_end=np.array([100, 201]), contact_names=("right_foot", "left_foot"),
                             contact_forces_n=forces)
    phases = mid_stance_phases(motion)
    assert phases == pytest.approx([(0.5 * (0.643 + 0.0098) - 0.0098) / 1.2666,
                                    (0.5 * (0.643 + 1.2764) - 0.0098) / 1.2666], abs=1e-12)
    assert phases == pytest.approx([0.25, 0.75], abs=1e-3)
    forces[151, 0, 1] = 5.0                               # knot 151: the middle of 101 … 201
    assert len(mid_stance_phases(motion)) == 1            # the second phase's middle on both feet
