"""LiDAR geometry: the beams' ray directions and the sensor's height, as a drive's
``sensors.json`` describes it (read by the simulation, the images and the ICP alike)."""

from __future__ import annotations

import numpy as np


def beam_directions(elevation_deg: np.ndarray, azimuth_deg: np.ndarray) -> np.ndarray:
    """Unit ray directions (n_el, n_az, 3) in the sensor frame."""
    el = np.radians(np.asarray(elevation_deg, dtype=float))[:, None]
    az = np.radians(np.asarray(azimuth_deg, dtype=float))[None, :]
    return np.stack(np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az),
                                        np.sin(el)), axis=-1)


def lidar_height_m(sensors: dict) -> float:
    """The LiDAR's height above level ground, from a drive's ``sensors.json``."""
    return sensors["base_height_m"] + sensors["lidar"]["mount_xyz_base"][2]
