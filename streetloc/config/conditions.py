"""The named weather and light conditions: the figures of each (their effects live in
:mod:`streetloc.sensor_models.camera_condition` and :mod:`streetloc.sensor_models.lidar_condition`).

A condition is a fixed set of physical figures, applied the same way to every
frame of a drive:

Camera (``apply_camera_condition``)
    * Light: TinyRenderer's directional light is the sun (or the moon): its
      direction (azimuth, elevation), colour and the ambient / diffuse
      coefficients are passed on every ``getCameraImage`` call.
    * Exposure: the rendered linear image is multiplied by ``exposure``
      (auto-exposure brightening a dark scene), which also amplifies the
      sensor noise (``noise_sigma``, additive Gaussian, in [0, 1] units).
    * Haze, fog and rain: Koschmieder's atmospheric scattering model,
      ``I_obs = I·exp(-β·d) + A·(1 - exp(-β·d))`` with extinction β (1/m, from the
      condition's haze, its fog's MOR and its rain rate: ``camera_extinction``), metric
      depth ``d`` and air-light ``A`` (the sky's horizon colour).
    * Sky: pixels that hit nothing get a vertical gradient from the horizon
      to the zenith colour (TinyRenderer leaves them white).
    * Depth: a Kinect-like structured-light sensor; its noise grows with the
      square of the depth (``depth_noise_k · z²``), readings beyond the range
      where the returned IR is too weak (``depth_visibility_m``) are lost.

LiDAR (``apply_lidar_condition``), on each ray's true range, hit and received power
(:mod:`streetloc.sensor_models.intensity`):
    * Fog: Hahner et al. (ICCV 2021), by the meteorological optical range ``mor_m``
      (:func:`streetloc.sensor_models.weather.apply_lidar_fog`): the hard target's power attenuated
      two-way, the fog volume's backscatter, a return replaced by the fog's where that is
      stronger, the detection threshold.
    * Rain: by the rain rate ``rain_mmh`` (:func:`streetloc.sensor_models.weather.apply_lidar_rain`).
    * The detection threshold (``lidar.min_reflectivity``): weaker returns are lost.
    * Range noise: Gaussian, ``range_sigma_m``; dropout: each return is lost with
      probability ``dropout``.
    * Intensity: the surviving return's power on the 8-bit scale.

The camera's fog and rain haze use the same figures: extinction ``ln 20 / mor_m`` plus the
rain's (:mod:`streetloc.sensor_models.weather`), on top of the condition's own haze ``fog_beta``. A drive
may set its own ``fog_mor_m`` / ``rain_mmh`` (the robustness variants ``fog_mor<m>``,
``rain_<r>mmh``); the light and the other figures are the condition's.

The light, colour and noise figures are order-of-magnitude figures (e.g. Rasshofer et al.,
2011; Heinzler et al., 2019); they are documented defaults, not measured ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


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
    mor_m: float  # fog's meteorological optical range, m (inf: no fog)
    rain_mmh: float  # rain rate, mm/h (0: none)


CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition("clear", 135.0, 55.0, (1.0, 0.98, 0.92), 0.55, 0.6, 0.1, 1.0, 0.004,
                  0.0, (0.75, 0.85, 0.97), (0.35, 0.55, 0.90), 1.5e-3, 1e9,
                  0.01, 0.002, math.inf, 0.0),
        Condition("rain", 135.0, 60.0, (0.85, 0.87, 0.92), 0.45, 0.35, 0.05, 1.2, 0.012,
                  0.005, (0.62, 0.64, 0.67), (0.45, 0.47, 0.52), 2.5e-3, 15.0,
                  0.02, 0.002, math.inf, 10.0),
        Condition("fog", 135.0, 50.0, (0.9, 0.9, 0.9), 0.6, 0.25, 0.0, 1.1, 0.008,
                  0.0, (0.80, 0.81, 0.82), (0.72, 0.73, 0.75), 2.0e-3, 12.0,
                  0.015, 0.002, 100.0, 0.0),
        Condition("dusk", 250.0, 8.0, (1.0, 0.55, 0.28), 0.25, 0.7, 0.05, 1.3, 0.010,
                  0.004, (0.80, 0.48, 0.30), (0.25, 0.24, 0.42), 1.5e-3, 1e9,
                  0.01, 0.002, math.inf, 0.0),
        Condition("night", 40.0, 35.0, (0.55, 0.62, 0.85), 0.06, 0.12, 0.0, 4.0, 0.025,
                  0.0, (0.07, 0.08, 0.14), (0.01, 0.01, 0.04), 1.5e-3, 1e9,
                  0.01, 0.002, math.inf, 0.0),
    )
}
CONDITION_NAMES: tuple[str, ...] = tuple(CONDITIONS)


def drive_condition(name: str, fog_mor_m: float | None = None, rain_mmh: float | None = None) -> Condition:
    """The named condition, with a drive's own fog MOR or rain rate where it sets one. The
    depth sensor's reach in fog scales with the MOR (its infrared pattern fades as the
    visible light does)."""
    cond = CONDITIONS[name]
    if fog_mor_m is not None:
        reach = cond.depth_visibility_m
        if math.isfinite(cond.mor_m) and reach < 1e8:
            reach *= fog_mor_m / cond.mor_m
        cond = replace(cond, mor_m=fog_mor_m, depth_visibility_m=reach)
    return cond if rain_mmh is None else replace(cond, rain_mmh=rain_mmh)
