"""Claims about strides from the feet and the checks on what the two-link import assumes, on the
bundled DeepMimic clips and on the recorded trial (TRC through the marker mapping)."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import InputError
from stages.import_motion import ImportParams, import_motion
from tests.test_mocap_trc import TRIAL, needs_trial

TRIAL_MARKERS = {
    "head_top": ["R.Shoulder", "L.Shoulder"], "belly": ["R.ASIS", "L.ASIS", "R.PSIS", "L.PSIS"],
    "right_toe": "R.Toe", "left_toe": "L.Toe", "right_heel": "R.Heel", "left_heel": "L.Heel",
    "right_hip": ["R.ASIS", "R.PSIS"], "left_hip": ["L.ASIS", "L.PSIS"],
}
"""The mapping of ``assets/experiments/tapdance-small-trc-walk.toml``."""


def _refusal(**kwargs) -> InputError:
    with pytest.raises(InputError) as err:
        import_motion(ImportParams(**kwargs))
    return err.value


def test_run_imports_at_8_harmonics_with_the_switches_nearest_the_feet():
    motion, s = import_motion(ImportParams(clip="humanoid3d_run"))
    assert s["cycle"] == "the whole loop" and s["theta1_crossings"] == 6
    assert motion.period_s == pytest.approx(24 * 0.033332, abs=1e-9)
    # the feet hand the weight to the right at 0.700 s and to the left at 0.300 s
    np.testing.assert_allclose(motion.switch_times_s, [0.6183, 0.2183], atol=1e-4)
    assert motion.stance_agreement == pytest.approx(0.75, abs=1e-12)
    # stance follows the two switches, not θ1's six crossings
    assert np.count_nonzero(np.diff(motion.stance)) == 2
    assert s["heading_turn_deg"] == pytest.approx(8.7, abs=0.1)


def test_spin_is_refused_as_a_turning_body():
    err = _refusal(clip="humanoid3d_spin")
    assert err.field == "heading" and "the body turns" in str(err)
    assert "221°" in str(err) and "max_turn_deg = 45°" in str(err)


def test_dance_a_turns_round_within_its_one_stride():
    err = _refusal(clip="humanoid3d_dance_a")
    assert err.field == "heading" and "371°" in str(err)


def test_dance_b_sways_against_its_feet_and_is_refused_by_stance_agreement():
    err = _refusal(clip="humanoid3d_dance_b")
    assert err.field == "stance_agreement" and "31.6 %" in str(err) and "57 frames" in str(err)
    # with the check relaxed it imports: the best-closing of its two strides, 0.950 s
    motion, s = import_motion(ImportParams(clip="humanoid3d_dance_b", min_stance_agreement=0.3))
    assert s["strides_found"] == 2 and s["cycle"] == "the best-closing stride (0 of 2)"
    assert motion.period_s == pytest.approx(0.950, abs=1e-3)


def test_jump_never_leans_to_the_left_and_is_refused_as_not_swaying():
    err = _refusal(clip="humanoid3d_jump")
    assert err.field == "theta1" and "never rises" in str(err) and "does not sway" in str(err)


def test_crawl_is_not_upright_on_its_feet():
    err = _refusal(clip="humanoid3d_crawl")
    assert err.field == "theta1" and "not upright" in str(err) and "-40°" in str(err)


def test_a_stride_index_past_the_strides_found_is_refused():
    err = _refusal(clip="humanoid3d_dance_b", stride=2, min_stance_agreement=0.0)
    assert err.field == "stride" and "the clip has 2 (0 … 1)" in str(err)


def test_the_walk_taken_as_a_stride_from_the_feet_is_the_same_cycle_shifted():
    whole, _ = import_motion(ImportParams())
    cut, s = import_motion(ImportParams(stride="first"))
    # the loop's one stride starts where the right foot takes the weight (frame 37) and runs
    # across the loop's end: the same 38 frames, 1.267 s, 37 frames later
    assert s["cycle"] == "the first stride" and s["first_frame"] == 37
    assert cut.period_s == pytest.approx(whole.period_s, abs=1e-12)
    shift = whole.frame_t_s[37]
    np.testing.assert_allclose(cut.evaluate(np.array([0.1, 0.5])), whole.evaluate(np.array([0.1, 0.5]) + shift),
                               atol=1e-9)


@needs_trial
def test_the_recorded_trial_imports_one_stride_between_right_heel_strikes():
    motion, s = import_motion(ImportParams(format="trc", clip=str(TRIAL), markers=TRIAL_MARKERS))
    # right foot takes the weight at file frames 35 and 144: one stride of 109 frames, 1.09 s
    assert s["first_frame"] == 35 and s["frames"] == 109 and s["strides_found"] == 1
    assert motion.period_s == pytest.approx(1.09, abs=1e-9)
    assert s["theta1_crossings"] == 2
    np.testing.assert_allclose(motion.switch_times_s, [0.1193, 0.5637], atol=1e-4)
    assert motion.stance_agreement == pytest.approx(90 / 109, abs=1e-12)
    amp = np.degrees(0.5 * np.ptp(motion.theta_rad, axis=0))
    np.testing.assert_allclose(amp, [3.12, 2.96], atol=0.01)


@needs_trial
def test_a_mapping_to_a_marker_the_trial_lacks_lists_its_markers():
    from pipeline.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match="R.Heel"):
        import_motion(ImportParams(format="trc", clip=str(TRIAL), markers={**TRIAL_MARKERS, "head_top": "HEAD"}))
