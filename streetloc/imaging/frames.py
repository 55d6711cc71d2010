"""Every recorded frame of a drive → the images the CNN reads.

Per drive, under ``<out>/<drive>/``: ``lidar25d/`` (PCA 2.5D image of the full
scan), ``lidar25d_thinned/`` (the same scan thinned as fog of MOR
``images.thinned_mor_m`` thins it: a return is kept where its power, from its intensity,
attenuated two-way still reaches the detection threshold; the map's views as the LiDAR
would see them in fog), ``lidar25d_fov/`` (the scan cut
to the camera's view and depth range),
``lidar25d_fov_back/`` (the same for a camera facing backwards, in its own frame),
on the map drive also ``lidar25d_fov_yaw<δ>/`` and ``lidar25d_fov_back_yaw<δ>/`` for each
``images.fov_yaw_offsets_deg`` δ (the two wedges with the camera turned by δ, left positive:
the camera-only database's views of a place at other headings),
``fusion/`` (IHS RGB-D fusion), ``depth25d/`` (the depth image as a 2.5D
image, sampled as ``images.depth_sampling`` says: at the LiDAR's beams × azimuth steps,
like a scan, or dense), ``depth25d_dense/`` (all of the depth image, whatever the
sampling, for comparison) and ``index.csv``, one row per frame of ``poses.csv``. Frames are
independent and are processed ``images.workers`` at a time through the executor
(:mod:`streetloc.core.executor`; every scan de-noised by DROR first where ``images.dror``);
each writes its own files and the index is merged in frame order, so the output does not
depend on the backend or the number of workers.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.config.params import ExecutorParams, ImagesParams
from streetloc.core.executor import Executor
from streetloc.core.io import (
    InputError,
    atomic_write_text,
    read_depth_png,
    read_pcd_with_intensity,
    read_rgb_png,
    write_rgb_png,
)
from streetloc.exact import exactmath
from streetloc.imaging.depth25d import (
    CameraModel,
    NoBeamReturnError,
    beam_sampled_depth_to_25d_image,
    depth_to_25d_image,
    lidar_in_camera_view,
)
from streetloc.imaging.dror import dror_keep_mask
from streetloc.imaging.ihs import fuse_rgbd
from streetloc.imaging.kinds import (
    DRIVES,
    FOV_KINDS,
    KINDS,
    POSE_COLUMNS,
    drive_kinds,
    kind_sensor,
    split_turned_view,
)
from streetloc.imaging.pca25d import BeamPattern, GroundSpec, NoiseSpec, RasterSpec, lidar_to_25d_image
from streetloc.sensor_models import weather
from streetloc.sensor_models.beams import lidar_height_m


@dataclass(frozen=True)
class ImageSpecs:
    """Everything a frame's transforms need, from params and the drive's ``sensors.json``."""

    axes: str
    ground: GroundSpec
    noise: NoiseSpec
    raster: RasterSpec
    beams: BeamPattern
    camera: CameraModel | None  # None: drives without a camera (only LiDAR kinds made)
    fusion_mode: str
    fusion_weight: float
    depth_stride: int
    thinned_mor_m: float
    detection_threshold: float | None
    intensity_saturation_m: float | None
    dror: DrorSpec | None
    depth_sampling: str
    beam_tolerance_deg: float
    lidar_max_range_m: float


def turn_about_z(points: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Points (m, 3) of a sensor frame in the frame turned by ``yaw_deg`` about z (left
    positive): what the sensor would record of the same returns turned by that much."""
    rad = np.radians(np.array([yaw_deg], np.float64))
    c, s = float(exactmath.cos(rad)[0]), float(exactmath.sin(rad)[0])
    # exactmath.rotate(p, R) = p @ Rᵀ: R = Rz(−yaw), the inverse of the sensor's turn.
    return exactmath.rotate(points, np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]))


def image_specs(p: ImagesParams, sensors: dict) -> ImageSpecs:
    lidar = sensors["lidar"]
    return ImageSpecs(
        axes=p.axes,
        ground=GroundSpec(lidar_height_m(sensors), p.ground_band_m,
                          p.ground_clearance_m),
        noise=NoiseSpec(p.noise_filter, p.noise_min_radius_m, p.noise_spacing_factor, p.noise_min_close,
                        p.noise_residual_factor),
        raster=RasterSpec(224, p.extent_m, p.height_max_m, p.density_max, lidar["max_range_m"]),
        beams=BeamPattern(tuple(lidar["elevation_deg"]), lidar["azimuth_steps"]),
        camera=CameraModel.from_sensors(sensors) if "camera" in sensors else None,
        fusion_mode=p.fusion_mode,
        fusion_weight=p.fusion_weight,
        depth_stride=p.depth_stride,
        thinned_mor_m=p.thinned_mor_m,
        detection_threshold=lidar.get("detection_threshold"),
        intensity_saturation_m=lidar.get("intensity_saturation_m"),
        dror=DrorSpec(p.dror_radius_multiplier, 360.0 / lidar["azimuth_steps"], p.dror_min_neighbours,
                      p.dror_min_radius_m) if p.dror else None,
        depth_sampling=p.depth_sampling,
        beam_tolerance_deg=p.beam_tolerance_deg,
        lidar_max_range_m=lidar["max_range_m"],
    )


@dataclass(frozen=True)
class DrorSpec:
    """Dynamic radius outlier removal (:mod:`streetloc.imaging.dror`) of every LiDAR scan."""

    radius_multiplier: float
    azimuth_angle_deg: float
    min_neighbours: int
    min_radius_m: float

    def keep(self, points: np.ndarray) -> np.ndarray:
        return dror_keep_mask(points, self.radius_multiplier, self.azimuth_angle_deg, self.min_neighbours,
                              self.min_radius_m)


def thin_like_fog(points: np.ndarray, intensity: np.ndarray, mor_m: float, threshold: float,
                  saturation_m: float) -> np.ndarray:
    """The returns a LiDAR would still get through fog of meteorological optical range
    ``mor_m``: each return's power from its recorded 8-bit intensity, attenuated two-way
    (Hahner et al., ICCV 2021, :mod:`streetloc.sensor_models.weather`), kept where it still reaches the
    detection ``threshold``; deterministic, as the fog model is."""
    r = np.sqrt(np.einsum("ij,ij->i", points, points))
    power = np.asarray(intensity, np.float64) / (255.0 * math.pi * saturation_m * saturation_m)
    attenuated = power * exactmath.exp(-2.0 * weather.extinction_from_mor(mor_m) * r)
    return points[attenuated >= threshold]


def frame_images(points: np.ndarray | None, rgb: np.ndarray | None, depth_m: np.ndarray | None,
                 s: ImageSpecs, kinds: tuple[str, ...] = KINDS, intensity: np.ndarray | None = None
                 ) -> dict[str, np.ndarray]:
    """The images of one frame, of ``kinds``; a kind's sensor may be None when the kind is not
    asked for. ``intensity`` (the returns' 8-bit intensities) is needed for the fog-thinned
    view only. With ``s.dror`` every scan is de-noised by DROR first."""
    if points is not None and s.dror is not None and len(points):
        keep = s.dror.keep(points)
        points = points[keep]
        intensity = None if intensity is None else intensity[keep]
    blank = np.zeros((s.raster.size_px, s.raster.size_px, 3), np.uint8)
    # The camera's wedge fills a forward-looking image (heading axes only: the
    # paper's PCA axes centre every scan on its centroid).
    view = replace(s.raster, forward=s.axes == "heading")

    def dense_depth_image() -> np.ndarray:
        if not (depth_m > 0).any():
            return blank
        return depth_to_25d_image(depth_m, s.camera, s.axes, ground=s.ground, noise=s.noise, raster=view,
                                  stride=s.depth_stride)

    def depth_image() -> np.ndarray:
        if s.depth_sampling == "dense":
            return dense_depth_image()
        try:
            return beam_sampled_depth_to_25d_image(
                depth_m, s.camera, s.axes, ground=s.ground, beams=s.beams, noise=s.noise, raster=view,
                max_range_m=s.lidar_max_range_m, tolerance_deg=s.beam_tolerance_deg,
                keep=s.dror.keep if s.dror is not None else None)  # de-noised as the scans are
        except NoBeamReturnError:  # no return on the LiDAR's beams (a blank or a too-near view)
            return blank

    def lidar_image(pts: np.ndarray, raster: RasterSpec) -> np.ndarray:
        if not len(pts):
            return blank
        return lidar_to_25d_image(pts, s.axes, ground=s.ground, beams=s.beams, noise=s.noise, raster=raster)

    def thinned() -> np.ndarray:
        if intensity is None or s.detection_threshold is None or s.intensity_saturation_m is None:
            raise InputError("the fog-thinned LiDAR view needs the scans' intensities and the "
                             "sensor's detection_threshold and intensity_saturation_m in sensors.json")
        return thin_like_fog(points, intensity, s.thinned_mor_m, s.detection_threshold,
                             s.intensity_saturation_m)

    def wedge(base: str, yaw_deg: float) -> np.ndarray:  # a camera-view wedge (FOV_KINDS), turned
        # lidar25d_fov_back: what a camera facing backwards would see, in its own frame: the
        # database view for a query that drives the street the other way.
        pts = points * np.array([-1.0, -1.0, 1.0]) if base == "lidar25d_fov_back" else points
        return lidar_image(lidar_in_camera_view(turn_about_z(pts, yaw_deg) if yaw_deg else pts, s.camera),
                           view)

    makers = {
        "lidar25d": lambda: lidar_image(points, s.raster),
        "lidar25d_thinned": lambda: lidar_image(thinned(), s.raster) if s.thinned_mor_m > 0 else blank,
        "fusion": lambda: fuse_rgbd(rgb, depth_m, depth_min_m=s.camera.depth_min_m,
                                    depth_max_m=s.camera.depth_max_m, mode=s.fusion_mode,
                                    weight=s.fusion_weight, size_px=s.raster.size_px),
        "depth25d": depth_image,
        "depth25d_dense": dense_depth_image,
    }
    views = {kind: split_turned_view(kind) for kind in kinds}
    return {kind: wedge(*views[kind]) if views[kind][0] in FOV_KINDS else makers[kind]() for kind in kinds}


def load_frame(raw_drive: Path, frame: int, sensors: tuple[str, ...] = ("lidar", "camera")
               ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    """A frame's (points, rgb, depth, the points' intensities); None for a sensor not in
    ``sensors`` (and for intensities where the scan has none)."""
    name = f"{frame:06d}"
    points = rgb = depth = intensity = None
    if "lidar" in sensors:
        points, intensity = read_pcd_with_intensity(raw_drive / "lidar" / f"{name}.pcd")
        if len(points) == 0:
            raise InputError(f"{raw_drive / 'lidar' / f'{name}.pcd'}: empty or corrupt point cloud")
    if "camera" in sensors:
        rgb = read_rgb_png(raw_drive / "rgb" / f"{name}.png")
        depth = read_depth_png(raw_drive / "depth" / f"{name}.png")
    return points, rgb, depth, intensity


def _process(frame: int, raw_drive: Path, out_drive: Path, specs: ImageSpecs, kinds: tuple[str, ...]) -> dict:
    sensors = tuple(sorted({kind_sensor(k) for k in kinds}))
    points, rgb, depth, intensity = load_frame(raw_drive, frame, sensors)
    images = frame_images(points, rgb, depth, specs, kinds, intensity)
    name = f"{frame:06d}.png"
    for kind, img in images.items():
        write_rgb_png(out_drive / kind / name, img)
    return {"frame": frame, **({"lidar_points": len(points)} if points is not None else {}),
            **{f"{k}_pixels": int((img.any(axis=2)).sum()) for k, img in images.items()}}


def read_drive_inputs(raw_drive: Path) -> tuple[pd.DataFrame, dict]:
    for name in ("poses.csv", "sensors.json"):
        if not (raw_drive / name).is_file():
            raise InputError(f"{raw_drive / name}: missing (run the simulate stage first)")
    try:
        poses = pd.read_csv(raw_drive / "poses.csv")
        sensors = json.loads((raw_drive / "sensors.json").read_text())
    except (ValueError, json.JSONDecodeError) as exc:
        raise InputError(f"{raw_drive}: unreadable poses.csv or sensors.json ({exc})") from exc
    missing = [c for c in POSE_COLUMNS if c not in poses.columns]
    if missing:
        raise InputError(f"{raw_drive / 'poses.csv'}: missing column(s) {', '.join(missing)}")
    if poses[list(POSE_COLUMNS)].isna().any().any():
        bad = int(poses.index[poses[list(POSE_COLUMNS)].isna().any(axis=1)][0])
        raise InputError(f"{raw_drive / 'poses.csv'}: empty values in row {bad}")
    return poses, sensors


def make_drive_images(raw_drive: Path, out_drive: Path, p: ImagesParams, kinds: tuple[str, ...] = KINDS,
                      executor: Executor | None = None) -> pd.DataFrame:
    """All frames of one drive, images of ``kinds`` (reading only their sensors' frames), on
    ``executor`` (None: local processes); returns the index table aligned with ``poses.csv``."""
    poses, sensors = read_drive_inputs(raw_drive)
    specs = image_specs(p, sensors)
    for kind in kinds:
        (out_drive / kind).mkdir(parents=True, exist_ok=True)
    frames = poses["frame"].astype(int).tolist()
    work = partial(_process, raw_drive=raw_drive, out_drive=out_drive, specs=specs, kinds=kinds)
    executor = executor or Executor(ExecutorParams())
    rows = list(executor.map(work, frames, p.workers, f"images {raw_drive.name}", unit="frame",
                             chunksize=16))
    stats = pd.DataFrame(rows)
    index = poses[list(POSE_COLUMNS)].copy()
    for kind in kinds:
        index[kind] = [f"{kind}/{f:06d}.png" for f in frames]
    index = index.merge(stats, on="frame", how="left")
    atomic_write_text(out_drive / "index.csv", index.to_csv(index=False, float_format="%.6f"))
    return index


def make_images(raw_dir: Path, out_dir: Path, p: ImagesParams, executor: Executor | None = None,
                sensors: tuple[str, ...] = ("lidar", "camera")) -> dict[str, pd.DataFrame]:
    """Both drives' images of the kinds their ``sensors`` make (:func:`drive_kinds`)."""
    return {d: make_drive_images(raw_dir / d, out_dir / d, p, drive_kinds(d, p, sensors), executor)
            for d in DRIVES}
