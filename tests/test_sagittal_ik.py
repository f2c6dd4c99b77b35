"""Claims about the sagittal 7-link inverse kinematics (pipeline/mocap/sagittal_ik.py,
planar_chain.py) and the gait events (gait_events.py), on the chain itself and on the recorded
OpenSim walk in ../shared/data/mocap (markers at 100 Hz, force plates at 2000 Hz)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.mocap.force_plates import read_force_plates
from pipeline.mocap.gait_events import detect_gait_events
from pipeline.mocap.planar_chain import POINTS, ChainGeometry, points, points_jacobian
from pipeline.mocap.sagittal_ik import fit_frames, solve_sagittal_ik
from pipeline.mocap.trc import read_trc

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mocap"
TRC, MOT = DATA / "motion_capture_walk.trc", DATA / "grf_walk.mot"

# The marker-to-landmark mapping an experiment file holds for OpenSim's gait marker set.
OPENSIM_MAPPING = {"right_asis": "R.ASIS", "left_asis": "L.ASIS", "right_psis": "R.PSIS",
                   "left_psis": "L.PSIS", "shoulder": ["R.Shoulder", "L.Shoulder"],
                   **{f"{side}_{part}": f"{code}.{part.capitalize()}" for side, code in (("right", "R"), ("left", "L"))
                      for part in ("knee", "ankle", "heel", "toe")}}

GEOM = ChainGeometry(torso_m=0.55, thigh_m=0.42, shank_m=0.41,
                     heel_m={"right": np.array([-0.06, -0.07]), "left": np.array([-0.065, -0.072])},
                     toe_m={"right": np.array([0.17, -0.06]), "left": np.array([0.16, -0.061])})

needs_data = pytest.mark.skipif(not TRC.exists(), reason="../shared/data/mocap is not on this machine")


def _random_q(rng, n):
    q = rng.uniform(-0.6, 0.6, size=(n, 9))
    q[:, :2] = rng.uniform([0.0, 0.8], [2.0, 1.0], size=(n, 2))
    return q


def test_the_chain_jacobian_matches_central_differences():
    rng = np.random.default_rng(3)
    for q in _random_q(rng, 5):
        J = points_jacobian(q, GEOM)
        fd = np.empty_like(J)
        for j in range(9):
            e = np.zeros(9)
            e[j] = 1e-6
            fd[:, j] = (points(q + e, GEOM) - points(q - e, GEOM)).reshape(-1) / 2e-6
        assert np.max(np.abs(J - fd)) < 1e-8


def test_the_chain_follows_the_biped_joint_signs():
    q = np.zeros(9)
    q[1] = 0.9
    p0 = dict(zip(POINTS, points(q, GEOM)))
    assert p0["shoulder"] == pytest.approx([0.0, 1.45]) and p0["right_ankle"] == pytest.approx([0.0, 0.07])
    lean, hip_ext, knee_flex, plantar = (q.copy() for _ in range(4))
    lean[2], hip_ext[3], knee_flex[4], plantar[5] = 0.1, 0.1, 0.1, 0.1
    assert dict(zip(POINTS, points(lean, GEOM)))["shoulder"][0] > 0            # leans forward
    assert dict(zip(POINTS, points(hip_ext, GEOM)))["right_knee"][0] < 0       # thigh backward
    assert dict(zip(POINTS, points(knee_flex, GEOM)))["right_ankle"][0] < 0    # shank backward
    toe = dict(zip(POINTS, points(plantar, GEOM)))["right_toe"]
    assert toe[1] < p0["right_toe"][1]                                          # toe down


def test_fit_frames_recovers_a_chain_motion_exactly():
    rng = np.random.default_rng(4)
    base = _random_q(rng, 1)[0]
    q = base + 0.02 * np.cumsum(rng.standard_normal((40, 9)), axis=0)   # a smooth-ish walk of poses
    fitted = fit_frames(points(q, GEOM), GEOM)
    assert np.max(np.abs(fitted - q)) < 1e-9


@pytest.fixture(scope="module")
def walk():
    markers = read_trc(TRC)
    return markers, solve_sagittal_ik(markers, OPENSIM_MAPPING)


@needs_data
def test_the_walk_goes_along_plus_x_in_a_plane_it_leaves_by_16_mm_rms(walk):
    _, ik = walk
    assert ik.plane.up.tolist() == [0.0, 1.0, 0.0]
    assert np.degrees(np.arccos(ik.plane.forward[0])) < 0.5           # +X within 0.43°
    assert ik.plane.lateral_rms_m < 0.017                              # 16.4 mm
    travel = ik.coordinate("slide_x")[-1] - ik.coordinate("slide_x")[0]
    assert 2.9 < travel < 3.1                                          # "about 3 m"


@needs_data
def test_the_chain_fits_the_walks_markers_to_8_4_mm_rms(walk):
    _, ik = walk
    assert ik.residual_rms_m < 0.0085                                  # 8.38 mm measured
    assert ik.residual_m.max() < 0.023                                 # 22.8 mm, a hip landmark
    # human proportions: thigh and shank ≈ 0.42 m, hip → shoulder ≈ 0.59 m
    g = ik.geometry
    assert (g.thigh_m, g.shank_m, g.torso_m) == pytest.approx((0.419, 0.420, 0.588), abs=0.002)
    deg = {j: np.degrees(ik.coordinate(j)) for j in ("right_knee", "right_hip", "right_ankle")}
    assert 60 < deg["right_knee"].max() < 64                            # swing knee flexion 62°
    assert -24 < deg["right_hip"].min() < -20 and 20 < deg["right_hip"].max() < 24


@needs_data
def test_a_mapping_without_a_landmark_is_refused_by_name():
    markers = read_trc(TRC)
    partial = {k: v for k, v in OPENSIM_MAPPING.items() if k != "left_toe"}
    with pytest.raises(InputError, match="no landmark 'left_toe'"):
        solve_sagittal_ik(markers, partial)
    with pytest.raises(Exception, match="R.Tooe"):
        solve_sagittal_ik(markers, {**OPENSIM_MAPPING, "right_toe": "R.Tooe"})


def _plate_edges(plates, side):
    on = plates.force_n(side, "y") > 20.0
    edges = np.diff(on.astype(int))
    return plates.times_s[np.nonzero(edges == 1)[0] + 1], plates.times_s[np.nonzero(edges == -1)[0]]


@needs_data
def test_gait_events_land_within_two_frames_of_the_force_plates():
    markers = read_trc(TRC)
    events = detect_gait_events(markers, OPENSIM_MAPPING)
    plates = read_force_plates(MOT)
    errors = []
    for side in ("right", "left"):
        strikes, offs = _plate_edges(plates, side)
        found_on, found_off = events.times(side, "heel_strike"), events.times(side, "toe_off")
        for truth, found in ((strikes, found_on), (offs, found_off)):
            for t in truth:                      # every plate event has its marker event nearby
                errors.append(np.min(np.abs(found - t)))
    assert len(errors) == 6                      # plates: right 2 on / 2 off, left 1 on / 1 off
    assert max(errors) <= 0.020                  # 16.5 ms at most (left heel strike)
    # the data README: right heel on the floor near frames 27–40 and 141–165
    right = [e.frame for e in events.events if e.side == "right" and e.kind == "heel_strike"]
    assert right == [28, 141]
    assert [e.frame for e in events.events if e.kind == "toe_off"] == [46, 103, 160, 218]
    # the right foot stays down from heel strike to toe off: frames 28–103 and 141–218
    assert events.contact[27:103, 0].all() and not events.contact[103:140, 0].any()


def test_force_plate_reader_names_the_file_and_row_of_bad_input(tmp_path):
    bad = tmp_path / "bad.mot"
    bad.write_text("x\nnRows=2\nnColumns=2\nendheader\ntime\tground_force_r_vy\n0\t1\n0.1\tx\n")
    with pytest.raises(InputError, match=r"bad.mot.*frame 2.*not a number"):
        read_force_plates(bad)
    bad.write_text("x\nnRows=3\nnColumns=2\nendheader\ntime\tground_force_r_vy\n0\t1\n0.1\t2\n")
    with pytest.raises(InputError, match="nRows says 3 but the file has 2"):
        read_force_plates(bad)
    bad.write_text("x\nendheader\ntime\tground_force_r_vy\n0\t1\n0.1\t2\n")
    with pytest.raises(InputError, match="no column 'ground_force_l_vy'"):
        read_force_plates(bad).force_n("left", "y")
