"""Claims about the synthesised moonwalk (``pipeline.mocap.moonwalk``, experiment ``biped-moonwalk``):
the stance toe stays put and the sliding heel on the floor (numbers), the body travels backwards;
its schedule's modes and kinds; the transcription's backward-travel row; a PyBullet run's cycles
counted for a negative travel.
"""
from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.contact.from_gait import gait_schedule
from pipeline.dynamics.point_kinematics import PointEvaluator
from pipeline.mocap.moonwalk import MoonwalkSettings, moonwalk_cycle, targets
from pipeline.mocap.walk_cycle import CONTACT_POINTS
from pipeline.optimise.transcription import INF, build_transcription
from pipeline.robots.multibody import load_multibody
from pipeline.sim.field_runs import period_travels, walked_cycles
from recorded_walk import experiment, needs_data, problem, stride

FRAMES = 40


@pytest.fixture(scope="module")
def moon():
    """(robot, experiment, the synthesised cycle, its frames) at 40 frames per cycle."""
    e = experiment("biped-moonwalk")
    params = replace(e.params["import_markers"], synthesis="none")   # the walk it starts from
    walk = stride(SimpleNamespace(params={"import_markers": params}))
    robot = load_multibody("biped7_moonwalk")
    p = e.params["import_markers"]
    settings = MoonwalkSettings(step_m=p.moonwalk_step_m, heel_lift_m=p.moonwalk_heel_lift_m,
                                toe_lift_m=p.moonwalk_toe_lift_m, frames=FRAMES,
                                sigma_rad=(np.radians(p.moonwalk_sigma_deg),) * 5,
                                shifts=(0.4,))   # the offset the experiment's grid search picks
    cycle, frames = moonwalk_cycle(robot, walk, settings, p.harmonics)
    return robot, e, replace(cycle, contact_kinds=walk.contact_kinds), frames, settings


def _points(robot, q):
    ev = PointEvaluator(robot, tuple(robot.contact_frame[c] for c in CONTACT_POINTS))
    return ev.evaluate(q, derivatives=False).p                     # (F, 4, 3)


@needs_data
def test_the_stance_toe_stays_put_and_the_sliding_heel_stays_on_the_floor_moving_back(moon):
    robot, _, cycle, mw, st = moon
    p = _points(robot, mw.q)
    rh, rt, lh, lt = (CONTACT_POINTS.index(n) for n in ("right_heel", "right_toe", "left_heel", "left_toe"))
    first, second = np.arange(FRAMES // 2), np.arange(FRAMES // 2, FRAMES)
    for half, toe, heel in ((first, rt, lh), (second, lt, rh)):
        assert np.ptp(p[half, toe, 0]) < 1e-7 and np.abs(p[half, toe, 2]).max() < 1e-7   # a pivot
        assert np.abs(p[half, heel, 2]).max() < 1e-7                                      # y_m = 0
        assert np.all(np.diff(p[half, heel, 0]) < 0.0)                                   # sliding back
        assert p[half[0], heel, 0] - p[half[-1], heel, 0] > 1.8 * st.step_m              # 2 steps, nearly
        assert np.all(p[half[1:], heel ^ 1, 2] > 0.0)      # the slider's toe is off the floor,
        assert np.all(p[half[1:], toe ^ 1, 2] > 0.0)       # the stance heel raised
        assert np.abs(p[half[0], [0, 1, 2, 3], 2]).max() < 1e-7   # at the switch: both feet flat
    assert mw.point_error_m.max() < 1e-7
    # the stance toe of the second half is where the slider's toe landed: the body went back a step
    assert p[second[0], lt, 0] - p[first[0], rt, 0] == pytest.approx(-st.step_m, abs=1e-7)
    assert cycle.travel_m == pytest.approx(-2 * st.step_m) and cycle.travel_m < 0
    x = robot.index("slide_x")
    assert mw.q[-1, x] - mw.q[0, x] < -1.5 * st.step_m       # the base moved back over the cycle
    # the series the optimiser starts from carries the travel: x(T) − x(0) = −2 step
    ends = cycle.configuration(np.array([0.0, cycle.period_s]))
    assert ends[1, x] - ends[0, x] == pytest.approx(-2 * st.step_m, abs=1e-9)
    # every joint inside its limits
    assert np.all(mw.q >= robot.lower - 1e-9) and np.all(mw.q <= robot.upper + 1e-9)


def test_the_targets_rest_at_the_switches_where_both_feet_are_flat():
    st = MoonwalkSettings(step_m=0.05, heel_lift_m=0.01, toe_lift_m=0.004)
    t = np.array([0.0, 0.25, 0.4999999, 0.5, 0.75]) * 2.0
    tg = targets(t, 2.0, 0.0558, st)
    assert list(tg["side"]) == [1, 1, 1, -1, -1]
    assert tg["slide_heel_x"][0] == pytest.approx(-0.0558 + 0.05)
    assert tg["slide_heel_x"][2] == pytest.approx(-0.0558 - 0.05, abs=1e-6)
    assert tg["toe_x"][3] == pytest.approx(-0.05) and tg["slide_heel_x"][3] == pytest.approx(-0.0558, abs=1e-12)
    assert tg["stance_heel_z"][[0, 3]] == pytest.approx([0.0, 0.0]) and tg["stance_heel_z"][1] == pytest.approx(0.01)


@needs_data
def test_the_schedule_is_two_modes_a_toe_pivot_and_a_heel_roller_each_travelling_backward(moon):
    _, e, cycle, _, _ = moon
    assert dict(zip(cycle.contact_points, cycle.contact_kinds)) == {
        "right_heel": "roller", "right_toe": "point", "left_heel": "roller", "left_toe": "point"}
    s = e.params["gait_schedule"]
    sched = gait_schedule(cycle.frame_t_s, cycle.frame_contact, cycle.contact_points, cycle.period_s,
                          s.min_mode_s * cycle.time_scale, s.flat_stick, "test",
                          lone_kinds=dict(zip(cycle.contact_points, cycle.contact_kinds)), travel=s.travel)
    assert sched.travel == "backward"
    assert [(m.name, m.contacts, m.kinds) for m in sched.modes] == [
        ("right toe + left heel", ("right_toe", "left_heel"), ("point", "roller")),
        ("right heel + left toe", ("right_heel", "left_toe"), ("roller", "point"))]
    assert sched.durations_s == pytest.approx([cycle.period_s / 2] * 2)
    # the walk's own points stay points: without lone kinds a heel alone sticks
    walk_like = gait_schedule(cycle.frame_t_s, cycle.frame_contact, cycle.contact_points, cycle.period_s,
                              s.min_mode_s * cycle.time_scale, s.flat_stick, "test")
    assert walk_like.travel == "forward" and walk_like.modes[0].kinds == ("point", "point")


def _travel_rows(nlp, layout):
    rows = {}
    for r, label in enumerate(nlp.ineq_labels):
        if label.startswith("travel_"):
            row = nlp.C.getrow(r)
            rows[label] = (tuple(row.indices), tuple(row.data), nlp.l[r], nlp.u[r])
    return rows


@needs_data
def test_the_transcription_bounds_the_travel_below_zero_for_a_backward_schedule(moon):
    robot, e, cycle, _, _ = moon
    prob, x0 = problem(e, cycle, 8)
    assert prob.travel == "backward"
    nlp, layout = build_transcription(prob, x0)
    assert _travel_rows(nlp, layout) == {"travel_backward": ((layout.d,), (1.0,), -INF, 0.0)}
    # a forward schedule gets the mirror row, a motion in place none
    for travel, expected in (("forward", {"travel_forward": ((layout.d,), (1.0,), 0.0, INF)}), ("none", {})):
        other, _ = build_transcription(replace(prob, travel=travel), x0)
        assert _travel_rows(other, layout) == expected
    # the row is what makes d ≤ 0: a positive travel is above its bound
    r = list(nlp.ineq_labels).index("travel_backward")
    x = x0.copy()
    x[layout.d] = 0.05
    assert (nlp.C @ x)[r] == pytest.approx(0.05) and (nlp.C @ x)[r] > nlp.u[r]


@needs_data
def test_the_core_solves_the_moonwalk_travelling_backwards(moon):
    robot, e, cycle, _, st = moon
    prob, x0 = problem(e, cycle, 40)      # the experiment's N (at N = 12 PIQP's first elastic QP stalls)
    nlp, layout = build_transcription(prob, x0)
    from pipeline.optimise.sqp import solve_sqp
    result = solve_sqp(nlp, e.params["optimise"].sqp_settings())
    assert result.converged, result.message
    assert result.x[layout.d] < -0.5 * st.step_m


def _run(duration, x_start, x_end, fell=False):
    q = np.zeros((3, 9))
    q[:, 0] = [x_start, 0.5 * (x_start + x_end), x_end]
    return SimpleNamespace(duration_s=duration, q=q, fell=fell)


def test_a_backward_walk_counts_the_periods_it_walked_backwards():
    period, travel = 0.6, -0.12
    assert walked_cycles(_run(6.0, 0.0, -1.2), 0, period, travel)[:2] == (10, -1.2)   # 10 periods back
    n, moved, speed = walked_cycles(_run(6.0, 0.0, -0.6), 0, period, travel)        # half the pace
    assert (n, moved, round(speed, 6)) == (5, -0.6, 0.5)
    assert walked_cycles(_run(6.0, 0.0, 1.2), 0, period, travel)[0] == 0      # went forward instead
    assert walked_cycles(_run(6.0, 0.0, -0.001), 0, period, travel)[0] == 0   # stood
    assert walked_cycles(_run(1.3, 0.0, -0.26, fell=True), 0, period, travel)[0] == 2


def test_a_runs_travel_per_period_shows_a_period_that_went_forward():
    t = np.linspace(0.0, 3.0, 301)
    q = np.zeros((301, 9))
    q[:, 0] = -0.1 * t / 0.6                      # 5 periods of 0.6 s, each −0.1 m
    assert period_travels(SimpleNamespace(t_s=t, q=q), 0, 0.6) == pytest.approx([-0.1] * 5)
    q[:, 0] = np.interp(t, [0.0, 1.2, 1.8, 3.0], [0.0, -0.2, -0.17, -0.37])   # the 3rd: +0.03 m
    per = period_travels(SimpleNamespace(t_s=t, q=q), 0, 0.6)
    assert per == pytest.approx([-0.1, -0.1, 0.03, -0.1, -0.1]) and per.max() > 0.0
    assert period_travels(SimpleNamespace(t_s=t[:20], q=q[:20]), 0, 0.6).size == 0   # no whole period


def test_the_backward_rows_fail_a_forward_cycle_a_lifted_heel_and_a_schedule_without_rollers():
    from pipeline.report.recorded_walk_criteria import backward_criteria
    from pipeline.report.recorded_walk_part import RecordedReportParams
    params = RecordedReportParams()

    def rows(travel_m, heights):
        out = backward_criteria(params, SimpleNamespace(travel_m=travel_m), SimpleNamespace(roller_height_m=heights))
        return {c.id: c.passed for c in out}

    assert rows(-0.103, {"left_heel": 1.4e-13, "right_heel": 2e-13}) == {
        "motion.travel_backward": True, "motion.sliding_heel_height": True}
    assert rows(0.05, {"left_heel": 1e-13})["motion.travel_backward"] is False
    assert rows(-1e-7, {"left_heel": 1e-13})["motion.travel_backward"] is False      # in place
    assert rows(-0.1, {"left_heel": 1e-13, "right_heel": 2e-6})["motion.sliding_heel_height"] is False
    assert rows(-0.1, {})["motion.sliding_heel_height"] is False                      # nothing slid


def test_pybullet_loads_biped7s_urdf_for_the_moonwalk_with_frictionless_heels():
    from pipeline.sim.multibody_bullet import BulletWorld
    with BulletWorld("biped7_moonwalk") as world:
        assert world.lateral_friction("left_heel") == 0.0 == world.lateral_friction("right_heel")
        assert world.lateral_friction("left_toe") == 0.8 == world.lateral_friction("right_toe")
    with BulletWorld("biped7") as world:
        assert world.lateral_friction("left_heel") == 0.8
