"""Claims about the real-world check of the dynamics (pipeline/mocap/grf_check.py): the vertical
floor force that the recorded walk's kinematics imply on a Winter-proportioned 7-link body of the
subject's 85.07 kg, against the trial's force plates (both low-passed at 6 Hz)."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.mocap.force_plates import read_force_plates
from pipeline.mocap.gait_events import detect_gait_events
from pipeline.mocap.grf_check import G, body_com, compare_vertical_grf, segment_coms
from pipeline.mocap.sagittal_ik import solve_sagittal_ik
from pipeline.mocap.trc import read_trc
from tests.test_sagittal_ik import MOT, OPENSIM_MAPPING, TRC, needs_data

SUBJECT_KG = 85.07   # ../shared/data/mocap/README.md (OpenSim scaling setup)


@pytest.fixture(scope="module")
def comparison():
    markers = read_trc(TRC)
    ik = solve_sagittal_ik(markers, OPENSIM_MAPPING)
    events = detect_gait_events(markers, OPENSIM_MAPPING)
    return ik, compare_vertical_grf(ik, events, read_force_plates(MOT), SUBJECT_KG)


@needs_data
def test_the_segments_partition_the_body_and_its_centre_of_mass_sits_near_the_hip(comparison):
    ik, _ = comparison
    coms, fractions = segment_coms(ik)
    assert coms.shape == (ik.q.shape[0], 7, 2) and fractions.sum() == pytest.approx(1.0, abs=1e-12)
    height = body_com(ik)[:, 1] - ik.coordinate("slide_z")
    assert 0.05 < np.median(height) < 0.15                 # the CoM a little above the hip centre


@needs_data
def test_the_window_is_where_every_foot_down_stands_on_a_plate(comparison):
    _, c = comparison
    t = c.times_s[c.window]
    assert (t[0], t[-1]) == pytest.approx((0.46, 1.97), abs=1e-9)   # left toe off → left strike off-plate
    assert c.window.sum() == 152


@needs_data
def test_the_kinematics_give_the_plates_vertical_force_to_5_5_percent_of_body_weight(comparison):
    _, c = comparison
    rms = c.rms_fraction()
    assert rms["total"] < 0.056                          # 0.0547 BW measured
    assert rms["right"] < 0.105 and rms["left"] < 0.102  # 0.104, 0.101: the double-support split
    means = c.mean_fraction()
    assert means["model_trial"] == pytest.approx(1.0, abs=0.01)      # 0.994: m g on average
    assert means["plate_window"] == pytest.approx(1.0, abs=0.03)     # 0.978
    assert means["model_window"] == pytest.approx(means["plate_window"], abs=0.005)
    assert c.body_weight_n == pytest.approx(SUBJECT_KG * G)
