"""Claims about importing the DeepMimic walk into the human two-link model (thesis ch. 4, fig. 4.3)."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import InputError, UnknownNameError
from pipeline.mocap.deepmimic import DeepMimicImporter, bundled_clips, locate_clip
from pipeline.mocap.fourier import cycle_frames, fit_fourier, resample, switch_times, zero_crossings
from pipeline.mocap.importer import IMPORTERS, MotionClip, get_importer
from pipeline.mocap.markers import frame_markers, virtual_marker_set
from pipeline.mocap.strides import find_strides
from pipeline.mocap.motion import MARKERS, HumanMotion
from pipeline.mocap.two_link import stance_agreement, two_link_angles
from stages.import_motion import STAGE, ImportParams, import_motion, run

DEG = np.pi / 180.0
WALK_PERIOD_S = 38 * 0.033332  # 38 frame intervals; the 39th frame (duration 0) closes the cycle


@pytest.fixture(scope="module")
def walk() -> tuple[HumanMotion, dict]:
    return import_motion(ImportParams())


@pytest.fixture(scope="module")
def walk_clip() -> MotionClip:
    return DeepMimicImporter().read(locate_clip("humanoid3d_walk"))


class _Ctx:
    experiment = "test"
    report_dir = None

    def __init__(self) -> None:
        self.lines: list[str] = []

    def log(self, message: str) -> None:
        self.lines.append(message)


# --- the reader -------------------------------------------------------------------------------

def test_walk_clip_reads_as_39_frames_of_12_joints_with_unit_quaternions(walk_clip):
    assert walk_clip.source == "data/motions/humanoid3d_walk.txt"
    assert walk_clip.loop == "wrap" and walk_clip.up_axis == "y" and walk_clip.skeleton_scale == 0.25
    assert walk_clip.n_frames == 39
    assert len(walk_clip.joint_names) == 12
    assert walk_clip.joint_rotations["right_knee"].shape == (39, 1)
    assert walk_clip.joint_rotations["right_hip"].shape == (39, 4)
    np.testing.assert_allclose(np.linalg.norm(walk_clip.root_orientation_xyzw, axis=1), 1.0, atol=1e-12)
    # file order w x y z → stored x y z w: frame 0's root quaternion starts with w = 0.998678
    assert walk_clip.root_orientation_xyzw[0, 3] == pytest.approx(0.998678, abs=1e-5)
    assert walk_clip.duration_s == pytest.approx(WALK_PERIOD_S, abs=1e-9)


def test_registry_knows_deepmimic_and_lists_formats_for_an_unknown_one():
    assert "deepmimic" in IMPORTERS
    assert isinstance(get_importer("deepmimic"), DeepMimicImporter)
    with pytest.raises(UnknownNameError, match="deepmimic"):
        get_importer("bvh")


def test_bundled_clips_include_walk_and_run_but_not_the_quadruped():
    clips = bundled_clips()
    assert {"humanoid3d_walk", "humanoid3d_run"} <= set(clips)
    assert "laikago_walk" not in clips
    assert locate_clip("humanoid3d_walk.txt") == locate_clip("humanoid3d_walk")


# --- markers ----------------------------------------------------------------------------------

def test_markers_stack_head_over_belly_over_toes_and_toes_touch_the_floor(walk_clip):
    m = frame_markers(walk_clip)
    assert m.positions_m.shape == (39, len(MARKERS), 3)
    np.testing.assert_allclose(m.heading_file, [1.0, 0.0, 0.0], atol=1e-9)  # the walk goes along +x
    z = m.positions_m[..., 2]
    assert np.all((z[:, 0] > 1.55) & (z[:, 0] < 1.62))  # head top [m]
    assert np.all((z[:, 1] > 0.90) & (z[:, 1] < 0.96))  # belly [m]
    # the flat stance foot's toe edge rests 9.6 mm above the y = 0 ground; swing lifts it ≤ 12.2 cm
    assert m.toe_height_m.min() == pytest.approx(0.0096, abs=0.001)
    assert 0.11 < m.toe_height_m.max() < 0.13
    # right toe on the body's right (−y), left toe on the left (+y), at every frame
    assert np.all(m.positions_m[:, MARKERS.index("right_toe"), 1] < 0.0)
    assert np.all(m.positions_m[:, MARKERS.index("left_toe"), 1] > 0.0)


def test_leg_link_tilting_right_gives_positive_theta1_and_upright_head_gives_opposite_theta2():
    # belly 5 cm right of the toes' midpoint at 0.9 m height; head straight above the toes' midpoint
    markers = np.array([[[0.0, 0.0, 1.6], [0.0, -0.05, 0.9], [0.0, -0.1, 0.0], [0.0, 0.1, 0.0]]])
    theta = two_link_angles(markers)[0]
    assert theta[0] == pytest.approx(np.arctan2(0.05, 0.9), abs=1e-12)
    assert theta[1] == pytest.approx(np.arctan2(-0.05, 0.7) - np.arctan2(0.05, 0.9), abs=1e-12)


# --- the walk's two-link motion -----------------------------------------------------------------

def test_walk_cycle_is_38_frames_over_1_267_s(walk):
    motion, summary = walk
    assert summary["frames"] == 38
    assert motion.period_s == pytest.approx(WALK_PERIOD_S, abs=1e-9)
    assert motion.frame_t_s.shape == (38,) and motion.frame_t_s[-1] == pytest.approx(37 * 0.033332)
    assert motion.t_s.shape == (200,) and motion.t_s[1] == pytest.approx(WALK_PERIOD_S / 200)


def test_walk_switches_stance_twice_per_cycle_half_a_period_apart(walk):
    motion, _ = walk
    rising, falling = motion.switch_times_s
    assert rising == pytest.approx(0.0098, abs=0.01)   # left → right at the start of the clip
    assert falling == pytest.approx(0.6431, abs=0.01)  # right → left at the mirror seam (frames 18/19)
    assert falling - rising == pytest.approx(motion.period_s / 2, abs=0.005)
    counts = dict(zip(*np.unique(motion.stance, return_counts=True)))
    assert counts[1] == pytest.approx(100, abs=2) and counts[-1] == pytest.approx(100, abs=2)


def test_theta1_sways_about_4_4_degrees_and_theta2_a_little_more(walk):
    motion, _ = walk
    amp = 0.5 * (motion.theta_rad.max(axis=0) - motion.theta_rad.min(axis=0)) / DEG
    assert 3.0 < amp[0] < 8.0  # measured 4.43°
    assert 3.0 < amp[1] < 8.0  # measured 5.14°
    assert amp[1] > amp[0]
    np.testing.assert_allclose(motion.theta_rad.mean(axis=0), 0.0, atol=0.1 * DEG)


def test_theta1_and_theta2_are_in_counter_phase(walk):
    motion, _ = walk
    assert np.corrcoef(motion.theta_rad.T)[0, 1] < -0.95  # measured −0.98
    assert np.corrcoef(motion.frame_theta_rad.T)[0, 1] < -0.95


def test_the_weight_bearing_foot_is_the_one_sign_theta1_gives_on_36_of_38_frames(walk):
    motion, _ = walk
    # thesis convention (right stance when θ1 > 0) holds; the two misses are the frames next to
    # each switch (19 and 37) where the feet hand the weight over one frame apart from θ1's sign
    assert motion.stance_agreement == pytest.approx(36 / 38, abs=1e-12)
    clip = DeepMimicImporter().read(locate_clip("humanoid3d_walk"))
    feet = find_strides(virtual_marker_set(clip).frames(0, 38), cyclic=True, period_s=clip.duration_s).stance
    np.testing.assert_array_equal(np.nonzero(feet != np.where(motion.frame_theta_rad[:, 0] >= 0, 1, -1))[0],
                                  [19, 37])
    assert stance_agreement(motion.frame_theta_rad, feet) == pytest.approx(36 / 38, abs=1e-12)
    assert stance_agreement(-motion.frame_theta_rad, feet) == pytest.approx(2 / 38, abs=1e-12)


def test_fourier_series_reproduces_the_frame_angles_within_a_degree(walk):
    motion, summary = walk
    err = motion.evaluate(motion.frame_t_s) - motion.frame_theta_rad
    rms = np.sqrt(np.mean(err ** 2, axis=0)) / DEG
    assert rms[0] < 0.3 and rms[1] < 0.1           # measured 0.25°, 0.08° with H = 8
    assert np.abs(err).max() / DEG < 0.8             # measured 0.71°, at the clip's mirror seams
    np.testing.assert_allclose(summary["fit_rms_rad"] / DEG, rms, rtol=1e-9)


def test_resampled_rates_are_the_series_derivatives(walk):
    motion, _ = walk
    np.testing.assert_allclose(motion.evaluate(motion.t_s, 0), motion.theta_rad, atol=1e-12)
    np.testing.assert_allclose(motion.evaluate(motion.t_s, 1), motion.theta_dot_rad_s, atol=1e-10)
    np.testing.assert_allclose(motion.evaluate(motion.t_s, 2), motion.theta_ddot_rad_s2, atol=1e-9)


# --- the Fourier machinery on known signals --------------------------------------------------------

def test_spectral_derivatives_of_a_known_sinusoid_are_exact_to_1e_10():
    period = 1.3
    w = 2 * np.pi / period
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(0.0, period, 40))  # non-uniform frame times
    f = lambda t: 0.2 + 0.1 * np.sin(w * t + 0.4) + 0.05 * np.cos(3 * w * t)
    df = lambda t: 0.1 * w * np.cos(w * t + 0.4) - 0.15 * w * np.sin(3 * w * t)
    ddf = lambda t: -0.1 * w ** 2 * np.sin(w * t + 0.4) - 0.45 * w ** 2 * np.cos(3 * w * t)
    fit = fit_fourier(t, f(t)[:, None], period, harmonics=5)
    ts, th, thd, thdd = resample(fit, 200)
    np.testing.assert_allclose(th[:, 0], f(ts), atol=1e-10)
    np.testing.assert_allclose(thd[:, 0], df(ts), atol=1e-10)
    np.testing.assert_allclose(thdd[:, 0], ddf(ts), atol=1e-10)
    assert fit.residual_rms[0] < 1e-12


def test_switch_times_of_a_shifted_sine_are_found_to_1e_12():
    period = 2.0
    w = np.pi
    t = np.linspace(0.0, period, 30, endpoint=False)
    fit = fit_fourier(t, np.sin(w * (t - 0.3))[:, None], period, harmonics=3)
    np.testing.assert_allclose(switch_times(fit), [0.3, 1.3], atol=1e-12)


def test_four_zero_crossings_per_cycle_raise_an_input_error_saying_how_many():
    t = np.linspace(0.0, 1.0, 30, endpoint=False)
    fit = fit_fourier(t, np.sin(4 * np.pi * t + 0.1)[:, None], 1.0, harmonics=3)
    assert zero_crossings(fit)[0].size == 4
    with pytest.raises(InputError, match="found 4") as err:
        switch_times(fit, file="clip.txt")
    assert err.value.file == "clip.txt" and err.value.field == "theta1"


def test_cycle_drops_a_zero_duration_closing_frame_and_keeps_a_positive_one():
    t, n, period = cycle_frames(np.array([0.1, 0.1, 0.1, 0.0]))
    assert n == 3 and period == pytest.approx(0.3) and np.allclose(t, [0.0, 0.1, 0.2])
    t, n, period = cycle_frames(np.array([0.1, 0.1, 0.1, 0.1]))
    assert n == 4 and period == pytest.approx(0.4) and np.allclose(t, [0.0, 0.1, 0.2, 0.3])


# --- the stage ------------------------------------------------------------------------------------

def test_stage_runs_logs_one_line_and_fills_every_field():
    ctx = _Ctx()
    motion = run(ImportParams(samples_per_cycle=100, harmonics=10), {}, ctx)
    assert STAGE.name == "import" and STAGE.inputs == () and STAGE.output is HumanMotion
    assert len(ctx.lines) == 2 and "stance agreement 0.947" in ctx.lines[1]
    assert "cycle the whole loop from frame 0 (1 strides found" in ctx.lines[0]
    assert motion.theta_rad.shape == motion.theta_dot_rad_s.shape == (100, 2)
    assert motion.stance.dtype == np.int8 and motion.stance.shape == (100,)
    assert motion.fourier_cos.shape == motion.fourier_sin.shape == (11, 2)
    assert motion.frame_markers_m.shape == (38, 4, 3) and motion.frame_toe_height_m.shape == (38, 2)
    assert motion.human_torque_nm.shape == (100,)
    np.testing.assert_array_equal(motion.stance, np.where(motion.theta_rad[:, 0] >= 0, 1, -1))


def test_stage_reads_a_clip_given_as_a_path(tmp_path):
    src = locate_clip("humanoid3d_walk")
    path = tmp_path / "walk_copy.txt"
    path.write_text(src.read_text())
    motion, _ = import_motion(ImportParams(clip=str(path)))
    assert motion.source == str(path)
    assert motion.stance_agreement == pytest.approx(36 / 38)
