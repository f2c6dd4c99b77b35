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


def _read_error(path: str) -> InputError:
    with pytest.raises(InputError) as err:
        DeepMimicImporter().read(path)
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


def test_quaternion_off_unit_by_1_percent_names_the_joint(tmp_path, walk_doc):
    bad = json.loads(json.dumps(walk_doc))
    col = COLUMNS.index("left_ankle.qw")
    bad["Frames"][12][col:col + 4] = [1.01 * v for v in bad["Frames"][12][col:col + 4]]
    path = _write(tmp_path, bad)
    err = _read_error(path)
    _assert_names(err, path, 12, "left_ankle")
    assert "1.010000" in str(err)


def test_quaternion_off_unit_by_half_the_tolerance_is_accepted_and_renormalised(tmp_path, walk_doc):
    bad = json.loads(json.dumps(walk_doc))
    col = COLUMNS.index("left_ankle.qw")
    bad["Frames"][12][col:col + 4] = [1.0005 * v for v in bad["Frames"][12][col:col + 4]]
    clip = DeepMimicImporter().read(_write(tmp_path, bad))
    assert abs(sum(v * v for v in clip.joint_rotations["left_ankle"][12]) - 1.0) < 1e-12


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


def test_one_shot_clip_is_not_a_cycle(tmp_path, walk_doc):
    path = _write(tmp_path, {"Loop": "none", "Frames": walk_doc["Frames"]})
    with pytest.raises(InputError, match="field Loop"):
        import_motion(ImportParams(clip=path))


@pytest.mark.parametrize("kwargs, key", [
    ({"samples_per_cycle": 10}, "samples_per_cycle"),
    ({"samples_per_cycle": 200.0}, "samples_per_cycle"),
    ({"harmonics": 0}, "harmonics"),
    ({"samples_per_cycle": 40, "harmonics": 20}, "harmonics"),
    ({"format": "c3d"}, "format"),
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
