"""Claims about the BVH and C3D readers: the DeepMimic walk's virtual markers written as BVH, C3D
and TRC read back to 1e-9 m; BVH forward kinematics against a hand-computed chain and against
``bvhio``; the recorded trial imports the same through TRC, C3D and BVH."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.mocap.bvh import read_bvh, write_marker_bvh
from pipeline.mocap.c3d import read_c3d, write_c3d
from pipeline.mocap.deepmimic import DeepMimicImporter, locate_clip
from pipeline.mocap.markers import virtual_marker_set
from pipeline.mocap.trc import read_trc, write_trc
from stages.import_motion import ImportParams, import_motion
from tests.test_mocap_strides import TRIAL_MARKERS
from tests.test_mocap_trc import TRIAL, needs_trial


@pytest.fixture(scope="module")
def walk_markers():
    return virtual_marker_set(DeepMimicImporter().read(locate_clip("humanoid3d_walk")))


def test_walk_markers_round_trip_through_bvh_to_1e_9_m(tmp_path, walk_markers):
    path = tmp_path / "walk.bvh"
    write_marker_bvh(path, walk_markers, units="cm")
    back = read_bvh(path, up_axis="z", units="cm").select({n: n for n in walk_markers.names})
    assert back.n_frames == 39 and back.units == "cm"
    assert np.abs(back.positions_m - walk_markers.positions_m).max() < 1e-9
    assert back.rate_hz == pytest.approx(walk_markers.rate_hz, rel=1e-9)


def test_walk_markers_round_trip_through_c3d_to_its_float32_storage(tmp_path, walk_markers):
    path = tmp_path / "walk.c3d"
    write_c3d(path, walk_markers, units="mm")
    back = read_c3d(path, up_axis="z")
    assert back.names == walk_markers.names and back.units == "mm"
    # C3D stores float32: exact to 1e-9 m against the float32-rounded millimetres, 1e-7 m overall
    stored = (walk_markers.positions_m / 1e-3).astype(np.float32).astype(float) * 1e-3
    assert np.abs(back.positions_m - stored).max() < 1e-9
    assert np.abs(back.positions_m - walk_markers.positions_m).max() < 1e-7
    np.testing.assert_array_equal(back.frame_numbers, walk_markers.frame_numbers)


def test_walk_markers_round_trip_through_trc_to_1e_9_m(tmp_path, walk_markers):
    path = tmp_path / "walk.trc"
    write_trc(path, walk_markers, units="m")
    assert np.abs(read_trc(path, up_axis="z").positions_m - walk_markers.positions_m).max() < 1e-9


BVH_CHAIN = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 20 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.01
5 100 0 90 0 0 0 0 0
5 100 0 90 0 0 0 90 0
"""


def test_bvh_rotations_compose_in_channel_order(tmp_path):
    path = tmp_path / "chain.bvh"
    path.write_text(BVH_CHAIN)
    m = read_bvh(path, units="cm")
    assert m.names == ("hips", "chest", "chest.end")
    # frame 0: the hips turn 90° about z, so the chest's +y offset points along −x
    np.testing.assert_allclose(m.positions_m[0], [[0.05, 1.0, 0.0], [-0.05, 1.0, 0.0], [-0.25, 1.0, 0.0]],
                               atol=1e-15)
    # frame 1: the chest also turns 90° about its x: its +y offset now points along the world's z
    np.testing.assert_allclose(m.positions_m[1, 2], [-0.05, 1.0, 0.2], atol=1e-15)


def test_bvh_forward_kinematics_matches_bvhio_to_its_float32(tmp_path):
    bvhio = pytest.importorskip("bvhio")
    rng = np.random.default_rng(7)
    rows = "\n".join(" ".join(f"{v:.6f}" for v in np.concatenate([rng.uniform(-50, 50, 3), rng.uniform(-180, 180, 6)]))
                     for _ in range(5))
    path = tmp_path / "random.bvh"
    path.write_text(BVH_CHAIN.replace("Frames: 2", "Frames: 5").split("MOTION")[0] + "MOTION\nFrames: 5\n"
                    "Frame Time: 0.01\n" + rows + "\n")
    ours = read_bvh(path, units="cm")
    theirs = bvhio.readAsHierarchy(str(path))
    for k in range(5):
        theirs.loadPose(k)
        world_cm = {j.Name: np.array(j.PositionWorld, dtype=float) for j, _, _ in theirs.layout()}
        for name in ("hips", "chest"):
            np.testing.assert_allclose(ours.marker(name)[k], 0.01 * world_cm[name], atol=2e-7)


def test_a_bvh_with_a_short_row_names_the_frame(tmp_path):
    path = tmp_path / "short.bvh"
    path.write_text(BVH_CHAIN.replace("5 100 0 90 0 0 0 90 0", "5 100 0 90 0 0 0 90"))
    with pytest.raises(InputError) as err:
        read_bvh(path)
    assert err.value.frame == 1 and "8 numbers, the hierarchy has 9 channels" in str(err.value)


def test_a_c3d_that_is_not_one_is_refused(tmp_path):
    path = tmp_path / "bad.c3d"
    path.write_bytes(b"not a c3d file at all" * 10)
    with pytest.raises(InputError, match="bad.c3d"):
        read_c3d(path)


@needs_trial
def test_the_trial_imports_the_same_through_trc_c3d_and_bvh(tmp_path):
    trial = read_trc(TRIAL)
    write_c3d(tmp_path / "walk.c3d", trial, units="mm")
    write_marker_bvh(tmp_path / "walk.bvh", trial, units="mm")
    via_trc, _ = import_motion(ImportParams(format="trc", clip=str(TRIAL), markers=TRIAL_MARKERS))
    via_c3d, _ = import_motion(ImportParams(format="c3d", clip=str(tmp_path / "walk.c3d"),
                                            markers=TRIAL_MARKERS, up_axis="y"))
    via_bvh, _ = import_motion(ImportParams(format="bvh", clip=str(tmp_path / "walk.bvh"),
                                            markers=TRIAL_MARKERS, units="mm"))
    assert via_c3d.period_s == pytest.approx(via_trc.period_s, abs=1e-9)
    np.testing.assert_allclose(via_c3d.theta_rad, via_trc.theta_rad, atol=1e-6)  # float32 storage
    np.testing.assert_allclose(via_bvh.theta_rad, via_trc.theta_rad, atol=1e-9)
    np.testing.assert_allclose(via_bvh.switch_times_s, via_trc.switch_times_s, atol=1e-9)
