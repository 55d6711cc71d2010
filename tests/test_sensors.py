import math

import numpy as np
import pybullet as pb
import pytest

from streetloc.config.conditions import CONDITIONS
from streetloc.config.params import CameraParams, LidarParams
from streetloc.sim.sensors import Camera, Lidar, camera_intrinsics, cast_rays, depth_from_buffer
from tests.conftest import add_box


def test_lidar_ranges_match_a_wall_at_known_distance(client):
    # A wall whose near face is 5 m ahead of a sensor 1 m above the ground.
    add_box(client, (5.5, 0.0, 2.0), (0.5, 10.0, 2.0))
    lidar = Lidar(LidarParams(beams=16, azimuth_steps=360))
    scan = lidar.scan(client, np.array([0.0, 0.0, 1.0]), np.eye(3))
    front = np.abs(lidar.azimuths) < 1e-9
    for b, el in enumerate(lidar.elevations):
        expected = 5.0 / math.cos(math.radians(el))
        if 1.0 + expected * math.sin(math.radians(el)) > 0.0:  # hits the wall, not the ground
            assert scan.valid[b, front][0]
            assert scan.ranges[b, front][0] == pytest.approx(expected, abs=1e-3)
    pts = scan.points()
    wall = pts[(pts[:, 0] > 4.0) & (np.abs(pts[:, 1]) < 2.0) & (pts[:, 2] > -0.9)]
    np.testing.assert_allclose(wall[:, 0], 5.0, atol=1e-3)
    # Straight behind: nothing within range but the ground.
    assert not scan.valid[lidar.elevations >= 0][:, np.argmin(np.abs(lidar.azimuths - 180))].any()


def test_lidar_sees_in_the_robot_frame(client):
    """The same wall on the robot's left after a 90° yaw."""
    add_box(client, (0.0, 4.5, 2.0), (10.0, 0.5, 2.0))
    # Four rays, one per quadrant: fewer than the schema allows (8), so built without validation.
    lidar = Lidar(LidarParams.model_construct(beams=1, elevation_deg=(0.0, 0.0), azimuth_steps=4))
    yaw90 = np.array(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler([0, 0, math.pi / 2]))).reshape(3, 3)
    scan = lidar.scan(client, np.array([0.0, 0.0, 1.0]), yaw90)
    assert scan.valid[0].tolist() == [True, False, False, False]
    assert scan.ranges[0, 0] == pytest.approx(4.0, abs=1e-3)


@pytest.mark.parametrize("n", [16383, 16384, 20000])
def test_ray_batches_never_hit_the_16384_limit(client, n):
    add_box(client, (3.0, 0.0, 1.0), (0.5, 50.0, 1.0))
    origins = np.tile([0.0, 0.0, 1.0], (n, 1))
    ends = origins + np.array([10.0, 0.0, 0.0])
    frac, body = cast_rays(client, origins, ends, num_threads=1)
    assert (body >= 0).all() and np.allclose(frac * 10.0, 2.5, atol=1e-4)


def test_depth_buffer_conversion_agrees_with_a_ray_cast(client):
    """Depth from the buffer equals the ray-cast depth through the same pixel centre."""
    wall = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.1, 20, 5], physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[0.1, 20, 5], physicsClientId=client)
    pb.createMultiBody(0, wall, vis, [6, 0, 0], pb.getQuaternionFromEuler([0, 0, 0.6]),
                       physicsClientId=client)  # slanted: depth varies along rows and columns
    p = CameraParams(width_px=96, height_px=72)
    cam = Camera(p)
    eye = np.array([0.0, 0.0, 0.8])
    frame = cam.render(client, eye, np.eye(3), CONDITIONS["clear"])
    k = camera_intrinsics(p)
    checked = 0
    for v in range(2, 72, 7):
        for u in range(1, 96, 6):
            ray = np.array([1.0, -(u - k.cx) / k.fx, -(v - k.cy) / k.fy])
            hit = pb.rayTest(eye.tolist(), (eye + ray * 50).tolist(), physicsClientId=client)[0]
            assert frame.hit[v, u] == (hit[0] >= 0)
            if hit[0] >= 0:
                # The ray's x component is 1: the hit fraction times 50 is the optical depth.
                assert frame.depth_m[v, u] == pytest.approx(hit[2] * 50, rel=1e-3)
                checked += 1
    assert checked > 100


def test_depth_from_buffer_end_points():
    assert depth_from_buffer(np.array(0.0), 0.1, 50.0) == pytest.approx(0.1)
    assert depth_from_buffer(np.array(1.0), 0.1, 50.0) == pytest.approx(50.0)


def test_vertical_fov_is_derived_from_horizontal():
    from streetloc.sim.sensors import vertical_fov_deg

    assert vertical_fov_deg(CameraParams(hfov_deg=57.0, width_px=224, height_px=224)) == pytest.approx(57.0)
    v = vertical_fov_deg(CameraParams(hfov_deg=57.0, width_px=640, height_px=480))
    assert v == pytest.approx(math.degrees(2 * math.atan(math.tan(math.radians(28.5)) * 0.75)))
