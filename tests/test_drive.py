import cv2
import numpy as np
import pytest

from streetloc.config.params import DriveParams
from streetloc.core.io import read_pcd_with_intensity
from streetloc.sim.drive import drive_street, stations, street_direction


def test_stations_follow_spacing_phase_and_direction():
    np.testing.assert_allclose(stations(10.0, 1.0, 2.0, 0.0, 1), [2.0, 4.0, 6.0, 8.0])
    np.testing.assert_allclose(stations(10.0, 1.0, 2.0, 0.5, -1), [9.0, 7.0, 5.0, 3.0, 1.0])


def test_alternate_direction_reverses_even_streets():
    d = DriveParams(direction="alternate")
    assert [street_direction(d, k) for k in (1, 2, 3, 4)] == [1, -1, 1, -1]


@pytest.mark.parametrize("drive,street", [("map", 1), ("query", 2)])
def test_short_drive_records_consistent_frames_and_poses(smoke_params, tmp_path, drive, street):
    res = drive_street(smoke_params.simulation, drive, street, tmp_path)
    dp = getattr(smoke_params.drives, drive)
    expected = stations(40.0, dp.start_margin_m, dp.spacing_m, dp.phase, street_direction(dp, street))
    assert len(res.frames) == len(expected) > 10
    assert res.collisions == 0
    s = np.array([f["s_m"] for f in res.frames])
    # Each frame is taken as the robot passes its station (within one physics step of travel).
    np.testing.assert_allclose(s, expected, atol=0.05)
    assert np.all(np.diff([f["time_s"] for f in res.frames]) > 0)
    lateral = np.array([f["lateral_m"] for f in res.frames])
    assert np.abs(lateral - dp.lateral_offset_m).max() < 0.6
    assert res.s_covered[1] - res.s_covered[0] > 0.9 * 40.0
    cam = smoke_params.camera
    for f in res.frames:
        name = f"{f['local']:05d}"
        rgb = cv2.imread(str(tmp_path / "rgb" / f"{name}.png"), cv2.IMREAD_UNCHANGED)
        depth = cv2.imread(str(tmp_path / "depth" / f"{name}.png"), cv2.IMREAD_UNCHANGED)
        assert rgb.shape == (cam.height_px, cam.width_px, 3) and rgb.dtype == np.uint8
        assert depth.shape == (cam.height_px, cam.width_px) and depth.dtype == np.uint16
        valid = depth[depth > 0] / 1000.0
        assert valid.size and valid.min() >= cam.depth_min_m - 0.01 and valid.max() <= cam.depth_max_m + 0.01
        pts, intensity = read_pcd_with_intensity(tmp_path / "lidar" / f"{name}.pcd")
        assert len(intensity) == len(pts) and 0 <= intensity.min() and intensity.max() <= 255
        lp = smoke_params.lidar
        assert 0 < len(pts) <= lp.beams * lp.azimuth_steps
        r = np.linalg.norm(pts, axis=1)
        assert r.min() >= lp.min_range_m - 0.05 and r.max() <= lp.max_range_m + 0.05
        # The ground lies below the sensor by its mounting height above the ground.
        ground = pts[np.abs(pts[:, 2] + 0.55) < 0.1]
        assert len(ground) > 0


def test_same_street_twice_gives_identical_bytes(smoke_params, tmp_path):
    a = drive_street(smoke_params.simulation, "query", 1, tmp_path / "a")
    b = drive_street(smoke_params.simulation, "query", 1, tmp_path / "b")
    assert a.frames == b.frames
    for sub in ("rgb", "depth", "lidar"):
        files = sorted((tmp_path / "a" / sub).iterdir())
        assert files
        for f in files:
            assert f.read_bytes() == (tmp_path / "b" / sub / f.name).read_bytes()
