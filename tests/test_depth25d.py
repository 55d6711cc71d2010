import numpy as np

from streetloc.depth25d import CameraModel, depth_to_points, lidar_in_camera_view
from streetloc.params import CameraParams, LidarParams, RobotParams
from streetloc.robot import robot_geometry
from streetloc.sensors import camera_intrinsics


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


def test_fog_thinning_keeps_returns_with_the_two_way_transmission():
    from streetloc.images import thin_like_fog

    rng = np.random.default_rng(0)
    r = np.repeat([5.0, 20.0], 20000)
    pts = np.column_stack([r, np.zeros_like(r), np.zeros_like(r)])
    kept = thin_like_fog(pts, 0.03, rng)
    for dist in (5.0, 20.0):
        frac = (kept[:, 0] == dist).sum() / 20000
        assert abs(frac - np.exp(-2 * 0.03 * dist)) < 0.01
