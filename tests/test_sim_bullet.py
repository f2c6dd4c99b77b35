"""The PyBullet closed loop: physics against the Pinocchio model, falls, sampling, starts, and the
scenario the structure-map stage builds from its params.

Controllers here are simple laws written for the test (zero torque, a PD law on the head), so the
claims do not depend on any fitted field.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.errors import ParamError
from pipeline.robots.model import LEFT, RIGHT, load_robot
from pipeline.sim import flow
from pipeline.sim.bullet import BulletSettings, simulate_pybullet, stance_switches
from pipeline.sim.hybrid import HybridSimSettings, simulate_hybrid
from pipeline.sim.starts import initial_states
from stages.simulate_structure_map import SimulateStructureMapParams, bullet_settings

ROBOT = "tapdance_small"
CONTROL_PERIOD_S = 1.2666 / 200   # the default experiment's field step (period / N)
HORIZON_S = 0.05                  # short enough that the swing foot stays in the air


def zero_torque(x: np.ndarray) -> float:
    return 0.0


def head_pd(x: np.ndarray) -> float:
    """Hold the head at θ2 = 0: 2 N·m/rad, 0.1 N·m·s/rad."""
    return -2.0 * x[1] - 0.1 * x[3]


def synthetic_cycle(period_s: float = 1.2666, samples: int = 200) -> np.ndarray:
    """(samples, 4) a sinusoidal rocking cycle of ±0.07 rad tilt and ±0.1 rad head, θ1(0) = 0."""
    w = 2.0 * np.pi / period_s
    t = np.arange(samples) * period_s / samples
    return np.column_stack([0.07 * np.sin(w * t), -0.1 * np.sin(w * t),
                            0.07 * w * np.cos(w * t), -0.1 * w * np.cos(w * t)])


def run(x0, controller=zero_torque, duration_s=HORIZON_S, **kw):
    settings = BulletSettings(duration_s=duration_s, control_period_s=CONTROL_PERIOD_S, **kw)
    return settings, simulate_pybullet(ROBOT, controller, np.asarray(x0, dtype=float), settings,
                                       label="test", controller_name="test",
                                       x_ref=synthetic_cycle())


def pinocchio_path(x0, side, steps, h, integrator):
    """States of the Pinocchio stance flow from x0, ``steps`` steps of h [s], zero torque."""
    robot = load_robot(ROBOT)
    data = robot.new_data()
    x = np.asarray(x0, dtype=float)
    out = [x]
    for _ in range(steps):
        if integrator == "rk4":
            x = flow.rk4_step(robot, data, side, x, 0.0, h).x
        else:  # semi-implicit Euler, PyBullet's own scheme: velocities first, then positions
            f = flow.flow(robot, data, side, x, 0.0).f
            v = x[2:] + h * f[2:]
            x = np.concatenate([x[:2] + h * v, v])
        out.append(x)
    return np.array(out)


def passive_starts():
    """Three seeded single-stance states per side, leaning onto the stance foot."""
    rng = np.random.default_rng(7)
    for side in (RIGHT, LEFT):
        for _ in range(3):
            yield side, np.array([side * rng.uniform(0.02, 0.08), rng.uniform(-0.3, 0.3),
                                  side * rng.uniform(-0.3, 0.5), rng.uniform(-1.0, 1.0)])


def passive_errors():
    """Max |θ_PyBullet − θ_Pinocchio| (2,) [rad] over the starts, against RK4 and against
    semi-implicit Euler at PyBullet's step."""
    worst = {"rk4": np.zeros(2), "euler": np.zeros(2)}
    for side, x0 in passive_starts():
        settings, r = run(x0, log_every=1)
        assert not r.fell, r.fall_reason
        stance_foot = 0 if side == RIGHT else 1
        assert np.all(r.normal_force_n[1:, stance_foot] > 10.0)    # the stance foot carries the body
        assert np.all(r.normal_force_n[:, 1 - stance_foot] == 0.0)  # the other foot is in the air
        for integrator in worst:
            ref = pinocchio_path(x0, side, len(r.t_s) - 1, settings.physics_step_s, integrator)
            worst[integrator] = np.maximum(worst[integrator],
                                           np.abs(r.x[:, :2] - ref[:, :2]).max(axis=0))
    return worst


@pytest.fixture(scope="module")
def passive():
    return passive_errors()


def test_pybullet_follows_the_pinocchio_stance_flow_within_2mrad_over_50ms(passive):
    # Measured over these six starts: θ1 3.3e-4 rad, θ2 1.6e-3 rad. Almost all of it is PyBullet's
    # first-order (semi-implicit Euler) step of about 1 ms against RK4: the position lead of
    # ½·θ̈·t·h grows with the head's angular acceleration (tens of rad/s² at |θ2| ≈ 0.3 rad).
    assert passive["rk4"][0] < 4e-4
    assert passive["rk4"][1] < 2e-3


def test_pybullet_matches_the_same_step_scheme_on_pinocchio_within_0_3mrad(passive):
    # Integrated by PyBullet's own scheme and step, the models differ by what is physically
    # different: the 2 mm foot sphere rolls (its contact point moves by r·sin θ1 ≈ 0.1 mm) and the
    # contact is slightly compliant. Measured: θ1 8.9e-5 rad, θ2 2.4e-4 rad.
    assert passive["euler"][0] < 1.2e-4
    assert passive["euler"][1] < 3e-4


def first_touchdown(r, side):
    """(time [s], state 5 ms later (4,)) of the first crossing of θ1 = 0 away from ``side``."""
    i = int(np.nonzero(side * r.x[:, 0] < 0.0)[0][0])
    later = int(np.searchsorted(r.t_s, r.t_s[i] + 0.005))
    return r.t_s[i], r.x[later]


TOUCHDOWNS = {"right_to_left": (RIGHT, [0.03, 0.0, -0.2, 0.0]),
              "left_to_right": (LEFT, [0.0, -0.1, -0.5, 0.0])}


@pytest.mark.parametrize("side, x0", TOUCHDOWNS.values(), ids=TOUCHDOWNS.keys())
def test_pybullet_touchdown_matches_the_hybrid_model_within_3_percent(side, x0):
    settings, pb = run(x0, duration_s=0.15, log_every=1)
    hy = simulate_hybrid(load_robot(ROBOT), zero_torque, np.array(x0),
                         HybridSimSettings(duration_s=0.15, step_s=settings.physics_step_s,
                                           control_period_s=CONTROL_PERIOD_S, log_every=1),
                         label="test", controller_name="test", x_ref=synthetic_cycle(),
                         initial_side=side)
    t_pb, x_pb = first_touchdown(pb, side)
    t_hy, x_hy = first_touchdown(hy, side)
    # Measured: touchdown instants 0 and 1.06 ms (one physics step) apart; rates 5 ms after it
    # 0.4–2.3 % apart (largest for the left → right case, whose touchdown PyBullet meets a step
    # early, while the head swings at 3.8 rad/s).
    assert abs(t_pb - t_hy) < 1.5e-3
    assert np.all(np.abs(x_pb - x_hy)[2:] < 0.03 * np.abs(x_hy[2:]))


def test_a_body_pushed_over_is_detected_as_fallen_with_the_reason():
    _, r = run([0.05, 0.0, 2.0, 0.0], duration_s=2.0)
    assert r.fell
    assert r.fall_time_s < 0.5
    assert "leg touched the floor" in r.fall_reason or "tilt" in r.fall_reason
    assert r.x[-1, 0] > 0.3                 # it went over to the right
    assert r.t_s[-1] == r.fall_time_s       # the fall's state is the last sample
    assert np.isnan(r.orbit_rms_fraction)
    assert r.cycles == 0


def test_a_body_rocking_to_rest_neither_falls_nor_counts_steps():
    _, r = run([0.0, 0.0, 0.4, 0.0], controller=head_pd, duration_s=3.0)
    assert not r.fell and r.fall_reason == ""
    assert np.abs(r.x[-1, 0]) < 1e-4        # it stands on both feet
    assert np.all(r.normal_force_n[-1] > 10.0)
    assert r.cycles == 0                    # jitter around θ1 = 0 is not stepping


def test_stance_switches_ignore_crossings_inside_the_deadband():
    t = np.linspace(0.0, 4.0, 4001)
    swing = 0.05 * np.sin(2.0 * np.pi * t)          # three rising crossings after t = 0
    jitter = 1e-4 * np.sin(2.0 * np.pi * 50.0 * t)  # 200 tiny ones
    assert np.allclose(stance_switches(t, swing, 0.005), [1.0, 2.0, 3.0], atol=1e-3)
    assert stance_switches(t, jitter, 0.005).size == 0


def test_the_controller_is_sampled_exactly_every_control_period():
    calls = []

    def recording(x):
        calls.append(x.copy())
        return head_pd(x)

    settings, r = run([0.03, 0.1, 0.2, 0.0], controller=recording, duration_s=0.5, log_every=1)
    assert not r.fell, r.fall_reason
    # log_every = 1 logs the state at every physics step: find when each call's state was read.
    times = np.array([r.t_s[np.nonzero((r.x == c).all(axis=1))[0][0]] for c in calls])
    assert len(calls) == settings.control_steps == 79
    assert times[0] == 0.0
    assert np.max(np.abs(np.diff(times) - CONTROL_PERIOD_S)) < 1e-12
    # zero-order hold: the applied torque changes only at those instants
    changes = r.t_s[1:][np.diff(r.u_nm) != 0.0]
    assert np.all(np.min(np.abs(changes[:, None] - times[None, :]), axis=1) < 1e-12)


def test_initial_states_are_the_reference_and_signed_fractions_of_the_amplitude():
    x_ref = synthetic_cycle()
    amplitude = 0.5 * (x_ref.max(axis=0) - x_ref.min(axis=0))
    starts = initial_states(x_ref, perturbations=5, fraction=0.1, seed=0)
    assert [label for label, _ in starts] == ["reference"] + [f"perturbed-{i}" for i in range(1, 6)]
    assert np.array_equal(starts[0][1], x_ref[0])
    signs = np.array([(x - x_ref[0]) / (0.1 * amplitude) for _, x in starts[1:]])
    assert np.allclose(np.abs(signs), 1.0, atol=1e-12)
    assert len({tuple(np.sign(s)) for s in signs}) == 5     # distinct patterns


def test_initial_states_are_deterministic_for_a_seed():
    x_ref = synthetic_cycle()
    a = initial_states(x_ref, 5, 0.1, seed=3)
    b = initial_states(x_ref, 5, 0.1, seed=3)
    c = initial_states(x_ref, 5, 0.1, seed=4)
    assert all(np.array_equal(x, y) for (_, x), (_, y) in zip(a, b))
    assert not all(np.array_equal(x, y) for (_, x), (_, y) in zip(a, c))
    assert len({tuple(x) for _, x in initial_states(x_ref, 16, 0.1)}) == 17
    with pytest.raises(ValueError, match="only 16 distinct"):
        initial_states(x_ref, 17)


@pytest.mark.parametrize("key, value", [
    ("cycles", 1), ("cycles", 2.5), ("perturbations", -1), ("perturbations", 17),
    ("perturbation_fraction", 0.0), ("perturbation_fraction", 1.5), ("seed", -1),
    ("substeps", 0), ("solver_iterations", 0), ("tilt_limit_rad", 0.0), ("tilt_limit_rad", 2.0),
    ("log_rate_hz", 0.0), ("log_rate_hz", float("inf"))])
def test_simulate_params_reject_bad_values(key, value):
    with pytest.raises(ParamError, match=rf"\[simulate_structure_map\] {key} = "):
        SimulateStructureMapParams(**{key: value})


@pytest.mark.parametrize("friction_scale", [0.7, 1.0, 1.3])
def test_pybullet_meets_the_floor_at_the_settings_friction_times_the_scale(friction_scale):
    """PyBullet multiplies the two bodies' coefficients: the plane holds 1, each link μ·scale."""
    import pybullet as pb

    from pipeline.sim.bullet import _build_world
    from pipeline.sim.disturbances import ModelScale

    client = pb.connect(pb.DIRECT)
    try:
        body, plane = _build_world(client, "tapdance_small", BulletSettings(duration_s=1.0, control_period_s=0.01, friction_mu=0.8),
                                   ModelScale(friction=friction_scale))
        floor = pb.getDynamicsInfo(plane, -1, physicsClientId=client)[1]
        for link in range(-1, pb.getNumJoints(body, physicsClientId=client)):
            link_mu = pb.getDynamicsInfo(body, link, physicsClientId=client)[1]
            assert floor * link_mu == pytest.approx(0.8 * friction_scale, rel=1e-6)
    finally:
        pb.disconnect(client)


def test_the_pybullet_floor_has_the_robot_descriptions_friction_not_the_optimisers():
    """A motion optimised with a friction margin (``[optimise] friction_mu`` 0.6) still meets the
    world's floor (tapdance_small's description: μ 0.8) in PyBullet."""
    trajectory = SimpleNamespace(robot="tapdance_small", period_s=1.2, friction_mu=0.6)
    field = SimpleNamespace(reference_x=np.zeros((200, 4)))
    settings = bullet_settings(SimulateStructureMapParams(), trajectory, field)
    assert settings.friction_mu == 0.8
    assert settings.control_period_s == pytest.approx(1.2 / 200)
