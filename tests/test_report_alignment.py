"""Claims about fig. 5.1's time axis: the human's curve is drawn over the robot's cycle window,
which starts at the left→right switch, so both line up whatever the switch instant."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from pipeline.report.figures import human_over_robot_cycle, switch_lines_s
from tests.synthetic_motion import PERIOD, sinusoid, synthetic_human


def test_the_human_is_evaluated_on_the_robots_window_starting_at_its_switch():
    human = synthetic_human()
    t0 = 0.63  # a late left→right switch, as on the run clip
    robot = SimpleNamespace(t_s=t0 + np.linspace(0.0, PERIOD, 31), period_s=PERIOD,
                            switch_times_s=np.array([t0, t0 + 0.4 - PERIOD]))
    t, theta = human_over_robot_cycle(human, robot)
    assert t[0] == t0 and t[-1] == t0 + PERIOD
    np.testing.assert_allclose(theta, sinusoid(t), atol=1e-12)
    _, acc = human_over_robot_cycle(human, robot, derivative=2)
    np.testing.assert_allclose(acc, sinusoid(t, 2), atol=1e-9)


def test_switch_lines_fall_inside_the_window_even_when_the_right_to_left_switch_comes_first():
    robot = SimpleNamespace(t_s=0.618 + np.linspace(0.0, 0.8, 11), period_s=0.8,
                            switch_times_s=np.array([0.618, 0.218]))
    np.testing.assert_allclose(switch_lines_s(robot), [0.618, 1.018, 1.418], atol=1e-12)
