"""Claims about gap filling: short interior gaps are filled by a spline close to the truth, long
or end gaps are refused naming the marker and the file's frame."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.mocap.gaps import fill_gaps, find_gaps
from pipeline.mocap.marker_set import MarkerTrajectories
from tests.test_mocap_trc import TRIAL, needs_trial
from pipeline.mocap.trc import read_trc


def _with_gap(markers: MarkerTrajectories, name: str, start: int, stop: int) -> MarkerTrajectories:
    pos = markers.positions_m.copy()
    pos[start:stop, markers.index(name)] = np.nan
    return MarkerTrajectories(names=markers.names, positions_m=pos, times_s=markers.times_s,
                              frame_numbers=markers.frame_numbers, source=markers.source,
                              units=markers.units, up_axis=markers.up_axis)


@pytest.fixture(scope="module")
def feet() -> MarkerTrajectories:
    return read_trc(TRIAL).select({"heel": "R.Heel", "knee": "R.Knee", "toe": "R.Toe"})


@needs_trial
def test_a_50_ms_gap_in_the_swinging_heel_is_filled_within_3_mm(feet):
    # frames 80–84 (file frames 81–85): the right heel in swing, moving ≈ 3 m/s
    holed = _with_gap(feet, "heel", 80, 85)
    (gap,) = find_gaps(holed)
    assert (gap.marker, gap.first_frame, gap.last_frame) == ("heel", 81, 85)
    assert gap.unseen_s == pytest.approx(0.06, abs=1e-12)
    filled, gaps = fill_gaps(holed, max_gap_s=0.1)
    assert gaps == (gap,)
    error = np.linalg.norm(filled.marker("heel")[80:85] - feet.marker("heel")[80:85], axis=1)
    assert error.max() < 0.003
    np.testing.assert_array_equal(filled.marker("knee"), feet.marker("knee"))


@needs_trial
def test_a_gap_longer_than_the_bound_is_refused_naming_marker_and_frame(feet):
    holed = _with_gap(feet, "toe", 100, 120)
    with pytest.raises(InputError) as err:
        fill_gaps(holed, max_gap_s=0.1)
    assert (err.value.frame, err.value.field) == (101, "toe")
    assert "0.210 s" in str(err.value) and "0.1 s gap bound" in str(err.value)
    filled, _ = fill_gaps(holed, max_gap_s=0.25)  # within a larger bound it is filled
    assert not filled.missing.any()


@needs_trial
def test_a_gap_at_the_end_of_the_clip_cannot_be_interpolated(feet):
    holed = _with_gap(feet, "knee", 230, 238)
    with pytest.raises(InputError, match="at the end of the clip") as err:
        fill_gaps(holed, max_gap_s=1.0)
    assert (err.value.frame, err.value.field) == (231, "knee")
