"""The closed loop of any robot description on the Pinocchio hybrid model
(``pipeline.sim.core_hybrid``): the same physics as the two-link model, touchdowns as located
events, lift-offs by the force rule, falls with their reasons, and many starts on the sweep backend.

The motion is ``tapdance-small-quick``'s optimised core motion (N = 200), built by the engine in a
temporary cache; the field its event-timed tangent law at j = 20 (fast to fit: it rocks two
periods on the hybrid model, enough for one period's comparison).
"""
from __future__ import annotations


import numpy as np
import pinocchio as pin
import pytest

from pipeline.contact.schedule import ContactMode, ContactSchedule
from pipeline.field.contact_tangent import tangent_cycle
from pipeline.field.core_linearise import ContactDynamics, linearise_core_cycle, without
from pipeline.field.local_affine import LocalFieldSettings, fit_local_field
from pipeline.robots import stance
from pipeline.robots.model import load_robot
from pipeline.robots.multibody import load_multibody
from pipeline.sim.core_hybrid import (CoreHybridModel, CoreHybridSettings, FallLimits, run_core_hybrid_starts,
                                      simulate_core_hybrid)
from pipeline.sim.hybrid import HybridSimSettings, simulate_hybrid
from pipeline.sim.perturbed_starts import draw_perturbed_starts
from pipeline.sim.sweep import SweepBackend
from isolated_run import run_until


class Tap:
    """The tap dancer's core motion, schedule, model and a field."""

    def __init__(self, root):
        r = run_until(root, "tapdance-small-quick", "optimise", "tapdance")
        self.motion, self.schedule = r.output("optimise").optimised, r.output("contact_schedule")
        self.mb = mb = load_multibody(self.motion.robot)
        self.names = tuple(self.motion.contact_names)
        dyn = ContactDynamics(mb, self.names, self.schedule)
        keep = tuple(c for c in range(mb.nq + mb.nv) if c != mb.base_index[0])
        cycle = linearise_core_cycle(mb, self.motion, self.schedule, substeps=4, touchdown="event")
        lin = without(cycle, mb.base_index[0])
        self.field = fit_local_field(lin, keep, mb.nq - 1, mb.torque_limit, LocalFieldSettings(j=20),
                                     tangent=tangent_cycle(dyn, cycle, lin, keep))
        self.model = CoreHybridModel(mb, self.names, self.schedule)


@pytest.fixture(scope="module")
def tap(tmp_path_factory):
    return Tap(tmp_path_factory.mktemp("tap"))


def _run(tap, controller=None, q0=None, v0=None, **settings):
    m = tap.motion
    base = dict(duration_s=m.period_s, step_s=0.001, control_period_s=0.006, log_every=1)
    base.update(settings)
    return tap.model.simulate(tap.field if controller is None else controller,
                              m.q[0] if q0 is None else q0, m.v[0] if v0 is None else v0,
                              CoreHybridSettings(**base))


def test_the_loop_integrates_the_constrained_dynamics_of_the_core_linearisation(tap):
    # the same accelerations and impact projection as core_linearise.ContactDynamics, at knots of
    # both stances and in the double support of a schedule of its own (dependent rows: two
    # points of one rigid leg), to round-off
    m = tap.motion
    dyn = ContactDynamics(tap.mb, tap.names, tap.schedule)
    for k, mode in ((0, 0), (57, 0), (150, 1)):
        u = m.motor_torque_nm[k]
        a, lam = tap.model.kkt(m.q[k], m.v[k], u, mode)
        assert np.abs(a - dyn.acceleration(m.q[k], m.v[k], u, mode)).max() <= 1e-9 * np.abs(a).max()
        assert np.abs(tap.model.forces(lam, mode)[mode] - m.contact_forces_n[k, mode]).max() <= 0.5
        v = m.v[k] + 0.1
        assert np.abs(tap.model.dyn.project(m.q[k], v, 1 - mode) - dyn.project(m.q[k], v, 1 - mode)).max() <= 1e-12
    double = _double_support(tap)
    both = ContactDynamics(tap.mb, tap.names, double.dyn_schedule)
    q, v, u = np.zeros(4), np.zeros(4), np.array([0.05])
    assert np.abs(double.kkt(q, v, u, 0)[0] - both.acceleration(q, v, u, 0)).max() <= 1e-9


def _crossings(t, x, rate):
    """Times [s] where x changes sign: from the last sample before, along x + ẋ τ + ½ ẍ τ² (ẍ the
    difference of the rates before it; the rate jumps at an impact, so the sample after is not
    used), by one Newton step from the linear guess."""
    i = np.nonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)[0]
    i = i[i >= 1]
    acc = (rate[i] - rate[i - 1]) / (t[i] - t[i - 1])
    tau = -x[i] / rate[i]
    tau -= (x[i] + rate[i] * tau + 0.5 * acc * tau ** 2) / (rate[i] + acc * tau)
    return t[i] + tau


def test_the_core_and_the_two_link_models_agree_over_a_cycle(tap):
    # the same field in both: the two-link model (θ1, θ2 on the pinned foot, RK4, guard θ1 = 0)
    # maps its state to the full one (stance.pinned_state) to call it. Measured over 1.5 s (more
    # than a period and both touchdowns of the cycle; 1 ms steps, control every 6 ms): angles
    # within 3.3e-10 rad, rates 1.7e-8 rad/s, torque 4e-9 N·m, touchdowns within 7e-9 s of the
    # two-link's θ1 crossings (read off its 1 ms log)
    m, robot = tap.motion, load_robot("tapdance_small")
    core = _run(tap, duration_s=1.5)
    side = [1]

    def two_link(x):
        if side[0] * x[0] < -1e-9:      # the stance flips where θ1 crosses 0, as the model's guard
            side[0] = -side[0]
        q, v, _ = stance.pinned_state(robot, side[0], x[:2], x[2:])
        return float(tap.field(q, v)[0])

    two = simulate_hybrid(robot, two_link, np.concatenate([m.theta_rad[0], m.theta_dot_rad_s[0]]),
                          HybridSimSettings(duration_s=1.5, step_s=0.001, control_period_s=0.006,
                                            log_every=1),
                          label="ref", controller_name="field", x_ref=np.zeros((2, 4)), initial_side=1)
    assert not core.fell and not two.fell
    n = min(len(core.t_s), len(two.t_s))
    assert n >= 1500 and np.allclose(core.t_s[:n], two.t_s[:n], atol=1e-12)
    x_core = np.hstack([core.q[:n, 2:4], core.v[:n, 2:4]])    # base pitch = θ1, head = θ2
    d = np.abs(x_core - two.x[:n])
    assert d[:, :2].max() <= 1e-8 and d[:, 2:].max() <= 1e-6
    assert np.abs(core.u_nm[:n, 0] - two.u_nm[:n]).max() <= 1e-6
    crossings = _crossings(two.t_s, two.x[:, 0], two.x[:, 2])   # (the start, at θ1 ≈ 0, is left out)
    touchdowns = np.array([w.t_s for w in core.switches])
    assert len(touchdowns) == len(crossings) == 2 and [w.mode for w in core.switches] == [1, 0]
    assert np.abs(touchdowns - crossings).max() <= 1e-7
    assert core.cycles == 1


def test_a_touchdown_is_located_inside_the_step_and_leaves_the_new_contact_at_rest(tap):
    # bisection to 1e-10 s inside a 1 ms step: the landing foot is at the floor (within its speed
    # × the tolerance), the instant does not move when the step is 4× shorter (by < 1e-8 s, where
    # detecting at step ends would be off by up to 1 ms), and after the impact map
    # J v⁺ = 0 for the new contact with M(v⁺ − v⁻) = Jᵀ Λ
    mb = tap.mb
    coarse, fine = _run(tap), _run(tap, step_s=0.00025)
    sw = coarse.switches[0]
    assert sw.kind == "touchdown" and sw.mode == 1 and 0.5 <= sw.t_s <= 0.8
    assert abs(sw.t_s - fine.switches[0].t_s) <= 1e-8
    data = mb.new_data()
    frame = mb.contact_frame["left_foot"]
    pin.computeJointJacobians(mb.model, data, sw.q)
    pin.updateFramePlacements(mb.model, data)
    J = pin.getFrameJacobian(mb.model, data, frame, pin.LOCAL_WORLD_ALIGNED)[[0, 2]]
    height, speed = data.oMf[frame].translation[2], (J @ sw.v_minus)[1]
    assert -0.06 <= speed <= -0.01                            # it comes down (≈ 4 cm/s)
    assert -abs(speed) * 1e-10 - 1e-13 <= height <= 1e-13
    assert np.abs(J @ sw.v_plus).max() <= 1e-12 and sw.residual_m_s <= 1e-12
    M = pin.crba(mb.model, data, sw.q)
    M = np.triu(M) + np.triu(M, 1).T
    jump = M @ (sw.v_plus - sw.v_minus)
    impulse = np.linalg.lstsq(J.T, jump, rcond=None)[0]
    assert np.abs(J.T @ impulse - jump).max() <= 1e-10 * np.abs(jump).max()
    assert impulse[1] > 0.0                                   # the floor pushes up


def test_pinocchios_inverse_mass_matrix_fills_both_triangles(tap):
    # the post-stabilisation multiplies by computeMinverse's output as a whole matrix: pinned
    # Pinocchio (4.1) fills both triangles, equal to the inverse of CRBA's M to round-off
    mb, m = tap.mb, tap.motion
    data = mb.new_data()
    for k in (0, 57, 150):
        Minv = pin.computeMinverse(mb.model, data, m.q[k]).copy()
        M = pin.crba(mb.model, data, m.q[k])
        M = np.triu(M) + np.triu(M, 1).T
        assert np.array_equal(Minv, Minv.T)
        assert np.abs(Minv @ M - np.eye(mb.nv)).max() <= 1e-12


def test_the_held_contacts_drift_little_and_are_put_back(tap):
    # over one period, uncorrected: RK4 lets the stance foot drift 4e-13 m, semi-implicit Euler at
    # the same 1 ms step 1.2e-5 m; corrected after every step, the error found before each
    # correction stays at 1.4e-13 m (RK4) and 1.1e-8 m (Euler)
    rk4 = _run(tap, stabilise=False)
    euler = _run(tap, stabilise=False, method="euler")
    held, held_euler = _run(tap), _run(tap, method="euler")
    assert rk4.max_drift_m <= 1e-11 and 1e-6 <= euler.max_drift_m <= 1e-4
    assert held.max_drift_m <= 1e-11 and held_euler.max_drift_m <= 1e-7
    assert not rk4.fell and not held.fell


@pytest.mark.parametrize("tilt, kind, at", [(0.2, "tilt", (0.25, 0.35)), (-0.2, "floor", (0.0, 0.0))])
def test_a_body_that_falls_is_reported_fallen_with_its_reason(tap, tilt, kind, at):
    # the head held upright by a PD, the leg tilted over its stance foot: it topples past 0.35 rad;
    # tilted the other way the free foot starts 10 mm inside the floor
    robot = load_robot("tapdance_small")
    q0, v0, _ = stance.pinned_state(robot, 1, [tilt, 0.0], [0.0, 0.0])
    run = _run(tap, lambda q, v: np.array([-20.0 * q[3] - v[3]]), q0, v0, duration_s=3.0, log_every=5)
    assert run.fell and run.fall_kind == kind and at[0] <= run.fall_time_s <= at[1]
    assert run.duration_s == pytest.approx(run.fall_time_s)
    assert {"tilt": "base pitch", "floor": "left_foot"}[kind] in run.fall_reason


def test_no_torque_from_the_motions_start_lets_the_head_hit_its_limit(tap):
    run = _run(tap, lambda q, v: np.zeros(1))
    assert run.fell and run.fall_kind == "joint" and "head_joint" in run.fall_reason
    assert 0.2 <= run.fall_time_s <= 0.3 and run.cycles == 0


def test_a_slip_is_reported_as_slip_when_the_force_ratio_first_exceeds_mu(tap):
    # from the state the run reaches at 0.3 s (|λx|/λz of the stance foot 0.029 there, rising to
    # 0.15 around the touchdown), with μ = 0.08: it stops as a slip at the first step where the
    # ratio exceeds 0.08 in the run with the default μ (0.8)
    free = _run(tap, duration_s=1.0)
    ratio = np.abs(free.forces_n[:, :, 0].sum(1)) / free.forces_n[:, :, 1].sum(1)
    k0 = 300
    assert free.t_s[k0] == pytest.approx(0.3) and ratio[k0] <= 0.04 and ratio[k0:].max() >= 0.1
    first = free.t_s[k0 + np.argmax(ratio[k0:] > 0.08)] - 0.3
    slipped = _run(tap, q0=free.q[k0], v0=free.v[k0], duration_s=0.7, limits=FallLimits(friction_mu=0.08))
    assert slipped.fell and slipped.fall_kind == "slip" and "right_foot slips" in slipped.fall_reason
    assert slipped.fall_time_s == pytest.approx(first, abs=1.5e-3)     # to a step (the restart
    # puts the start back on the contacts: 1e-12 m)


def _double_support(tap):
    both = ContactMode("both feet", tap.names, ("point", "point"), (0, 0))
    right = ContactMode("right foot", ("right_foot",), ("point",), (0,))
    schedule = ContactSchedule(period_s=1.0, t0_s=0.0, modes=(both, right), start_s=np.array([0.0, 0.5]),
                               travel="none", source="test")
    model = CoreHybridModel(tap.mb, tap.names, schedule)
    model.dyn_schedule = schedule
    return model


def test_a_lift_off_happens_where_the_leaving_contact_stops_pushing(tap):
    # both feet down, a constant head torque of 0.05 N·m shifts the weight onto the right foot;
    # the schedule's next mode drops the left: it lifts at the first step where its normal force
    # is ≤ 0 (at 0.369 s); the opposite torque unloads the right foot, which the schedule does not
    # lift: a fall
    model = _double_support(tap)
    settings = CoreHybridSettings(duration_s=0.6, step_s=0.001, log_every=1)
    run = model.simulate(lambda q, v: np.array([0.05]), np.zeros(4), np.zeros(4), settings)
    sw = run.switches[0]
    assert sw.kind == "lift-off" and sw.mode == 1 and 0.3 <= sw.t_s <= 0.45
    k = int(np.nonzero(run.t_s == sw.t_s)[0][0])
    assert run.forces_n[k - 1, 1, 1] > 0.0 and run.forces_n[k, 1, 1] == 0.0 and run.mode[k] == 1
    _, lam = model.kkt(sw.q, sw.v_minus, np.array([0.05]), 0)
    assert model.forces(lam, 0)[1, 1] <= 0.0 < model.forces(lam, 0)[0, 1]
    assert np.array_equal(sw.v_plus, sw.v_minus) or np.abs(sw.v_plus - sw.v_minus).max() <= 1e-12
    other = model.simulate(lambda q, v: np.array([-0.05]), np.zeros(4), np.zeros(4), settings)
    assert other.fell and other.fall_kind == "unloaded" and "right_foot" in other.fall_reason
    assert not other.switches and other.fall_time_s == pytest.approx(sw.t_s, abs=1e-3)


def test_many_starts_give_the_same_outcomes_serially_and_in_a_pool(tap):
    drawn = draw_perturbed_starts(tap.mb, tap.motion, 4, 0.1, 20261222)
    settings = CoreHybridSettings(duration_s=0.7, log_every=50)
    args = (tap.mb.name, tap.names, tap.schedule, tap.field, drawn.starts, settings)
    serial = run_core_hybrid_starts(*args, backend=SweepBackend("serial"))
    pool = run_core_hybrid_starts(*args, backend=SweepBackend("process", workers=2))
    assert [o.label for o in serial] == [s.label for s in drawn.starts]
    for a, b in zip(serial, pool):
        assert (a.label, a.cycles, a.fell, a.fall_kind, a.fall_reason, a.switches) == \
               (b.label, b.cycles, b.fell, b.fall_kind, b.fall_reason, b.switches)
        assert np.array_equal(a.q_end, b.q_end) and np.array_equal(a.v_end, b.v_end)
        assert a.fall_time_s == b.fall_time_s or (np.isnan(a.fall_time_s) and np.isnan(b.fall_time_s))
    one = simulate_core_hybrid(tap.mb, tap.names, tap.schedule, tap.field, drawn.starts[0].q0,
                               drawn.starts[0].v0, settings, label=drawn.starts[0].label)
    assert np.array_equal(one.q[-1], serial[0].q_end)
    assert sum(o.switches for o in serial) >= 2             # the runs reach a touchdown


@pytest.mark.parametrize("bad", [dict(step_s=0.0), dict(log_every=0), dict(method="rk2"),
                                 dict(lift_off_force_n=-1.0)])
def test_bad_settings_are_refused(bad):
    with pytest.raises(ValueError, match="CoreHybridSettings"):
        CoreHybridSettings(**bad)
