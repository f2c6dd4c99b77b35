"""The PyBullet world of a robot description (``pipeline.sim.multibody_bullet``) and the
phase-indexed tracking controller (``pipeline.sim.tracking``).

The tap-dance motion is built here: the stages import → reduce → contact_schedule → optimise of
``tapdance-small-quick`` run in a temporary cache (about 1.5 s).
"""
from __future__ import annotations

import shutil

import numpy as np
import pinocchio as pin
import pytest

from pipeline.robots.multibody import load_multibody
from pipeline.robots.registry import ROBOTS_DIR_ENV, description_path
from pipeline.sim.multibody_bullet import PHYSICS_STEP_S, BulletWorld, WorldSettings, simulate
from pipeline.sim.tracking import PDGains, PhaseReference, hold, track
from isolated_run import run_until

TAP_GAINS = PDGains(kp=5.0, kd=0.1)         # N·m/rad, N·m·s/rad on the head
BIPED_GAINS = PDGains(kp=20.0, kd=0.1)      # on the six joints of biped7


@pytest.fixture(scope="module")
def tap_motion(tmp_path_factory):
    """The optimised core motion of tapdance-small-quick, built in an empty cache."""
    root = tmp_path_factory.mktemp("tap")
    result = run_until(root)
    motion = result.output("optimise").optimised
    assert motion.robot == "tapdance_small" and motion.motor_torque_nm.shape == (len(motion.t_s), 1)
    return motion


def test_joints_are_mapped_by_name_and_a_state_round_trips_to_1e9():
    rng = np.random.default_rng(7)
    with BulletWorld("biped7") as world:
        mb = world.multibody
        # Pinocchio puts the left leg first, PyBullet the right: positions would mix the legs.
        assert mb.joint_names[3:6] == ("left_hip", "left_knee", "left_ankle")
        assert world.joint_index[3:6] == (8, 9, 10)
        lower = np.where(np.isfinite(mb.lower), mb.lower, -0.2)
        upper = np.where(np.isfinite(mb.upper), mb.upper, 0.2)
        q = rng.uniform(lower, upper)
        v = rng.uniform(-3.0, 3.0, mb.nv)
        world.set_state(q, v)
        q_back, v_back = world.state()
        assert np.abs(q_back - q).max() <= 1e-9 and np.abs(v_back - v).max() <= 1e-9
        data = mb.new_data()
        pin.framesForwardKinematics(mb.model, data, q)
        # ... and the contact links sit where Pinocchio puts the frames (measured: 1.1e-8 m).
        for name, frame in mb.contact_frame.items():
            gap = np.abs(world.link_position(world.contact_link[name]) - data.oMf[frame].translation)
            assert gap.max() <= 1e-7, (name, gap)


def test_the_planar_base_keeps_every_link_in_its_sagittal_plane():
    """A biped started pitching forward at 2 rad/s with its motors off tumbles for 0.4 s; no link
    leaves its y or turns about another axis than y."""
    with BulletWorld("biped7") as world:
        mb = world.multibody
        v0 = np.zeros(mb.nv)
        v0[mb.base_index[2]] = 2.0
        world.set_state(world.rest_configuration(), v0)
        links = range(-1, len(world.link_names) - 1)
        y0 = {k: world.link_position(k)[1] for k in links}
        for _ in range(int(0.4 / PHYSICS_STEP_S)):
            world.step(np.zeros(mb.nu))
        q, _ = world.state()
        assert np.abs(q[2:]).max() > 0.2                                  # it moved
        for k in links:
            assert abs(world.link_position(k)[1] - y0[k]) <= 1e-9
            x, _, z, _ = world.link_orientation(k)
            assert abs(x) <= 1e-9 and abs(z) <= 1e-9


def test_a_roller_has_no_lateral_friction_and_a_point_the_floors_mu():
    with BulletWorld("biped7", WorldSettings(contact_kinds={"left_heel": "roller",
                                                            "right_heel": "roller"})) as world:
        assert world.floor_friction == 1.0       # PyBullet multiplies the two coefficients
        assert world.lateral_friction("left_heel") == 0.0 == world.lateral_friction("right_heel")
        assert world.lateral_friction("left_toe") == pytest.approx(0.8, abs=1e-6)
        # Sliding forward at 0.5 m/s, a toe feels −μ N, a heel no tangential force at all.
        mb = world.multibody
        v0 = np.zeros(mb.nv)
        v0[mb.base_index[0]] = 0.5
        world.set_state(world.rest_configuration(), v0)
        ratios, heel = [], []
        while len(ratios) < 5:
            reading = world.contacts()
            toe, heels = mb.description.contact_names.index("left_toe"), [1, 3]
            if reading.normal_force_n[toe] > 1.0:
                ratios.append(reading.tangential_force_n[toe] / reading.normal_force_n[toe])
                heel.extend(abs(reading.tangential_force_n[i]) for i in heels)
            world.step(np.zeros(mb.nu))
        assert np.allclose(ratios, -0.8, atol=1e-3), ratios
        assert max(heel) <= 1e-9


def test_a_description_naming_a_roller_gives_that_link_zero_friction(tmp_path, monkeypatch):
    source = description_path("biped7")
    shutil.copy(source.with_suffix(".urdf"), tmp_path / "biped7.urdf")
    text = source.read_text(encoding="utf-8").replace(
        'frame = "right_heel"\nkind = "point"', 'frame = "right_heel"\nkind = "roller"')
    (tmp_path / "biped7_roller.toml").write_text(text, encoding="utf-8")
    monkeypatch.setenv(ROBOTS_DIR_ENV, str(tmp_path))
    with BulletWorld(load_multibody("biped7_roller")) as world:
        assert world.contact_kinds["right_heel"] == "roller"
        assert world.lateral_friction("right_heel") == 0.0
        assert world.lateral_friction("left_heel") == pytest.approx(0.8, abs=1e-6)


def test_motor_commands_are_clipped_at_the_descriptions_limit():
    with BulletWorld("tapdance_small") as world:
        q0 = world.rest_configuration()
        run = simulate(world, lambda t, q, v: np.array([100.0]), q0, np.zeros(4), 0.01)
    assert np.nanmax(np.abs(run.u)) == 1.5


def test_a_world_reused_after_a_fall_runs_as_a_fresh_one(tap_motion):
    """Placing the robot detects its contacts there: before, the first sample of a run in a world
    whose last run fell read the fall's contacts, and the run "fell" at t = 0 (measured: a run
    from the first knot after a fall, "link leg touched the floor" at 0.0 s)."""
    q0, v0 = np.asarray(tap_motion.q[0], float), np.asarray(tap_motion.v[0], float)
    hold_head = hold(q0, (3,), TAP_GAINS)
    with BulletWorld("tapdance_small") as fresh:
        first = simulate(fresh, hold_head, q0, v0, 0.3)
    with BulletWorld("tapdance_small") as world:
        tipped = q0 + np.array([0.0, 0.0, 0.3, 0.0])            # tilted 0.3 rad: the leg on the floor
        fallen = simulate(world, lambda t, q, v: np.zeros(1), tipped, np.zeros(4), 2.0)
        # placed with the leg in the floor, it is a fall at once (before, one step later)
        assert fallen.fall_reason == "link leg touched the floor" and fallen.fall_time_s == 0.0
        again = simulate(world, hold_head, q0, v0, 0.3)
    assert again.fell == first.fell and again.duration_s == first.duration_s == pytest.approx(0.3)
    assert np.array_equal(again.q, first.q) and np.array_equal(again.v, first.v)


def test_one_step_in_the_air_is_pinocchios_dynamics_with_the_descriptions_damping():
    """Off the floor, PyBullet's step v1 = v0 + dt·a agrees with Pinocchio's ABA under
    τ = S u − D v (the head's D = 0.005 N·m·s/rad), and not without the damping."""
    with BulletWorld("tapdance_small") as world:
        mb, dt = world.multibody, world.settings.physics_step_s
        q0 = world.rest_configuration() + np.array([0.0, 1.0, 0.1, -0.2])   # 1 m up
        v0 = np.array([0.1, 0.2, 0.5, 2.0])
        u = np.array([0.3])
        world.set_state(q0, v0)
        world.step(u, v0)
        _, v1 = world.state()
    data = mb.new_data()
    damped = v0 + dt * pin.aba(mb.model, data, q0, v0, mb.S @ u - mb.damping * v0)
    undamped = v0 + dt * pin.aba(mb.model, data, q0, v0, mb.S @ u)
    assert np.abs(v1 - damped).max() <= 1e-9
    assert np.abs(v1 - undamped).max() >= 1e-3


def test_falls_name_their_reason():
    with BulletWorld("tapdance_small", WorldSettings(pitch_limit_rad=0.05)) as world:
        q0 = world.rest_configuration()
        v0 = np.array([0.0, 0.0, 1.0, 0.0])
        tilted = simulate(world, lambda t, q, v: np.zeros(1), q0, v0, 1.0)
        bad = simulate(world, lambda t, q, v: np.array([np.nan]), q0, v0, 1.0)
    assert tilted.fell and tilted.fall_reason.startswith("base pitch |tilt| = ")
    assert 0.0 < tilted.fall_time_s < 0.2
    assert bad.fell and bad.fall_time_s == 0.0 and "controller returned" in bad.fall_reason


def test_the_reference_reproduces_the_knots_and_holds_the_pre_impact_knot_in_its_phase(tap_motion):
    ref = PhaseReference(tap_motion)
    for k in (0, 37, 101, 150):
        q, v, u = ref.at(tap_motion.t_s[k] - tap_motion.t_s[0])
        assert np.abs(q - tap_motion.q[k]).max() <= 1e-12 and np.abs(v - tap_motion.v[k]).max() <= 1e-12
        assert np.abs(u - tap_motion.motor_torque_nm[k]).max() <= 1e-12
    end = tap_motion.phase_end[0]
    switch = tap_motion.t_s[end] - tap_motion.t_s[0]
    assert np.abs(ref.at(switch, phase=0)[1] - tap_motion.v[end]).max() <= 1e-12    # pre-impact
    assert np.abs(ref.at(switch)[1] - tap_motion.v[end + 1]).max() <= 1e-12         # post-impact


def test_the_tap_dancer_tracked_completes_six_cycles_rocking_and_falls_at_zero_torque(tap_motion):
    with BulletWorld("tapdance_small") as world:
        tracked = track(world, tap_motion, TAP_GAINS, 6, log_every=10)
    with BulletWorld("tapdance_small") as world:
        zero = track(world, tap_motion, TAP_GAINS, 6, controller=lambda t, q, v: np.zeros(1))
    assert not tracked.run.fell and tracked.cycles >= 6
    # It rocks as the motion does (tilt amplitude 0.106 rad), the head within 5 mrad RMS.
    assert tracked.pitch_amplitude_rad.min() >= 0.09 and tracked.pitch_amplitude_rad.max() <= 0.12
    assert tracked.motor_rms_rad.max() <= 0.005
    # PyBullet's touchdowns come up to 70 ms before the model's; the clock restarts at each.
    assert len(tracked.touchdown_leads_s) >= 11 and np.abs(tracked.touchdown_leads_s).max() <= 0.1
    assert zero.run.fell and zero.cycles == 0 and 0.3 <= zero.run.fall_time_s <= 1.0
    assert zero.run.fall_reason.startswith("link leg touched the floor")


def test_the_biped_held_by_pd_stands_two_seconds_on_both_flat_feet():
    with BulletWorld("biped7") as world:
        mb = world.multibody
        q0 = world.rest_configuration()
        assert np.abs(world.contact_heights(q0)).max() <= 1e-12      # four points on the floor
        run = simulate(world, hold(q0, mb.motor_index, BIPED_GAINS), q0, np.zeros(mb.nv), 2.0)
    assert world.settings.physics_step_s == PHYSICS_STEP_S == 1 / 2000
    assert not run.fell
    assert np.abs(run.q[-1] - q0).max() <= 1e-3                    # sunk by the 0.1 mm slop only
    assert run.max_penetration_m <= 0.2e-3
    assert (run.normal_force_n[-1] > 1.0).all()                    # every point bears weight
    assert abs(run.normal_force_n[-1].sum() - 3.5 * 9.81) <= 0.05 * 3.5 * 9.81


def test_per_motor_gains_override_the_uniform_ones_by_name_and_refuse_an_unknown_motor():
    from pipeline.sim.tracking import PDGains
    gains = PDGains(kp=50.0, kd=0.18, per_motor=(("left_ankle", 5.0, 0.02),))
    kp, kd = gains.vectors(("left_hip", "left_knee", "left_ankle"))
    np.testing.assert_array_equal(kp, [50.0, 50.0, 5.0])
    np.testing.assert_array_equal(kd, [0.18, 0.18, 0.02])
    with pytest.raises(ValueError, match="no motor 'left_ankel'; the motors: left_hip, left_knee"):
        PDGains(kp=1.0, kd=0.1, per_motor=(("left_ankel", 1.0, 0.1),)).vectors(("left_hip", "left_knee"))
    with pytest.raises(ValueError, match="finite and ≥ 0"):
        PDGains(kp=1.0, kd=0.1, per_motor=(("left_hip", -1.0, 0.1),))
