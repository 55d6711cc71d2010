import numpy as np
import pytest

from streetloc.config.params import CameraParams, LidarParams, RobotParams
from streetloc.imaging.depth25d import CameraModel, depth_to_points, lidar_in_camera_view
from streetloc.sim.robot import robot_geometry
from streetloc.sim.sensors import camera_intrinsics


def _camera() -> CameraModel:
    cp = CameraParams()
    g = robot_geometry(RobotParams(), LidarParams(), cp)
    k = camera_intrinsics(cp)
    return CameraModel(k.fx, k.fy, k.cx, k.cy, k.width, k.height, cp.depth_min_m, cp.depth_max_m,
                       tuple(np.subtract(g.camera_offset, g.lidar_offset)))


def test_back_projection_of_a_wall_at_known_depth():
    cam = _camera()
    depth = np.full((cam.height, cam.width), 5.0)
    depth[0, 0] = 0.0
    grid, valid = depth_to_points(depth, cam)
    assert not valid[0, 0] and valid.sum() == depth.size - 1
    np.testing.assert_allclose(grid[valid][:, 0], 5.0 + cam.camera_in_lidar[0])
    # The principal point looks straight ahead; the image's right edge looks right (−y).
    centre = grid[int(cam.cy), int(cam.cx)]
    np.testing.assert_allclose(centre[1:], np.asarray(cam.camera_in_lidar)[1:], atol=1e-9)
    assert grid[int(cam.cy), -1, 1] < cam.camera_in_lidar[1]
    half = np.arctan2(-(grid[int(cam.cy), -1, 1] - cam.camera_in_lidar[1]), 5.0)
    assert abs(np.degrees(half) - 57.0 / 2) < 0.5


def test_lidar_cut_to_the_camera_view():
    cam = _camera()
    c = np.asarray(cam.camera_in_lidar)
    pts = c + np.array([[5.0, 0.0, 0.0], [5.0, 3.0, 0.0], [5.0, -2.0, 1.0], [-5.0, 0, 0], [0.2, 0, 0],
                        [45.0, 0, 0]])
    inside = lidar_in_camera_view(pts, cam)
    np.testing.assert_allclose(inside, pts[[0, 2]])


def test_fog_thinning_keeps_the_returns_still_detected_through_the_fog():
    from streetloc.imaging.frames import thin_like_fog
    from streetloc.sensor_models.intensity import detection_threshold, intensity_8bit, received_power

    r = np.linspace(2.0, 29.5, 200)
    pts = np.column_stack([r, np.zeros_like(r), np.zeros_like(r)])
    intensity = intensity_8bit(received_power(0.35, 1.0, r), 5.0).astype(np.float32)
    threshold = detection_threshold(0.05, 30.0)
    kept = thin_like_fog(pts, intensity, 30.0, threshold, 5.0)
    # the wall stays seen while ρ/(π r²)·e^(−2·ln20/30·r) ≥ the threshold: out to ~16.0 m
    # (8-bit intensities: to within a count)
    assert kept[:, 0].max() == pytest.approx(16.0, abs=0.6)
    assert np.array_equal(kept, pts[: len(kept)])  # the near ones, in order
    assert len(thin_like_fog(pts, intensity, 1e4, threshold, 5.0)) > 0.95 * len(pts)
