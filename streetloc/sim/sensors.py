"""The robot's sensors: a multi-beam LiDAR (ray casts) and an RGB-D camera (renders).

LiDAR: one ``rayTestBatch`` call per scan (beams × azimuths ≤ 16383 rays,
since pybullet returns nothing for a batch of exactly 16384). A scan is taken
at one instant (no motion distortion). Points are in the sensor frame: x
forward, y left, z up, fixed to the robot body.

Camera: TinyRenderer, with the light passed on every call (TinyRenderer
keeps light settings between calls otherwise). Depth is the optical-axis
distance recovered from the depth buffer, ``z = far·near / (far − (far −
near)·b)``; pixels with ``b = 1`` hit nothing (sky).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from streetloc.config.conditions import Condition
from streetloc.config.params import CameraParams, LidarParams
from streetloc.exact import exactmath
from streetloc.sensor_models.beams import beam_directions
from streetloc.sensor_models.camera_condition import light_direction


def cast_rays(client: int, origins: np.ndarray, ends: np.ndarray, num_threads: int,
              normals: bool = False) -> tuple[np.ndarray, ...]:
    """Cast rays (n, 3) → (hit fraction (n,), hit body id (n,), -1 = no hit), and with
    ``normals`` the surface normals at the hits (n, 3) as well."""
    import pybullet as pb

    n = len(origins)
    fraction, body = np.ones(n), np.full(n, -1, dtype=np.int64)
    normal = np.zeros((n, 3)) if normals else None
    step = pb.MAX_RAY_INTERSECTION_BATCH_SIZE - 1  # a full 16384 batch returns nothing
    for i in range(0, n, step):
        hits = pb.rayTestBatch(origins[i:i + step], ends[i:i + step], numThreads=num_threads,
                               physicsClientId=client)
        body[i:i + step] = [h[0] for h in hits]
        fraction[i:i + step] = [h[2] for h in hits]
        if normals:
            normal[i:i + step] = [h[4] for h in hits]
    return (fraction, body) if normal is None else (fraction, body, normal)


@dataclass(frozen=True)
class LidarScan:
    ranges: np.ndarray  # (beams, azimuths) metres
    valid: np.ndarray  # (beams, azimuths) bool
    directions: np.ndarray  # (beams, azimuths, 3) sensor frame
    body: np.ndarray | None = None  # (beams, azimuths) hit body id, -1 none (``surfaces=True``)
    cos_incidence: np.ndarray | None = None  # (beams, azimuths) cosine ray ↔ surface normal

    def points(self) -> np.ndarray:
        """Valid returns as (m, 3) points in the sensor frame, beam-major order."""
        return (self.directions * self.ranges[..., None])[self.valid]


class Lidar:
    def __init__(self, p: LidarParams) -> None:
        self.params = p
        self.elevations = np.linspace(p.elevation_deg[0], p.elevation_deg[1], p.beams)
        self.azimuths = np.arange(p.azimuth_steps) * 360.0 / p.azimuth_steps
        self.directions = beam_directions(self.elevations, self.azimuths)

    def scan(self, client: int, origin: np.ndarray, rotation: np.ndarray,
             max_range: float | None = None, directions: np.ndarray | None = None,
             surfaces: bool = False) -> LidarScan:
        """True ranges from ``origin`` with the sensor rotated by ``rotation`` (3×3); with
        ``surfaces`` also what each ray hit and at which incidence (for the intensity)."""
        p = self.params
        dirs = self.directions if directions is None else directions
        far = p.max_range_m if max_range is None else max_range
        world = exactmath.rotate(dirs.reshape(-1, 3), rotation)
        start = origin + world * p.min_range_m
        shape = dirs.shape[:-1]
        cast = cast_rays(client, start, origin + world * far, p.num_threads, normals=surfaces)
        frac = cast[0]
        hit = frac < 1.0
        ranges = p.min_range_m + frac * (far - p.min_range_m)
        if not surfaces:
            return LidarScan(ranges.reshape(shape), hit.reshape(shape), dirs)
        normal = cast[2]
        # |cos| of the angle between the ray and the surface normal, summed in a fixed order.
        cos = np.abs(world[:, 0] * normal[:, 0] + world[:, 1] * normal[:, 1] + world[:, 2] * normal[:, 2])
        return LidarScan(ranges.reshape(shape), hit.reshape(shape), dirs, cast[1].reshape(shape),
                         np.where(hit, np.minimum(cos, 1.0), 0.0).reshape(shape))


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def as_dict(self) -> dict[str, float]:
        return {"width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy,
                "cx": self.cx, "cy": self.cy}


def camera_intrinsics(c: CameraParams) -> Intrinsics:
    """Pinhole intrinsics of TinyRenderer's image.

    TinyRenderer samples pixel (u, v) at NDC x = 2u/w − 1, y = 1 − 2(v + 1)/h
    (measured against ray casts in ``tests/test_sensors.py``), so the principal
    point is (w/2, h/2 − 1), not the usual ((w − 1)/2, (h − 1)/2).
    """
    fx = (c.width_px / 2) / math.tan(math.radians(c.hfov_deg) / 2)
    return Intrinsics(c.width_px, c.height_px, fx, fx, c.width_px / 2, c.height_px / 2 - 1.0)


def vertical_fov_deg(c: CameraParams) -> float:
    """``computeProjectionMatrixFOV`` takes the vertical FOV; ours is horizontal."""
    return math.degrees(2 * math.atan(math.tan(math.radians(c.hfov_deg) / 2)
                                      * c.height_px / c.width_px))


def depth_from_buffer(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """OpenGL depth buffer in [0, 1] → metric depth along the optical axis."""
    return far * near / (far - (far - near) * np.asarray(buffer, dtype=np.float64))


@dataclass(frozen=True)
class CameraFrame:
    rgb_linear: np.ndarray  # (h, w, 3) float32 in [0, 1]
    depth_m: np.ndarray  # (h, w) optical-axis depth, metres
    hit: np.ndarray  # (h, w) bool, False where the ray hits nothing
    sin_elevation: np.ndarray  # (h, w) sine of each pixel ray's elevation


class Camera:
    def __init__(self, p: CameraParams) -> None:
        import pybullet as pb

        self._pb, self.params = pb, p
        self.intrinsics = camera_intrinsics(p)
        self.projection = pb.computeProjectionMatrixFOV(vertical_fov_deg(p), p.width_px / p.height_px,
                                                        p.near_m, p.far_m)
        k = self.intrinsics
        u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
        # Ray directions in the robot frame (x forward, y left, z up).
        rays = np.stack([np.ones_like(u, float), -(u - k.cx) / k.fx, -(v - k.cy) / k.fy], -1)
        self._unit_rays = (rays / np.linalg.norm(rays, axis=-1, keepdims=True)).astype(np.float32)

    def render(self, client: int, eye: np.ndarray, rotation: np.ndarray, cond: Condition
               ) -> CameraFrame:
        pb, p = self._pb, self.params
        forward, up = rotation[:, 0], rotation[:, 2]
        view = pb.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), up.tolist())
        _, _, rgba, depth_buf, _ = pb.getCameraImage(
            p.width_px, p.height_px, view, self.projection, renderer=pb.ER_TINY_RENDERER,
            lightDirection=light_direction(cond), lightColor=list(cond.light_color),
            lightDistance=100.0, shadow=int(p.shadows), lightAmbientCoeff=cond.ambient,
            lightDiffuseCoeff=cond.diffuse, lightSpecularCoeff=cond.specular,
            flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=client)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(p.height_px, p.width_px, 4)
        buf = np.asarray(depth_buf, dtype=np.float64).reshape(p.height_px, p.width_px)
        # Sine of each pixel ray's elevation: the world-z component of the unit ray.
        sin_elevation = exactmath.matmul(self._unit_rays, rotation[2].astype(np.float32))
        return CameraFrame(rgba[..., :3].astype(np.float32) / np.float32(255.0),
                           depth_from_buffer(buf, p.near_m, p.far_m), buf < 1.0, sin_elevation)
