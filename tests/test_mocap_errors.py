"""Claims about malformed motion input: every error names the file, the frame and the field."""
from __future__ import annotations

import json
import math

import pytest

from pipeline.errors import InputError, ParamError, UnknownNameError
from pipeline.mocap.deepmimic import COLUMNS, DeepMimicImporter, locate_clip
from stages.import_motion import ImportParams, import_motion


@pytest.fixture(scope="module")
def walk_doc() -> dict:
    return json.loads(locate_clip("humanoid3d_walk").read_text())


def _write(tmp_path, doc, name="bad.txt") -> str:
    path = tmp_path / name
    path.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return str(path)


def _read_error(path: str, **options) -> InputError:
    with pytest.raises(InputError) as err:
        DeepMimicImporter(**options).read(path)
    return err.value


def _assert_names(err: InputError, file: str, frame: int | None, field: str | None) -> None:
    assert (err.file, err.frame, err.field) == (file, frame, field)
    text = str(err)
    assert f"file {file}" in text
    if frame is not None:
        assert f"frame {frame}" in text
    if field is not None:
        assert f"field {field}" in text


def _with_value(doc: dict, frame: int, field: str, value) -> dict:
    bad = json.loads(json.dumps(doc))
    bad["Frames"][frame][COLUMNS.index(field)] = value
    return bad


def test_the_44_columns_are_named_after_the_joints():
    assert len(COLUMNS) == 44
    assert COLUMNS[:8] == ("duration", "root.x", "root.y", "root.z", "root.qw", "root.qx", "root.qy", "root.qz")
    assert COLUMNS[16:21] == ("right_hip.qw", "right_hip.qx", "right_hip.qy", "right_hip.qz", "right_knee.angle")
    assert COLUMNS[-1] == "left_elbow.angle"


def test_truncated_file_names_the_frame_and_field_being_read(tmp_path, walk_doc):
    head = ",\n".join(json.dumps(f) for f in walk_doc["Frames"][:10])
    text = '{"Loop": "wrap", "Frames": [\n' + head + ",\n[0.033332, 0.5, 0.84"
    path = _write(tmp_path, text)
    err = _read_error(path)
    _assert_names(err, path, 10, "root.y")
    assert "not valid JSON" in str(err)


def test_real_clip_cut_in_half_is_reported_inside_its_frames(tmp_path):
    text = locate_clip("humanoid3d_walk").read_text()
    path = _write(tmp_path, text[: len(text) // 2])
    err = _read_error(path)
    assert err.file == path and 15 <= err.frame <= 22 and err.field in COLUMNS


def test_not_json_at_all_names_the_file(tmp_path):
    path = _write(tmp_path, "HIERARCHY\nROOT Hips\n")
    _assert_names(_read_error(path), path, None, None)


def test_missing_frames_and_missing_loop_name_the_key(tmp_path, walk_doc):
    path = _write(tmp_path, {"Loop": "wrap"}, "no_frames.txt")
    _assert_names(_read_error(path), path, None, "Frames")
    path = _write(tmp_path, {"Frames": walk_doc["Frames"]}, "no_loop.txt")
    _assert_names(_read_error(path), path, None, "Loop")


def test_unknown_loop_mode_lists_the_valid_ones(tmp_path, walk_doc):
    path = _write(tmp_path, {"Loop": "mirror", "Frames": walk_doc["Frames"]})
    err = _read_error(path)
    _assert_names(err, path, None, "Loop")
    assert "wrap" in str(err) and "none" in str(err)


def test_wrong_frame_width_says_expected_44_and_got_43(tmp_path, walk_doc):
    bad = json.loads(json.dumps(walk_doc))
    bad["Frames"][7] = bad["Frames"][7][:43]
    path = _write(tmp_path, bad)
    err = _read_error(path)
    _assert_names(err, path, 7, "Frames")
    assert "expected 44" in str(err) and "got 43" in str(err)


def test_non_numeric_value_names_its_column(tmp_path, walk_doc):
    path = _write(tmp_path, _with_value(walk_doc, 3, "right_knee.angle", "bent"))
    err = _read_error(path)
    _assert_names(err, path, 3, "right_knee.angle")
    assert "'bent'" in str(err)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_name_frame_and_quaternion_component(tmp_path, walk_doc, value):
    path = _write(tmp_path, _with_value(walk_doc, 5, "right_hip.qx", value))  # json writes NaN/Infinity
    err = _read_error(path)
    _assert_names(err, path, 5, "right_hip.qx")
    assert "non-finite" in str(err)


def test_zero_duration_inside_the_clip_is_rejected(tmp_path, walk_doc):
    path = _write(tmp_path, _with_value(walk_doc, 4, "duration", 0.0))
    err = _read_error(path)
    _assert_names(err, path, 4, "duration")
    assert "positive" in str(err)


def test_negative_duration_on_the_closing_frame_is_rejected(tmp_path, walk_doc):
    path = _write(tmp_path, _with_value(walk_doc, 38, "duration", -0.01))
    _assert_names(_read_error(path), path, 38, "duration")


def _scaled_quaternion(walk_doc, frames_and_scales) -> dict:
    bad = json.loads(json.dumps(walk_doc))
    col = COLUMNS.index("left_ankle.qw")
    for frame, scale in frames_and_scales:
        bad["Frames"][frame][col:col + 4] = [scale * v for v in bad["Frames"][frame][col:col + 4]]
    return bad


def test_quaternion_off_unit_beyond_the_tolerance_names_the_joint_frame_and_bound(tmp_path, walk_doc):
    path = _write(tmp_path, _scaled_quaternion(walk_doc, [(12, 1.01)]))
    err = _read_error(path, quat_norm_tolerance=0.005)
    _assert_names(err, path, 12, "left_ankle")
    assert "norm 1.010000" in str(err) and "quat_norm_tolerance 0.005" in str(err)
    # the default bound (0.1) refuses 1.2
    err = _read_error(_write(tmp_path, _scaled_quaternion(walk_doc, [(3, 1.2)])))
    assert err.frame == 3 and "norm 1.20000" in str(err)


def test_quaternions_within_the_tolerance_are_renormalised_with_a_count_and_the_worst(tmp_path, walk_doc):
    bad = _scaled_quaternion(walk_doc, [(5, 0.99), (12, 1.03), (20, 1.0005)])
    clip = DeepMimicImporter().read(_write(tmp_path, bad))
    for k in (5, 12, 20):
        assert abs(sum(v * v for v in clip.joint_rotations["left_ankle"][k]) - 1.0) < 1e-12
    # 1.0005 is rounding (≤ 1e-3): renormalised silently; the two others are counted
    assert clip.warnings == ("2 quaternions off unit norm by more than 0.001 renormalised; worst: "
                             "frame 12 left_ankle norm 1.0300",)
    assert DeepMimicImporter().read(locate_clip("humanoid3d_walk")).warnings == ()


def test_bundled_clips_off_unit_norm_pass_or_fail_at_the_default_bound():
    # jump: 31 quaternions off by up to 0.017 (frame 101 left_shoulder): renormalised with a warning
    jump = DeepMimicImporter().read(locate_clip("humanoid3d_jump"))
    assert jump.warnings == ("31 quaternions off unit norm by more than 0.001 renormalised; worst: "
                             "frame 101 left_shoulder norm 0.9830",)
    # kick: right_hip reaches a norm of 0.583 — not a rounded unit quaternion
    with pytest.raises(InputError, match="worst in the clip 0.4166") as err:
        DeepMimicImporter().read(locate_clip("humanoid3d_kick"))
    assert err.value.field == "right_hip"


def test_a_clip_of_another_skeleton_says_so_and_names_the_expected_one(tmp_path, walk_doc):
    from pathlib import Path

    import pybullet_data

    laikago = Path(pybullet_data.getDataPath()) / "data" / "motions" / "laikago_walk.txt"
    err = _read_error(str(laikago))
    assert err.field == "Frames" and err.frame is None
    assert "every frame has 20 numbers" in str(err) and "another skeleton" in str(err)
    assert "humanoid/humanoid.urdf" in str(err)


def test_three_frames_are_too_few(tmp_path, walk_doc):
    path = _write(tmp_path, {"Loop": "wrap", "Frames": walk_doc["Frames"][:3]})
    err = _read_error(path)
    _assert_names(err, path, None, "Frames")
    assert "at least 4" in str(err) and "got 3" in str(err)


def test_missing_file_names_it(tmp_path):
    path = str(tmp_path / "absent.txt")
    _assert_names(_read_error(path), path, None, None)


def test_unknown_clip_lists_the_bundled_clips():
    with pytest.raises(UnknownNameError) as err:
        locate_clip("humanoid3d_moonwalk")
    assert "humanoid3d_walk" in err.value.choices and "humanoid3d_walk" in str(err.value)
    with pytest.raises(UnknownNameError, match="humanoid3d_run"):
        import_motion(ImportParams(clip="moonwalk"))


def test_stage_passes_the_readers_error_on(tmp_path, walk_doc):
    path = _write(tmp_path, _with_value(walk_doc, 9, "neck.qz", math.nan))
    with pytest.raises(InputError, match="frame 9, field neck.qz"):
        import_motion(ImportParams(clip=path))


def test_a_one_shot_clip_cannot_be_taken_whole_and_has_no_complete_stride(tmp_path, walk_doc):
    # the walk's frames as a one-shot clip: it starts in right stance and the left foot takes the
    # weight once (frame 20), so no stride lies inside it
    path = _write(tmp_path, {"Loop": "none", "Frames": walk_doc["Frames"]})
    with pytest.raises(InputError, match="field stride: stride = 'whole' needs a clip that loops"):
        import_motion(ImportParams(clip=path, stride="whole"))
    with pytest.raises(InputError, match=r"no recognisable stride: the right foot takes the weight 0 time\(s\) and the left 1"):
        import_motion(ImportParams(clip=path))


@pytest.mark.parametrize("kwargs, key", [
    ({"samples_per_cycle": 10}, "samples_per_cycle"),
    ({"samples_per_cycle": 200.0}, "samples_per_cycle"),
    ({"harmonics": 0}, "harmonics"),
    ({"samples_per_cycle": 40, "harmonics": 20}, "harmonics"),
    ({"format": "fbx"}, "format"),
    ({"format": "trc"}, "markers"),
    ({"markers": {"head_top": "HEAD"}}, "markers"),
    ({"stride": "last"}, "stride"),
    ({"stride": -1}, "stride"),
    ({"quat_norm_tolerance": 0.0}, "quat_norm_tolerance"),
    ({"min_stance_agreement": 1.5}, "min_stance_agreement"),
    ({"clip": ""}, "clip"),
    ({"human_robot": ""}, "human_robot"),
])
def test_bad_params_name_the_table_and_key(kwargs, key):
    with pytest.raises(ParamError, match=rf"\[import\] {key} ="):
        ImportParams(**kwargs)


def test_more_harmonics_than_the_clip_has_frames_for_is_an_input_error():
    # 20 harmonics need 41 frames per cycle; the walk has 38
    with pytest.raises(InputError, match="at least 41 frames"):
        import_motion(ImportParams(samples_per_cycle=200, harmonics=20))


def test_file_cut_between_frames_names_the_next_frame(tmp_path, walk_doc):
    head = ",\n".join(json.dumps(f) for f in walk_doc["Frames"][:6])
    path = _write(tmp_path, '{"Loop": "wrap", "Frames": [\n' + head + ",\n")
    _assert_names(_read_error(path), path, 6, "Frames")
