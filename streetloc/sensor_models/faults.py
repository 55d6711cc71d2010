"""Sensor faults: what a failing LiDAR or camera delivers, applied to recorded frames.

* LiDAR dropout: each return is lost with probability ``lidar_dropout``.
* LiDAR range noise: Gaussian, σ ``lidar_range_sigma_m``, along each return's
  ray, on top of the condition's own noise.
* Camera exposure: the 8-bit image multiplied by ``camera_exposure``, rounded
  and clipped (a gain set wrong after the sensor).
* Camera blackout: black images and no depth.

A fault acts on what a sensor delivers to the recorder, not on the controller's
own short-range scan, so a faulted drive follows the clear drive's trajectory
exactly. Faults are therefore applied to a drive's recorded frames: the
``simulate`` stage records a drive and then faults its frames, and a robustness
variant faults the clear query recording instead of driving it again — one
function, the same bytes. Every frame draws from its own generator, seeded from
(drive seed, frame), so frames can be faulted in any order; a drive without
faults draws nothing.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.config.params import DriveParams
from streetloc.core.io import (
    InputError,
    read_depth_png,
    read_pcd_with_intensity,
    read_rgb_png,
    write_depth_png,
    write_pcd,
    write_rgb_png,
)

FAULT_STREAM = 13  # keeps the faults' random numbers apart from every other generator's
SENSOR_FILES: dict[str, tuple[tuple[str, str], ...]] = {
    "lidar": (("lidar", "pcd"),),
    "camera": (("rgb", "png"), ("depth", "png")),
}
DRIVE_FILES = ("poses.csv", "sensors.json", "groundtruth.tum")


def faulted_sensors(drive: DriveParams) -> tuple[str, ...]:
    """The sensors the drive's faults change, in ``SENSOR_FILES`` order."""
    out = []
    if drive.lidar_dropout > 0 or drive.lidar_range_sigma_m > 0:
        out.append("lidar")
    if drive.camera_exposure != 1.0 or drive.camera_blackout:
        out.append("camera")
    return tuple(out)


def fault_lidar(points: np.ndarray, intensity: np.ndarray | None, drive: DriveParams, min_range_m: float,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
    """LiDAR returns (m, 3) in the sensor frame and their intensities (kept alongside) after
    dropout, then range noise."""
    if drive.lidar_dropout > 0:
        keep = rng.random(len(points)) >= drive.lidar_dropout
        points = points[keep]
        intensity = None if intensity is None else intensity[keep]
    if drive.lidar_range_sigma_m > 0:
        r = np.linalg.norm(points, axis=1)
        noisy = np.maximum(r + rng.normal(0.0, drive.lidar_range_sigma_m, len(r)), min_range_m)
        points = points * (noisy / np.maximum(r, 1e-9))[:, None]
    return points, intensity


def fault_camera(rgb: np.ndarray, depth_m: np.ndarray, drive: DriveParams) -> tuple[np.ndarray, np.ndarray]:
    """The camera's RGB and depth after the exposure fault and blackout (no random draws)."""
    if drive.camera_exposure != 1.0:
        rgb = np.clip(np.rint(rgb.astype(np.float32) * np.float32(drive.camera_exposure)), 0, 255
                      ).astype(np.uint8)
    if drive.camera_blackout:
        rgb, depth_m = np.zeros_like(rgb), np.zeros_like(depth_m)
    return rgb, depth_m


def fault_recording(src: Path, dst: Path, drive: DriveParams, min_range_m: float) -> tuple[str, ...]:
    """Fault the frames of the drive recorded in ``src`` into ``dst`` (``src`` itself for in
    place): ``dst`` gets the drive's files (poses, sensors, ground truth) and the faulted
    sensors' frames only. Returns the faulted sensors."""
    sensors = faulted_sensors(drive)
    if not sensors and src == dst:
        return sensors
    poses_path = src / "poses.csv"
    if not poses_path.is_file():
        raise InputError(f"{poses_path}: missing (run the simulate stage first)")
    frames = pd.read_csv(poses_path)["frame"].astype(int).tolist()
    if src != dst:
        dst.mkdir(parents=True, exist_ok=True)
        for name in DRIVE_FILES:
            shutil.copyfile(src / name, dst / name)
    for sub, _ in (f for s in sensors for f in SENSOR_FILES[s]):
        (dst / sub).mkdir(parents=True, exist_ok=True)
    for frame in frames:
        name = f"{frame:06d}"
        if "lidar" in sensors:
            rng = np.random.default_rng([drive.seed, frame, FAULT_STREAM])
            points, intensity = read_pcd_with_intensity(src / "lidar" / f"{name}.pcd")
            write_pcd(dst / "lidar" / f"{name}.pcd", *fault_lidar(points, intensity, drive, min_range_m, rng))
        if "camera" in sensors:
            rgb, depth = fault_camera(read_rgb_png(src / "rgb" / f"{name}.png"),
                                      read_depth_png(src / "depth" / f"{name}.png"), drive)
            write_rgb_png(dst / "rgb" / f"{name}.png", rgb)
            write_depth_png(dst / "depth" / f"{name}.png", depth)
    return sensors


def same_trajectory(variant: Path, clear: Path) -> bool:
    """Whether a re-recorded drive has the clear drive's poses, in every column but the
    condition's name."""
    try:
        a, b = pd.read_csv(variant / "poses.csv"), pd.read_csv(clear / "poses.csv")
    except (OSError, ValueError) as exc:
        raise InputError(f"{variant} or {clear}: unreadable poses.csv ({exc})") from None
    return a.shape == b.shape and a.drop(columns=["condition"]).equals(b.drop(columns=["condition"]))


def same_recording_of(variant: Path, clear: Path, sensor: str) -> bool:
    """Whether a re-recorded drive's ``sensor`` frames are byte-identical to the clear drive's,
    on the same trajectory."""
    if not same_trajectory(variant, clear):
        return False
    frames = pd.read_csv(variant / "poses.csv")["frame"].astype(int)
    return all((variant / sub / name).read_bytes() == (clear / sub / name).read_bytes()
               for sub, ext in SENSOR_FILES[sensor] for name in (f"{f:06d}.{ext}" for f in frames))
