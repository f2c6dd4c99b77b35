"""Claims about the TRC reader and writer, on the recorded trial in ``shared/data/mocap`` and on
files the tests write; every bad file is refused naming the file, the frame and the field."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import InputError, UnknownNameError
from pipeline.mocap.marker_set import MarkerTrajectories
from pipeline.mocap.trc import read_trc, write_trc

TRIAL = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap" / "motion_capture_walk.trc"
needs_trial = pytest.mark.skipif(not TRIAL.is_file(), reason="the recorded trial is not beside the repository")


@pytest.fixture(scope="module")
def trial() -> MarkerTrajectories:
    return read_trc(TRIAL)


@needs_trial
def test_recorded_trial_reads_as_41_markers_238_frames_at_100_hz_in_metres(trial):
    assert trial.n_markers == 41 and trial.n_frames == 238
    assert trial.units == "mm" and trial.up_axis == "y"
    assert trial.rate_hz == pytest.approx(100.0, rel=1e-9)
    assert trial.times_s[0] == 0.0 and trial.times_s[-1] == pytest.approx(2.37, abs=1e-12)
    assert trial.frame_numbers[0] == 1 and trial.frame_numbers[-1] == 238
    assert trial.names[:2] == ("R.Shoulder", "L.Shoulder") and trial.names[-1] == "L.Toe"
    assert not trial.missing.any()  # this trial has no empty cells
    # frame 1's R.Shoulder is (-652.630, 1529.542, -94.520) mm in the file
    np.testing.assert_allclose(trial.marker("R.Shoulder")[0], [-0.652630, 1.529542, -0.094520], atol=1e-12)
    # Y is up: shoulders ≈ 1.53 m, toes and heels down to ≈ 2 cm; the pelvis goes 2.97 m along +X
    assert trial.marker("R.Shoulder")[:, 1].mean() == pytest.approx(1.53, abs=0.03)
    assert trial.marker("R.Heel")[:, 1].min() == pytest.approx(0.018, abs=0.002)
    travel = trial.marker("S2")[-1] - trial.marker("S2")[0]
    assert travel[0] == pytest.approx(2.970, abs=0.001) and abs(travel[2]) < 0.2


@needs_trial
def test_marker_mapping_selects_and_renames_and_lists_the_files_markers_when_unknown(trial):
    feet = trial.select({"right_heel": "R.Heel", "right_toe": "R.Toe"})
    assert feet.names == ("right_heel", "right_toe")
    np.testing.assert_array_equal(feet.marker("right_toe"), trial.marker("R.Toe"))
    with pytest.raises(UnknownNameError, match="R.Toe") as err:
        trial.select({"right_toe": "RTOE"})
    assert "RTOE" in str(err.value) and "motion_capture_walk.trc" in str(err.value)


def _markers(n_frames=12, rate=100.0) -> MarkerTrajectories:
    rng = np.random.default_rng(3)
    pos = rng.uniform(-1.0, 1.0, (n_frames, 3, 3)) + np.array([0.0, 1.0, 0.0])
    pos[4, 1] = np.nan  # marker B missing in one frame
    return MarkerTrajectories(names=("A", "B", "C"), positions_m=pos, times_s=np.arange(n_frames) / rate,
                              frame_numbers=np.arange(1, n_frames + 1), source="made", units="m")


@pytest.mark.parametrize("units", ["mm", "m"])
def test_round_trip_keeps_positions_to_1e_12_m_and_gaps_as_gaps(tmp_path, units):
    made = _markers()
    path = tmp_path / "made.trc"
    write_trc(path, made, units=units)
    back = read_trc(path)
    assert back.names == made.names and back.units == units
    np.testing.assert_array_equal(back.missing, made.missing)
    np.testing.assert_allclose(back.positions_m, made.positions_m, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(back.times_s, made.times_s, atol=1e-15)
    np.testing.assert_array_equal(back.frame_numbers, made.frame_numbers)


def _written(tmp_path, edit) -> str:
    path = tmp_path / "made.trc"
    write_trc(path, _markers(), units="mm")
    lines = path.read_text().split("\n")
    edit(lines)
    path.write_text("\n".join(lines))
    return str(path)


def _error(path) -> InputError:
    with pytest.raises(InputError) as err:
        read_trc(path)
    return err.value


def _cells(lines, row, col, value):
    cells = lines[row].split("\t")
    cells[col] = value
    lines[row] = "\t".join(cells)


DATA = 6  # the first data row of a written file (after the blank line)


def test_a_non_numeric_cell_names_its_frame_and_marker_coordinate(tmp_path):
    path = _written(tmp_path, lambda lines: _cells(lines, DATA + 2, 2 + 3 * 2 + 1, "1.2.3"))
    err = _error(path)
    assert (err.file, err.frame, err.field) == (path, 3, "C.Y")
    assert "not a number" in str(err)


def test_a_marker_with_some_coordinates_empty_is_refused_by_name(tmp_path):
    path = _written(tmp_path, lambda lines: _cells(lines, DATA + 7, 2 + 0 + 2, ""))
    err = _error(path)
    assert (err.frame, err.field) == (8, "A")
    assert "only some of its X, Y, Z" in str(err)


def test_a_truncated_file_is_refused_by_its_frame_count(tmp_path):
    path = _written(tmp_path, lambda lines: lines.__delitem__(slice(DATA + 9, None)))
    err = _error(path)
    assert err.field == "NumFrames" and "12" in str(err) and "9 data rows" in str(err)


def test_a_row_cut_inside_a_marker_names_the_first_missing_coordinate(tmp_path):
    def cut(lines):
        lines[DATA + 5] = "\t".join(lines[DATA + 5].split("\t")[:2 + 3 + 1])
    err = _error(_written(tmp_path, cut))
    assert (err.frame, err.field) == (6, "B.Y")


def test_an_unknown_unit_and_a_wrong_unit_are_refused(tmp_path):
    err = _error(_written(tmp_path, lambda lines: _cells(lines, 2, 4, "in")))
    assert err.field == "Units" and "'in'" in str(err)
    # the body written in mm but labelled m: 1000× too big
    err = _error(_written(tmp_path, lambda lines: _cells(lines, 2, 4, "m")))
    assert err.field == "units" and "is the unit wrong" in str(err)


def test_a_time_column_off_the_data_rate_names_the_frame(tmp_path):
    path = _written(tmp_path, lambda lines: _cells(lines, DATA + 4, 1, "0.0415"))
    err = _error(path)
    assert (err.frame, err.field) == (5, "Time")
    assert "DataRate 100 Hz" in str(err)


def test_marker_names_must_match_num_markers(tmp_path):
    err = _error(_written(tmp_path, lambda lines: _cells(lines, 2, 3, "4")))
    assert err.field == "NumMarkers" and "names 3" in str(err)


def test_not_a_trc_file(tmp_path):
    path = tmp_path / "x.trc"
    path.write_text("hello\n")
    assert "not a TRC file" in str(_error(str(path)))
    assert "file not found" in str(_error(str(tmp_path / "none.trc")))


def test_deepmimic_walk_virtual_markers_round_trip_through_trc_to_1e_9_m(tmp_path):
    from pipeline.mocap.deepmimic import DeepMimicImporter, locate_clip
    from pipeline.mocap.markers import VIRTUAL_MARKERS, frame_markers, virtual_marker_set

    clip = DeepMimicImporter().read(locate_clip("humanoid3d_walk"))
    markers = virtual_marker_set(clip)
    assert markers.names == VIRTUAL_MARKERS and markers.up_axis == "z" and markers.n_frames == 39
    # the two-link model's four markers are the same points as frame_markers gives
    np.testing.assert_array_equal(markers.positions_m[:, :4], frame_markers(clip).positions_m)
    # the heels' edges reach the floor: 0.66 mm below y = 0 at heel strike, when the box tips back
    assert markers.up_m()[:, 4:].min() == pytest.approx(-0.00066, abs=0.0001)
    path = tmp_path / "walk.trc"
    write_trc(path, markers, units="mm")
    back = read_trc(path, up_axis="z")
    assert back.names == markers.names and back.rate_hz == pytest.approx(1 / 0.033332, rel=1e-6)
    assert np.abs(back.positions_m - markers.positions_m).max() < 1e-9
