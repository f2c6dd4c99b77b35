"""Figs. 4.14 / 5.6 on the core (``pipeline.report.orbit_figure``): the orbit in two joints'
positions and the first one's velocity, against the field's PyBullet run, and how far the run's
last periods stay from it."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.report.orbit_figure import FIG_ORBIT, fig_orbit, orbit_axes, orbit_distance
from pipeline.robots.multibody import load_multibody


def test_the_axes_are_the_descriptions_motion_joints_the_thesis_theta1_theta2_and_theta1_dot():
    tap = load_multibody("tapdance_small")
    assert orbit_axes(tap) == (("tilt [rad]", 2), ("head_joint [rad]", 3), ("tilt velocity [rad/s]", 6))
    biped = load_multibody("biped7")            # its retargeting names the right knee, then the right hip
    assert orbit_axes(biped) == (("right_knee [rad]", 7), ("right_hip [rad]", 6),
                                 ("right_knee velocity [rad/s]", 16))


def test_the_distance_is_in_units_of_each_axis_amplitude():
    phase = np.linspace(0.0, 2.0 * np.pi, 2001)
    orbit = np.stack([2.0 * np.cos(phase), 0.5 * np.sin(phase), np.zeros_like(phase)], axis=1)
    amplitude = np.array([2.0, 0.5, 1.0])
    assert orbit_distance(orbit, orbit[::7], amplitude) == pytest.approx(0.0, abs=1e-12)
    wider = orbit * np.array([1.1, 1.1, 1.0])               # 10 % out on both moving axes
    assert orbit_distance(orbit, wider[::7], amplitude) == pytest.approx(0.1, abs=1e-4)
    lifted = orbit + np.array([0.0, 0.0, 0.3])               # 0.3 of the third axis's unit amplitude
    assert orbit_distance(orbit, lifted, amplitude) == pytest.approx(0.3, abs=1e-9)
    assert np.isnan(orbit_distance(orbit, orbit[:0], amplitude))


def test_the_figure_draws_the_orbit_and_the_run_and_says_how_far_the_run_stays(tmp_path):
    robot = load_multibody("tapdance_small")
    k = np.linspace(0.0, 2.0 * np.pi, 201)
    q = np.zeros((201, 4))
    v = np.zeros((201, 4))
    q[:, 2], q[:, 3], v[:, 2] = 0.1 * np.sin(k), 0.4 * np.sin(k + 1.0), 0.5 * np.cos(k)
    trajectory = SimpleNamespace(q=q, v=v, period_s=1.0)
    t = np.arange(0.0, 10.0, 0.01)
    w = 2.0 * np.pi * t
    run_q, run_v = np.zeros((t.size, 4)), np.zeros((t.size, 4))
    run_q[:, 2], run_q[:, 3], run_v[:, 2] = 0.1 * np.sin(w), 0.4 * np.sin(w + 1.0), 0.5 * np.cos(w)
    run = SimpleNamespace(q=run_q, v=run_v, t_s=t, fell=False, fall_time_s=float("nan"))
    validation = SimpleNamespace(runs={"field": (SimpleNamespace(cycles=10, run=run),)}, cycles_asked=10)
    ((name, caption),) = fig_orbit(trajectory, validation, robot, tmp_path)
    assert name == FIG_ORBIT and (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert caption.startswith("Figs. 4.14 / 5.6 — the orbit of tapdance_small in (tilt [rad], head_joint [rad], "
                              "tilt velocity [rad/s])")
    assert "10 cycles in 10 periods, no fall" in caption
    distance = float(caption.split("periods ")[-1].split(" of the amplitudes")[0])
    assert distance < 0.01                      # the run is on the orbit, to the knots' spacing
    assert fig_orbit(trajectory, None, robot, tmp_path) == []
