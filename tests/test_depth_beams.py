"""The depth image resampled at the LiDAR's beam pattern, on a real pybullet scene.

A wall and a box stand in front of the robot's sensors on a visible ground slab; the
project's camera renders the depth image and the project's LiDAR casts its scan from the
poses the robot's mounts give them, so the resampled depth can be held against the scan
that the LiDAR itself takes of the same scene.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pybullet as pb
import pytest

from streetloc.config.conditions import CONDITIONS
from streetloc.config.params import Params
from streetloc.exact import exactmath
from streetloc.imaging.depth25d import (
    CameraModel,
    NoBeamReturnError,
    beam_sampled_depth_to_25d_image,
    depth_to_beam_points,
    depth_to_points,
    lidar_in_camera_view,
)
from streetloc.imaging.pca25d import BeamPattern, GroundSpec, organise_scan
from streetloc.sim.recording import sensors_description
from streetloc.sim.sensors import Camera, Lidar
from tests.test_exactmath import EMULATED

TOLERANCE_DEG = 0.3
YAW = 0.25  # the robot's heading: the wall is seen at a slant


@dataclass(frozen=True)
class Scene:
    depth_m: np.ndarray  # as the robot records it: 0 = no reading, cut to the depth range
    scan_ranges: np.ndarray  # (beams, azimuths) the LiDAR's true ranges
    scan_valid: np.ndarray
    cam: CameraModel
    beams: BeamPattern
    ground: GroundSpec
    sensors: dict
    max_range_m: float


def _box(client: int, center: tuple[float, float, float], half: tuple[float, float, float]) -> None:
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.5, 0.4, 1],
                               physicsClientId=client)
    pb.createMultiBody(0, col, vis, center, physicsClientId=client)


@pytest.fixture(scope="module")
def scene() -> Iterator[Scene]:
    params = Params()
    sensors = sensors_description(params.simulation)
    client = pb.connect(pb.DIRECT)
    try:
        # The ground as a box, so that the camera renders it as the LiDAR hits it.
        _box(client, (0.0, 0.0, -0.05), (30.0, 30.0, 0.05))
        _box(client, (9.0, 0.0, 2.0), (0.2, 12.0, 2.0))  # a wall 9 m ahead, 4 m high
        _box(client, (4.0, 1.5, 0.75), (0.5, 0.5, 0.75))  # a box in front of it
        rot = np.array(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler([0, 0, YAW]))).reshape(3, 3)
        base = np.array([0.0, 0.0, sensors["base_height_m"]])
        lidar_origin = base + exactmath.matmul(rot, np.asarray(sensors["lidar"]["mount_xyz_base"]))
        cam_eye = base + exactmath.matmul(rot, np.asarray(sensors["camera"]["mount_xyz_base"]))
        frame = Camera(params.camera).render(client, cam_eye, rot, CONDITIONS["clear"])
        scan = Lidar(params.lidar).scan(client, lidar_origin, rot)
    finally:
        pb.disconnect(physicsClientId=client)
    cam = CameraModel.from_sensors(sensors)
    depth = np.where(frame.hit, frame.depth_m, 0.0)
    depth[(depth < cam.depth_min_m) | (depth > cam.depth_max_m)] = 0.0
    lidar = sensors["lidar"]
    yield Scene(depth, scan.ranges, scan.valid, cam,
                BeamPattern(tuple(lidar["elevation_deg"]), lidar["azimuth_steps"]),
                GroundSpec(sensors["base_height_m"] + lidar["mount_xyz_base"][2]), sensors,
                lidar["max_range_m"])


def _sample(s: Scene, max_range_m: float | None = None, tolerance_deg: float = TOLERANCE_DEG) -> np.ndarray:
    limit = s.max_range_m if max_range_m is None else max_range_m
    return depth_to_beam_points(s.depth_m, s.cam, s.beams, limit, tolerance_deg)


def _angles_deg(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    el = np.degrees(np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1])))
    return el, np.degrees(np.arctan2(points[:, 1], points[:, 0]))


def test_every_return_lies_on_a_lidar_ray_inside_the_camera_view(scene):
    pts = _sample(scene)
    assert pts.dtype == np.float64 and pts.ndim == 2 and pts.shape[1] == 3 and len(pts) > 300
    el, az = _angles_deg(pts)
    beams = np.asarray(scene.beams.elevations_deg)
    step = 360.0 / scene.beams.azimuth_steps
    # Exactly on a beam's ray (far inside the tolerance) and on an azimuth step.
    assert np.abs(el[:, None] - beams[None, :]).min(axis=1).max() < 1e-9
    assert np.abs(az / step - np.rint(az / step)).max() < 1e-9
    # Inside the camera's view: the wedge, seen from the LiDAR behind the camera, is narrower.
    assert np.abs(az).max() <= math.degrees(scene.cam.half_hfov) + step / 2
    np.testing.assert_array_equal(lidar_in_camera_view(pts, scene.cam), pts)
    # Beam-major order, one return per cell, as LidarScan.points() gives a scan.
    b = np.rint((el - beams[0]) / (beams[1] - beams[0])).astype(int)
    k = np.rint(az / step).astype(int) % scene.beams.azimuth_steps
    cells = b * scene.beams.azimuth_steps + k
    assert (np.diff(cells) > 0).all()
    grid, valid = organise_scan(pts, beams, scene.beams.azimuth_steps)
    assert valid.sum() == len(pts)


def test_ranges_agree_with_the_lidar_where_both_see(scene):
    grid, valid = organise_scan(_sample(scene), np.asarray(scene.beams.elevations_deg),
                                scene.beams.azimuth_steps)
    both = valid & scene.scan_valid
    assert both.sum() > 100
    dr = np.abs(np.linalg.norm(grid, axis=-1) - scene.scan_ranges)[both]
    assert np.median(dr) <= 0.05
    # Most returns agree closely; the rest are the edges that the camera, 0.43 m ahead of
    # and 0.15 m below the LiDAR, sees around.
    assert (dr < 0.1).mean() > 0.9


def _reference(s: Scene, max_range_m: float, tolerance_deg: float) -> dict[int, float]:
    """The same selection written with angles (numpy's arctan2; fine in a test): cell → range."""
    grid, valid = depth_to_points(s.depth_m, s.cam)
    pts, pixel = grid[valid], np.flatnonzero(valid)
    el, az = _angles_deg(pts)
    r = np.linalg.norm(pts, axis=1)
    steps, step = s.beams.azimuth_steps, 360.0 / s.beams.azimuth_steps
    k = np.floor(az / step + 0.5).astype(int) % steps
    rays = Lidar(Params().lidar).directions
    found = {}
    for b, e in enumerate(s.beams.elevations_deg):
        near = np.flatnonzero((np.abs(el - e) <= tolerance_deg) & (pts[:, 0] > 0))
        d = rays[b, k[near]]
        cross = np.linalg.norm(np.cross(pts[near], d), axis=1)
        angle = np.arctan2(cross, np.sum(pts[near] * d, axis=1))
        order = np.lexsort((pixel[near], r[near], angle, k[near]))
        cells = k[near][order]
        first = np.r_[True, cells[1:] != cells[:-1]]
        for i in near[order][first]:
            found[b * steps + k[i]] = r[i]
    cells = np.array(sorted(found))
    ranges = np.array([found[c] for c in cells])
    b, k = np.divmod(cells, steps)
    pts = rays[b, k] * ranges[:, None]
    in_view = np.array([len(lidar_in_camera_view(p[None], s.cam)) == 1 for p in pts])
    keep = (ranges <= max_range_m) & in_view
    return dict(zip(cells[keep].tolist(), ranges[keep].tolist()))


# 0.05°: many cells without a candidate (the window's ends matter); 1.4°: neighbouring windows overlap.
@pytest.mark.parametrize("tolerance_deg", [0.05, TOLERANCE_DEG, 1.4])
def test_each_cell_takes_the_depth_point_nearest_its_ray(scene, tolerance_deg):
    pts = _sample(scene, tolerance_deg=tolerance_deg)
    grid, valid = organise_scan(pts, np.asarray(scene.beams.elevations_deg), scene.beams.azimuth_steps)
    ref = _reference(scene, scene.max_range_m, tolerance_deg)
    cells = np.flatnonzero(valid.ravel())
    assert cells.tolist() == sorted(ref)
    np.testing.assert_allclose(np.linalg.norm(grid.reshape(-1, 3)[cells], axis=1),
                               [ref[c] for c in cells], rtol=1e-12)


@pytest.mark.parametrize("angles_deg", [[(j - 0.5) * 1.0 for j in range(-89, 91)],  # 360 azimuth steps
                                        [(j - 0.5) * 360 / 4096 for j in range(-1023, 1025)],
                                        [-14.0 + 2.0 * j for j in range(15)], [3.0], []])
def test_interval_lookup_agrees_with_a_binary_search(angles_deg):
    """The table lookup that places tangents between cell edges (numpy's searchsorted is
    too slow there), on random values and on the edges themselves and their neighbours."""
    from streetloc.imaging.depth25d import _Intervals

    intervals = _Intervals.of(angles_deg)
    edges = intervals.edges[1:-1]
    random = np.tan(np.radians(np.random.default_rng(0).uniform(-89.999, 89.999, 100_000)))
    v = np.concatenate([random, edges, np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf),
                        [-1e300, 0.0, 1e300]])
    np.testing.assert_array_equal(intervals.index(v), np.searchsorted(edges, v, side="right"))


@pytest.mark.parametrize("stride", [1, 2, 3])
def test_back_projection_has_the_bits_of_the_full_pixel_grid_formula(scene, stride):
    """depth_to_points (which the dense depth25d images read) computes per row and column
    coefficient now; its points must keep the bits of the plain per-pixel formula."""
    cam, depth = scene.cam, scene.depth_m
    z = depth[::stride, ::stride]
    v, u = np.mgrid[0 : depth.shape[0] : stride, 0 : depth.shape[1] : stride]
    grid = np.stack([z, -(u - cam.cx) / cam.fx * z, -(v - cam.cy) / cam.fy * z], axis=-1)
    grid += np.asarray(cam.camera_in_lidar)
    points, valid = depth_to_points(depth, cam, stride)
    np.testing.assert_array_equal(points, grid)
    np.testing.assert_array_equal(valid, z > 0)
    assert points.flags.c_contiguous


def test_returns_beyond_the_maximum_range_are_dropped(scene):
    full = _sample(scene)
    near = _sample(scene, max_range_m=6.0)
    r = np.linalg.norm(full, axis=1)
    assert 0 < len(near) < len(full) and (r > 6.0).sum() > 100  # the wall is beyond 6 m
    assert np.linalg.norm(near, axis=1).max() <= 6.0
    np.testing.assert_array_equal(near, full[r <= 6.0])


def test_no_reading_gives_no_return_and_no_image(scene):
    blank = np.zeros_like(scene.depth_m)
    pts = depth_to_beam_points(blank, scene.cam, scene.beams, scene.max_range_m, TOLERANCE_DEG)
    assert pts.shape == (0, 3) and pts.dtype == np.float64
    with pytest.raises(ValueError, match="no return on the LiDAR's beams") as err:
        beam_sampled_depth_to_25d_image(blank, scene.cam, "heading", ground=scene.ground, beams=scene.beams,
                                        max_range_m=scene.max_range_m, tolerance_deg=TOLERANCE_DEG)
    assert isinstance(err.value, NoBeamReturnError)


@pytest.mark.parametrize("tolerance_deg", [0.0, -0.1, 75.5])  # 75.5°: the top beam's window passes 90°
def test_a_tolerance_without_meaning_is_refused(scene, tolerance_deg):
    with pytest.raises(ValueError, match="tolerance"):
        _sample(scene, tolerance_deg=tolerance_deg)


def test_the_25d_image_is_the_lidar_path_of_the_resampled_points(scene):
    from streetloc.imaging.pca25d import lidar_to_25d_image

    img = beam_sampled_depth_to_25d_image(scene.depth_m, scene.cam, "heading", ground=scene.ground,
                                          beams=scene.beams, max_range_m=scene.max_range_m,
                                          tolerance_deg=TOLERANCE_DEG)
    assert img.shape == (224, 224, 3) and img.dtype == np.uint8 and img.any()
    np.testing.assert_array_equal(img, lidar_to_25d_image(_sample(scene), "heading", ground=scene.ground,
                                                          beams=scene.beams))


def test_the_scans_outlier_filter_acts_on_the_resampled_points(scene):
    """``keep`` (DROR in the pipeline) filters the beam points before the raster, as a scan's."""
    from streetloc.imaging.dror import dror_keep_mask
    from streetloc.imaging.pca25d import lidar_to_25d_image

    pts = _sample(scene)
    mask = dror_keep_mask(pts, azimuth_angle_deg=1.0)
    img = beam_sampled_depth_to_25d_image(scene.depth_m, scene.cam, "heading", ground=scene.ground,
                                          beams=scene.beams, max_range_m=scene.max_range_m,
                                          tolerance_deg=TOLERANCE_DEG,
                                          keep=lambda p: dror_keep_mask(p, azimuth_angle_deg=1.0))
    np.testing.assert_array_equal(img, lidar_to_25d_image(pts[mask], "heading", ground=scene.ground,
                                                          beams=scene.beams))
    with pytest.raises(NoBeamReturnError):  # nothing kept: no image
        beam_sampled_depth_to_25d_image(scene.depth_m, scene.cam, "heading", ground=scene.ground,
                                        beams=scene.beams, max_range_m=scene.max_range_m,
                                        tolerance_deg=TOLERANCE_DEG, keep=lambda p: np.zeros(len(p), bool))


PROBE = r"""
import hashlib, json, sys
import numpy as np
from streetloc.imaging.depth25d import CameraModel, beam_sampled_depth_to_25d_image, depth_to_beam_points
from streetloc.imaging.pca25d import BeamPattern, GroundSpec

sensors, depth = json.loads(sys.argv[1]), np.load(sys.argv[2])
cam, lidar = CameraModel.from_sensors(sensors), sensors["lidar"]
beams = BeamPattern(tuple(lidar["elevation_deg"]), lidar["azimuth_steps"])
ground = GroundSpec(sensors["base_height_m"] + lidar["mount_xyz_base"][2])
pts = depth_to_beam_points(depth, cam, beams, lidar["max_range_m"], float(sys.argv[3]))
img = beam_sampled_depth_to_25d_image(depth, cam, "heading", ground=ground, beams=beams,
                                      max_range_m=lidar["max_range_m"], tolerance_deg=float(sys.argv[3]))
print(hashlib.md5(pts.tobytes()).hexdigest(), hashlib.md5(img.tobytes()).hexdigest())
"""


def test_same_bits_on_an_emulated_avx2_cpu(scene, tmp_path):
    np.save(tmp_path / "depth.npy", scene.depth_m)
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(scene.sensors), str(tmp_path / "depth.npy"),
                          str(TOLERANCE_DEG)], env={**os.environ, **EMULATED["avx2"]}, capture_output=True,
                         text=True, check=True).stdout.split()
    img = beam_sampled_depth_to_25d_image(scene.depth_m, scene.cam, "heading", ground=scene.ground,
                                          beams=scene.beams, max_range_m=scene.max_range_m,
                                          tolerance_deg=TOLERANCE_DEG)
    assert out == [hashlib.md5(_sample(scene).tobytes()).hexdigest(), hashlib.md5(img.tobytes()).hexdigest()]
