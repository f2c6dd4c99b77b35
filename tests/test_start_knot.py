"""Random starts drawn at a knot of the first phase (``perturbed_starts.start_knot``), and the
clocks that start there: the clocked law's (``field_runs.ClockedLaw``) and the tracking
yardstick's (``tracking.TrackingController``).

The motion is the tap dancer's quick core motion (``tapdance-small-quick`` up to optimise), whose
first knot is its touchdown — both feet on the floor — and whose knot 50 is the middle of its first
phase, one foot holding.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.sim.perturbed_starts import amplitudes, draw_perturbed_starts, floor_contacts, start_knot
from test_core_hybrid import Tap

SEED = 20261215


@pytest.fixture(scope="module")
def tap(tmp_path_factory):
    return Tap(tmp_path_factory.mktemp("tap"))


def test_the_start_knot_is_a_fraction_of_the_first_phase(tap):
    m = tap.motion
    assert (int(m.phase_start[0]), int(m.phase_end[0])) == (0, 100)
    assert start_knot(m, 0.0) == 0 and start_knot(m, 0.5) == 50 and start_knot(m, 0.999) == 99
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match=r"start phase fraction .*: must be in \[0, 1\)"):
            start_knot(m, bad)
    with pytest.raises(ValueError, match=r"start knot 120: the starts are drawn in the first phase, knots 0 … 99"):
        draw_perturbed_starts(tap.mb, m, 1, 0.1, SEED, knot=120)


def _tilt_offsets(tap, drawn):
    """(realised, drawn) tilt position and velocity offsets in units of 0.1 × amplitude, (n, 2) each."""
    mb, t = tap.mb, tap.mb.joint_names.index("tilt")
    amp = amplitudes(tap.motion)[[t, mb.nq + t]]
    real = np.array([[s.dq[t], s.dv[t]] for s in drawn.starts]) / (0.1 * amp)
    return real, np.array([[s.draw[t], s.draw[mb.nq + t]] for s in drawn.starts])


def test_at_the_touchdown_knot_the_tilt_draws_are_not_a_box_around_the_orbit(tap):
    """Both feet are on the floor at the first knot: 47 of 100 draws take the lifting foot below it
    and are put back resting, its velocity zeroed — the tilt velocity ends up to 9 amplitudes-tenths
    from the orbit's, unrelated to its draw."""
    drawn = draw_perturbed_starts(tap.mb, tap.motion, 100, 0.1, SEED)
    assert floor_contacts(tap.mb, tap.motion, 0) == {"right_foot", "left_foot"}
    assert sum(bool(s.resting) for s in drawn.starts) == 47
    real, draw = _tilt_offsets(tap, drawn)
    assert real[:, 1].min() < -9.0                                     # far outside the ±1 box
    assert abs(np.corrcoef(real[:, 1], draw[:, 1])[0, 1]) < 0.2


def test_at_mid_stance_the_draws_are_the_box_they_were_drawn_in(tap):
    """At knot 50 only the stance foot is on the floor: no draw rests on the other, and the tilt's
    position and velocity offsets are their draws to 1.2 % of the box, the stance foot where the
    motion holds it at that knot."""
    mb, m = tap.mb, tap.motion
    drawn = draw_perturbed_starts(mb, m, 100, 0.1, SEED, knot=50)
    assert drawn.knot == 50 and floor_contacts(mb, m, 50) == {"right_foot"}
    assert sum(bool(s.resting) for s in drawn.starts) == 0 and drawn.discarded == drawn.unprojected == 0
    real, draw = _tilt_offsets(tap, drawn)
    assert np.abs(real - draw).max() < 0.012
    data, foot = mb.new_data(), mb.contact_frame["right_foot"]
    pin.framesForwardKinematics(mb.model, data, np.asarray(m.q[50], float))
    held = data.oMf[foot].translation.copy()
    for s in drawn.starts:
        pin.framesForwardKinematics(mb.model, data, s.q0)
        assert np.abs(data.oMf[foot].translation - held)[[0, 2]].max() <= 1e-10
        assert np.array_equal(s.dq, s.q0 - np.asarray(m.q[50], float))


def test_the_clocked_law_starts_at_the_knot_interval_of_its_start_time():
    class Field:
        state_index = (0,)
        reference_u_nm = np.array([[1.0], [2.0], [3.0], [4.0]])
        gains = np.zeros((4, 1, 1))
        reference_x = np.zeros((4, 1))
        torque_limit_nm = 10.0

    from pipeline.sim.field_runs import ClockedLaw
    dt = np.array([0.1, 0.2, 0.3, 0.4])
    q, v = np.zeros(1), np.zeros(0)
    assert ClockedLaw(Field(), dt)(0.0, q, v)[0] == 1.0
    law = ClockedLaw(Field(), dt, start_s=0.3)            # the start of the third interval
    assert [law(t, q, v)[0] for t in (0.0, 0.29, 0.3, 0.69, 0.7, 1.0)] == [3.0, 3.0, 4.0, 4.0, 1.0, 2.0]
    with pytest.raises(ValueError, match=r"clock start 1.0 s: must be in \[0, 1\) s"):
        ClockedLaw(Field(), dt, start_s=1.0)


def test_the_tracking_clock_starts_at_the_knots_time(tap):
    from pipeline.sim.tracking import PDGains, PhaseReference, TrackingController
    m = tap.motion
    ref = PhaseReference(m, tap.mb.base_index[0])
    s = float(m.t_s[50] - m.t_s[0])
    q, v = np.asarray(m.q[50], float), np.asarray(m.v[50], float)
    for resync in (True, False):
        law = TrackingController(ref, tap.mb, PDGains(kp=5.0, kd=0.1), resync_at_touchdown=resync, clock_start_s=s)
        law(0.0, q, v)
        law(0.01, q, v)
        assert law.log_r_s == pytest.approx([s, s + 0.01], abs=1e-12) and law.log_phase == [0, 0]
    # on the knot, the reference is the knot's state: the PD terms vanish, the command is the feed-forward
    law = TrackingController(ref, tap.mb, PDGains(kp=5.0, kd=0.1), clock_start_s=s)
    _, _, u_ff = ref.at(s, phase=0)
    assert np.allclose(law(0.0, q, v), u_ff, rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="clock start .* s: must be in the first phase"):
        TrackingController(ref, tap.mb, PDGains(kp=5.0, kd=0.1), clock_start_s=ref.phase_duration_s(0))
