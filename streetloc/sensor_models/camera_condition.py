"""What the camera records under a condition: light, exposure and noise, haze, fog and
rain (Koschmieder), the sky, the structured-light depth sensor's noise and reach.

The figures come from :mod:`streetloc.config.conditions`; the fog and rain extinction from
:mod:`streetloc.sensor_models.weather`."""

from __future__ import annotations

import math

import numpy as np

from streetloc.config.conditions import Condition
from streetloc.exact import exactmath
from streetloc.sensor_models import weather


def camera_extinction(cond: Condition) -> float:
    """The camera's extinction (1/m, visible light): haze + fog (Koschmieder, ln 20 / MOR) +
    rain."""
    beta = cond.fog_beta
    if math.isfinite(cond.mor_m):
        beta += weather.extinction_from_mor(cond.mor_m)
    if cond.rain_mmh > 0.0:
        # Drops are far larger than any optical wavelength (extinction efficiency 2 in the
        # visible as at 905 nm), so the LiDAR's published rain extinction holds for the camera.
        beta += weather.rain_extinction(cond.rain_mmh)
    return beta


def light_direction(cond: Condition) -> list[float]:
    """Unit vector pointing towards the light source, as TinyRenderer expects."""
    az, el = np.radians(cond.sun_azimuth_deg), np.radians(cond.sun_elevation_deg)
    return [float(np.cos(el) * np.cos(az)), float(np.cos(el) * np.sin(az)), float(np.sin(el))]


def sky_colours(cond: Condition, sin_elevation: np.ndarray) -> np.ndarray:
    """Sky colour (…, 3) from the sine of each viewing ray's elevation: the horizon
    colour at 0°, blending to the zenith colour at 60° and above."""
    t = np.clip(sin_elevation / np.float32(np.sin(np.radians(60.0))), 0.0, 1.0)[..., None]
    horizon = np.asarray(cond.sky_horizon, np.float32)
    return horizon + t * (np.asarray(cond.sky_zenith, np.float32) - horizon)


def apply_camera_condition(rgb_linear: np.ndarray, depth_m: np.ndarray, hit: np.ndarray,
                           sin_elevation: np.ndarray, cond: Condition, rng: np.random.Generator
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Turn a rendered frame into what the camera records under ``cond``.

    ``rgb_linear`` is (h, w, 3) in [0, 1], ``depth_m`` the metric depth, ``hit``
    the mask of pixels that see a surface, ``sin_elevation`` the sine of each
    pixel ray's elevation (for the sky). Returns the 8-bit RGB image and the
    sensor's depth in metres (0 = no reading).
    """
    img = np.array(rgb_linear, dtype=np.float32)
    sky = ~hit
    img[sky] = sky_colours(cond, sin_elevation[sky])
    beta = camera_extinction(cond)
    if beta > 0.0:
        trans = exactmath.exp(np.float32(-beta) * np.where(hit, depth_m, np.inf).astype(np.float32))
        img -= np.asarray(cond.sky_horizon, np.float32)
        img *= trans[..., None]
        img += np.asarray(cond.sky_horizon, np.float32)  # I·t + A·(1 − t)
    noise = rng.standard_normal(img.shape, dtype=np.float32)
    noise *= np.float32(255.0 * cond.noise_sigma * np.sqrt(cond.exposure))
    img *= np.float32(255.0 * cond.exposure)
    img += noise
    np.rint(img, out=img)
    np.clip(img, 0.0, 255.0, out=img)
    rgb = img.astype(np.uint8)

    depth = np.where(hit, depth_m, 0.0).astype(np.float32)
    depth += rng.standard_normal(depth.shape, dtype=np.float32) * np.float32(cond.depth_noise_k) * depth**2
    if cond.depth_visibility_m < 1e8:
        # Returned IR power falls off with range; beyond visibility it is lost.
        power = exactmath.exp(-(depth / cond.depth_visibility_m) ** 2)
        keep = rng.random(depth.shape, dtype=np.float32) < power
        depth[~keep] = 0.0
    depth[sky] = 0.0
    np.maximum(depth, 0.0, out=depth)
    return rgb, depth
