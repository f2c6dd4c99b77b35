"""Claims about the recorded walk on biped7 (stages ``import_markers`` and ``gait_schedule``, the
``biped`` chain), on the OpenSim trial in ../shared/data/mocap:

- the stride between the two right heel strikes (frames 28–141, 1.13 s) is Froude-scaled to the
  robot's leg (0.839 m → 0.2625 m: time × 0.559, 0.632 s);
- retargeted onto the robot's body, the points that are down stay on the floor and do not slide
  (within 3e-5 m) while the angles move by at most 3.5° from the human's;
- the heel and toe tracks give five modes: right heel + left toe, right heel, right flat, right
  toe + left heel, left flat, travelling forward.
"""
from __future__ import annotations

import numpy as np
import pytest

import recorded_walk
from recorded_walk import Ctx, needs_data


@pytest.fixture(scope="module")
def experiment():
    return recorded_walk.experiment()


@pytest.fixture(scope="module")
def cycle(experiment):
    return recorded_walk.stride(experiment)


@needs_data
def test_the_stride_is_froude_scaled_to_the_robots_leg(cycle):
    assert cycle.human_period_s == pytest.approx(1.13, abs=1e-9)
    assert cycle.human_leg_m == pytest.approx(0.839, abs=0.001)
    assert cycle.robot_leg_m == pytest.approx(0.2625, abs=1e-4)
    assert cycle.time_scale == pytest.approx(np.sqrt(cycle.robot_leg_m / cycle.human_leg_m), rel=1e-12)
    assert cycle.period_s == pytest.approx(0.632, abs=0.001)
    assert np.max(cycle.fit_rms_rad) < np.radians(0.6)          # 0.52° measured (left knee)
    assert cycle.ik_residual_rms_m < 0.009


@needs_data
def test_the_retargeting_keeps_the_down_points_on_the_floor_and_the_angles_near_the_human(cycle):
    from pipeline.dynamics.point_kinematics import PointEvaluator
    from pipeline.robots.multibody import load_multibody
    robot = load_multibody("biped7")
    t = cycle.frame_t_s
    q = cycle.configuration(t)
    moved = np.degrees(np.abs(cycle.frame_theta_rad - cycle.frame_human_rad))
    assert moved.max() < 3.5                                       # 3.3° measured (pitch)
    frames = tuple(robot.contact_frame[p] for p in cycle.contact_points)
    assert q.shape == (t.size, robot.nq)
    p = PointEvaluator(robot, frames).evaluate(q, derivatives=False).p
    height = np.abs(p[..., 2][cycle.frame_contact])
    assert height.max() < 0.0085    # 8.0 mm: the 8-harmonic series of the frames (each within 3e-5 m)


@needs_data
def test_the_heel_and_toe_tracks_give_five_modes_travelling_forward(cycle, experiment):
    schedule = recorded_walk.schedule(experiment, cycle)
    assert [m.name for m in schedule.modes] == ["right heel + left toe", "right heel", "right flat",
                                                "right toe + left heel", "left flat"]
    assert schedule.modes[2].kinds == ("point", "roller") and schedule.travel == "forward"
    np.testing.assert_allclose(schedule.durations_s, [0.101, 0.039, 0.168, 0.101, 0.224], atol=0.001)
    assert schedule.durations_s.sum() == pytest.approx(cycle.period_s)


@needs_data
def test_pca_keeps_three_of_the_five_motion_joints_as_the_thesis_does(cycle, experiment):
    from stages import reduce
    basis = reduce.run_recorded(experiment.params["reduce"], {"import_markers": cycle}, Ctx())
    assert basis.variables == ("right_knee", "right_hip", "pitch", "left_hip", "left_knee")
    assert basis.rank == 3 and basis.basis.shape == (5, 3)
    np.testing.assert_allclose(basis.energy, [0.384, 0.714, 0.9957, 0.9997, 1.0], atol=5e-4)
    # the rank-3 reconstruction of the stride: measured max 2.84°, the 0.43 % of energy left out
    rebuilt = basis.mean + basis.coordinates @ basis.basis.T
    assert np.max(np.abs(rebuilt - cycle.theta_rad)) < np.radians(3.0)


@needs_data
def test_the_reduced_walk_experiment_constrains_the_angles_to_the_subspace(cycle):
    from pipeline.optimise.transcription import build_transcription
    from stages import reduce
    e = recorded_walk.experiment("biped-walk-reduced")
    assert e.params["optimise"].use_reduced_coordinates
    basis = reduce.run_recorded(e.params["reduce"], {"import_markers": cycle}, Ctx())
    problem, x0 = recorded_walk.problem(e, cycle, samples=12, subspace=(basis.basis, basis.mean))
    nlp, _ = build_transcription(problem, x0)
    rows = [label for label in nlp.eq_labels if label.startswith("subspace[k=0,")]
    # 5 angles in a 3-D subspace: the projector onto its complement has rank 2, written as 5 rows
    assert 2 <= len(rows) <= 5
    assert sum(label.startswith("subspace[") for label in nlp.eq_labels) == len(rows) * problem.grid.knots
