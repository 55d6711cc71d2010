"""Depth images to 2.5D images, and LiDAR scans cut to the camera's view (beyond the paper).

A depth image is back-projected with the camera's intrinsics into a point
cloud, moved from the camera into the LiDAR's frame (both are fixed to the
robot body with the same orientation, so this is a translation) and rendered
by the same PCA 2.5D steps as a LiDAR scan (:mod:`streetloc.pca25d`), on the
depth image's own pixel grid as its organised neighbourhood. A camera-only
query can then be matched against a LiDAR 2.5D map. The camera sees a 57°
wedge within its depth range where the LiDAR sees 360°, so
:func:`lidar_in_camera_view` cuts each scan to that wedge and range, for a
like-with-like database.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from streetloc.pca25d import GroundSpec, NoiseSpec, RasterSpec, rasterise, scan_to_uvh


@dataclass(frozen=True)
class CameraModel:
    """What ``sensors.json`` says of the camera, relative to the LiDAR."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    depth_min_m: float
    depth_max_m: float
    camera_in_lidar: tuple[float, float, float]  # camera position in the LiDAR frame

    @classmethod
    def from_sensors(cls, sensors: dict) -> CameraModel:
        cam, lidar = sensors["camera"], sensors["lidar"]
        k = cam["intrinsics"]
        offset = np.asarray(cam["mount_xyz_base"]) - np.asarray(lidar["mount_xyz_base"])
        return cls(k["fx"], k["fy"], k["cx"], k["cy"], k["width"], k["height"], cam["depth_min_m"],
                   cam["depth_max_m"], tuple(float(v) for v in offset))

    @property
    def half_hfov(self) -> float:
        return math.atan((self.width / 2) / self.fx)

    @property
    def half_vfov(self) -> float:
        return math.atan((self.height / 2) / self.fy)


def depth_to_points(depth_m: np.ndarray, cam: CameraModel, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image (0 = no reading) → organised (h', w', 3) points in the
    LiDAR frame and their validity, keeping every ``stride``-th pixel."""
    z = np.asarray(depth_m, dtype=np.float64)[::stride, ::stride]
    v, u = np.mgrid[0 : depth_m.shape[0] : stride, 0 : depth_m.shape[1] : stride]
    # Robot-frame camera axes: x along the optical axis, y left (−u), z up (−v).
    grid = np.stack([z, -(u - cam.cx) / cam.fx * z, -(v - cam.cy) / cam.fy * z], axis=-1)
    grid += np.asarray(cam.camera_in_lidar)
    return grid, z > 0


def depth_to_25d_image(depth_m: np.ndarray, cam: CameraModel, axes: str, *, ground: GroundSpec,
                       noise: NoiseSpec = NoiseSpec(), raster: RasterSpec = RasterSpec(),
                       stride: int = 2) -> np.ndarray:
    """A depth image → the (224, 224, 3) uint8 2.5D image, as a LiDAR scan would give."""
    grid, valid = depth_to_points(depth_m, cam, stride)
    if not valid.any():
        raise ValueError("depth image has no valid reading")
    uv, height, ranges = scan_to_uvh(grid, valid, stride / cam.fx, axes, ground, noise, wrap_columns=False)
    return rasterise(uv, height, ranges, raster)


def lidar_in_camera_view(points: np.ndarray, cam: CameraModel) -> np.ndarray:
    """The scan's points inside the camera's field of view and depth range."""
    rel = points - np.asarray(cam.camera_in_lidar)
    x = rel[:, 0]
    ahead = x > 1e-6
    safe_x = np.where(ahead, x, 1.0)
    inside = (ahead & (np.abs(rel[:, 1]) / safe_x <= math.tan(cam.half_hfov))
              & (np.abs(rel[:, 2]) / safe_x <= math.tan(cam.half_vfov))
              & (x >= cam.depth_min_m) & (x <= cam.depth_max_m))
    return points[inside]
