"""Weather and light conditions and what each does to the two sensors.

A condition is a fixed set of physical figures, applied the same way to every
frame of a drive:

Camera (``apply_camera_condition``)
    * Light: TinyRenderer's directional light is the sun (or the moon): its
      direction (azimuth, elevation), colour and the ambient / diffuse
      coefficients are passed on every ``getCameraImage`` call.
    * Exposure: the rendered linear image is multiplied by ``exposure``
      (auto-exposure brightening a dark scene), which also amplifies the
      sensor noise (``noise_sigma``, additive Gaussian, in [0, 1] units).
    * Fog and rain haze: Koschmieder's atmospheric scattering model,
      ``I_obs = I·exp(-β·d) + A·(1 - exp(-β·d))`` with extinction ``fog_beta``
      (1/m), metric depth ``d`` and air-light ``A`` (the sky's horizon colour).
      Meteorological visibility is about 3/β.
    * Sky: pixels that hit nothing get a vertical gradient from the horizon
      to the zenith colour (TinyRenderer leaves them white).
    * Depth: a Kinect-like structured-light sensor; its noise grows with the
      square of the depth (``depth_noise_k · z²``), readings beyond the range
      where the returned IR is too weak (``depth_visibility_m``) are lost.

LiDAR (``apply_lidar_condition``)
    * Range noise: Gaussian, ``range_sigma_m``.
    * Dropout: each return is lost with probability ``dropout``.
    * Fog attenuation: a return at range r survives with the two-way
      transmission ``exp(-2·β_lidar·r)``; at 905 nm the extinction is taken as
      ``lidar_beta`` (less than the camera's visible-light ``fog_beta``).
    * Rain: each beam is hit by a drop with probability ``rain_hit``; it then
      returns a spurious point at a short range (uniform in
      [min_range, ``rain_max_range_m``]) instead of the true one.

The numbers are order-of-magnitude figures from the automotive LiDAR
literature (e.g. Rasshofer et al., 2011; Heinzler et al., 2019); they are
documented defaults, not measured ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from streetloc import exactmath


@dataclass(frozen=True)
class Condition:
    name: str
    sun_azimuth_deg: float
    sun_elevation_deg: float
    light_color: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float
    exposure: float
    noise_sigma: float
    fog_beta: float
    sky_horizon: tuple[float, float, float]
    sky_zenith: tuple[float, float, float]
    depth_noise_k: float
    depth_visibility_m: float
    range_sigma_m: float
    dropout: float
    lidar_beta: float
    rain_hit: float
    rain_max_range_m: float


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("clear", 135.0, 55.0, (1.0, 0.98, 0.92), 0.55, 0.6, 0.1, 1.0, 0.004,
                  0.0, (0.75, 0.85, 0.97), (0.35, 0.55, 0.90), 1.5e-3, 1e9,
                  0.01, 0.002, 0.0, 0.0, 0.0),
        Condition("rain", 135.0, 60.0, (0.85, 0.87, 0.92), 0.45, 0.35, 0.05, 1.2, 0.012,
                  0.015, (0.62, 0.64, 0.67), (0.45, 0.47, 0.52), 2.5e-3, 15.0,
                  0.02, 0.02, 0.002, 0.01, 3.0),
        Condition("fog", 135.0, 50.0, (0.9, 0.9, 0.9), 0.6, 0.25, 0.0, 1.1, 0.008,
                  0.09, (0.80, 0.81, 0.82), (0.72, 0.73, 0.75), 2.0e-3, 12.0,
                  0.015, 0.01, 0.03, 0.0, 0.0),
        Condition("dusk", 250.0, 8.0, (1.0, 0.55, 0.28), 0.25, 0.7, 0.05, 1.3, 0.010,
                  0.004, (0.80, 0.48, 0.30), (0.25, 0.24, 0.42), 1.5e-3, 1e9,
                  0.01, 0.002, 0.0, 0.0, 0.0),
        Condition("night", 40.0, 35.0, (0.55, 0.62, 0.85), 0.06, 0.12, 0.0, 4.0, 0.025,
                  0.0, (0.07, 0.08, 0.14), (0.01, 0.01, 0.04), 1.5e-3, 1e9,
                  0.01, 0.002, 0.0, 0.0, 0.0),
    )
}
CONDITION_NAMES: tuple[str, ...] = tuple(CONDITIONS)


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
    if cond.fog_beta > 0.0:
        trans = exactmath.exp(np.float32(-cond.fog_beta) * np.where(hit, depth_m, np.inf).astype(np.float32))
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


def apply_lidar_condition(ranges: np.ndarray, valid: np.ndarray, min_range: float,
                          cond: Condition, rng: np.random.Generator
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Perturb true LiDAR ranges (any shape) under ``cond``; returns (ranges, valid)."""
    r = ranges + rng.normal(0.0, cond.range_sigma_m, ranges.shape)
    keep = valid & (rng.random(ranges.shape) >= cond.dropout)
    if cond.lidar_beta > 0.0:
        keep &= rng.random(ranges.shape) < exactmath.exp(-2.0 * cond.lidar_beta * r)
    if cond.rain_hit > 0.0:
        drop_hit = rng.random(ranges.shape) < cond.rain_hit
        spurious = rng.uniform(min_range, cond.rain_max_range_m, ranges.shape)
        r = np.where(drop_hit, spurious, r)
        keep |= drop_hit
    return np.maximum(r, min_range), keep
