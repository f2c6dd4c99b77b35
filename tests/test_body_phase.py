"""The phase a run is at in its own cycle, from its state (``pipeline.sim.body_phase``), and pushes
timed by it (``pipeline.sim.core_pushes.push_time``)."""
from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.sim.body_phase import BodyClock
from pipeline.sim.core_pushes import (BODY_PHASE_LOG_EVERY, CorePushTask, FieldTrial, push_time,
                                      run_core_push_search, run_unpushed)
from pipeline.sim.multibody_bullet import BulletWorld

PERIOD_S = 1.3


def _cycle(s):
    """A closed 4-D curve (two positions, their rates) at phase s, and a travelling x as the 5th."""
    w = 2 * np.pi * np.asarray(s, float)
    return np.stack([np.sin(w), 0.3 * np.sin(2 * w + 0.4), np.cos(w), 0.6 * np.cos(2 * w + 0.4), 2.0 * s], axis=-1)


def _clock(knots=60, seed=0):
    """Knots at uneven times (a motion whose phases have different durations), the last the first
    again; x (index 4) travels and is left out."""
    rng = np.random.default_rng(seed)
    s = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 1.0, knots - 2)), [1.0]])
    x = _cycle(s)
    x[-1, :4] = x[0, :4]
    return BodyClock(x, 0.2 + s * PERIOD_S, drop=(4,)), s


def test_a_state_on_the_cycle_between_its_knots_has_the_phase_of_its_time():
    clock, s = _clock()
    # an impact: two knots at one instant, the state jumping between them (the optimiser's
    # transcription has them at each touchdown); the jump's segment has that instant's phase
    x_ref, t_ref = np.asarray(clock.x_ref).copy(), np.asarray(clock.t_ref_s).copy()
    x_ref = np.insert(x_ref, 30, x_ref[30] + [0.0, 0.0, 0.4, -0.3, 0.0], axis=0)
    t_ref = np.insert(t_ref, 30, t_ref[30])
    s = np.insert(s, 30, s[30])
    clock = BodyClock(x_ref, t_ref, drop=(4,))
    rng = np.random.default_rng(1)
    k = rng.integers(0, s.size - 1, 500)
    w = rng.uniform(0.0, 1.0, 500)
    x_ref = np.asarray(clock.x_ref)
    states = x_ref[k] + w[:, None] * (x_ref[k + 1] - x_ref[k])
    states[:, 4] += 7.0                                  # travelled on: left out
    expected = s[k] + w * (s[k + 1] - s[k])
    got = clock.phase(states)
    err = np.abs((got - expected + 0.5) % 1.0 - 0.5)     # distance on the circle
    assert err.max() <= 1e-9
    assert clock.period_s == pytest.approx(PERIOD_S)


def test_a_run_on_its_own_pace_is_timed_by_its_phase_not_the_clock():
    # the cycle replayed at 0.97 of its pace: after 3 periods of run time the body is at phase
    # 0.91, so its phase 0.25 comes at 3.25 / 0.97 periods, not the clock's 3.25
    clock, _ = _clock(knots=400)
    t = np.arange(0.0, 6.0 * PERIOD_S, 0.001)
    x = _cycle((0.97 * t / PERIOD_S) % 1.0)
    at = clock.crossing_time(t, x, 3 * PERIOD_S, 0.25)
    assert at == pytest.approx(3.25 / 0.97 * PERIOD_S, abs=1.5e-3)
    assert at - 3.25 * PERIOD_S == pytest.approx(0.1005 * PERIOD_S, abs=2e-3)
    # a phase just passed at the settling time waits for the next cycle
    assert clock.crossing_time(t, x, 3 * PERIOD_S, 0.9) == pytest.approx(3.9 / 0.97 * PERIOD_S, abs=1.5e-3)
    # NaN states (after a fall) are left out; a body that never gets there gives NaN
    x_nan = x.copy()
    x_nan[t > 3.2 * PERIOD_S] = np.nan
    assert math.isnan(clock.crossing_time(t, x_nan, 3 * PERIOD_S, 0.25))
    assert math.isnan(clock.crossing_time(t, np.repeat(x[:1], t.size, axis=0), 0.0, 0.5))


def test_push_time_is_the_clocks_without_a_body_clock_and_the_runs_own_with_one():
    clock, _ = _clock(knots=400)
    t = np.arange(0.0, 6.0 * PERIOD_S, 0.001)
    x = _cycle((0.97 * t / PERIOD_S) % 1.0)
    unpushed = SimpleNamespace(run=SimpleNamespace(t_s=t, q=x[:, :2], v=x[:, 2:]))
    trial = FieldTrial("r", None, 0.01, None, None, PERIOD_S, 0.0, None)
    assert push_time(trial, unpushed, 3, 0.25) == pytest.approx(3.25 * PERIOD_S)
    # the clock's x is the 5th coordinate: as q = (x0, x1), v = (x2, x3, x4) it is a rate here
    by_body = push_time(replace(trial, body_clock=clock), unpushed, 3, 0.25)
    assert by_body == pytest.approx(3.25 / 0.97 * PERIOD_S, abs=1.5e-3)


def test_a_body_that_does_not_move_through_its_cycle_is_not_pushed():
    # the tap dancer standing still under a head-holding law never reaches a phase of a rocking
    # cycle: the search says so instead of pushing at a clock time
    with BulletWorld("tapdance_small") as world:
        mb = world.multibody
        q0 = world.rest_configuration()
    head, tilt = mb.index("head_joint"), mb.base_index[2]
    s = np.linspace(0.0, 1.0, 41)
    x = np.zeros((s.size, mb.nq + mb.nv))
    x[:] = np.concatenate([q0, np.zeros(mb.nv)])
    x[:, tilt] += 0.1 * np.sin(2 * np.pi * s)
    x[:, mb.nq + tilt] += 0.1 * 2 * np.pi * np.cos(2 * np.pi * s)
    x[:, head] += 0.2 * np.sin(2 * np.pi * s + 1.0)

    def hold(q, v):
        return np.array([-5.0 * q[head] - 0.2 * v[head]])

    trial = FieldTrial("tapdance_small", hold, 0.01, q0, np.zeros(mb.nv), 0.5, 0.0, None, 100,
                       BodyClock(x, 0.5 * s, drop=(mb.base_index[0],)))
    unpushed = run_unpushed(trial, 1, 1)
    assert np.diff(unpushed.run.t_s).min() == pytest.approx(BODY_PHASE_LOG_EVERY * 0.0005)
    r = run_core_push_search(CorePushTask(trial, 1, 0.25, 1.0, 2, 1, 1, unpushed=unpushed))
    assert math.isnan(r.largest_recovered_ns) and math.isnan(r.time_s) and r.trials.shape == (0, 2)
    assert "did not reach its phase 0.25" in r.fall_reason


def test_a_bad_cycle_is_refused():
    clock, _ = _clock()
    with pytest.raises(ValueError, match="decrease"):
        BodyClock(clock.x_ref, clock.t_ref_s[::-1])
    with pytest.raises(ValueError, match="span a period"):
        BodyClock(clock.x_ref, np.zeros(len(clock.t_ref_s)))
    with pytest.raises(ValueError, match="drop"):
        BodyClock(clock.x_ref, clock.t_ref_s, drop=(9,))
    with pytest.raises(ValueError, match="need"):
        BodyClock(clock.x_ref[:2], clock.t_ref_s[:2])
