"""What the LiDAR records under a condition: fog and rain (:mod:`streetloc.sensor_models.weather`),
the detection threshold, range noise, dropout and the 8-bit intensity of each return."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from streetloc.config.conditions import Condition
from streetloc.sensor_models import weather
from streetloc.sensor_models.intensity import intensity_8bit


@dataclass(frozen=True)
class LidarReturns:
    ranges: np.ndarray  # any shape, metres
    valid: np.ndarray  # bool: a return recorded on the ray
    intensity: np.ndarray  # uint8, the 8-bit intensity of each return (0 where none)


def apply_lidar_condition(ranges: np.ndarray, hit: np.ndarray, power: np.ndarray, min_range: float,
                          max_range: float, threshold: float, saturation_m: float, cond: Condition,
                          rng: np.random.Generator) -> LidarReturns:
    """What the LiDAR records of true ``ranges`` (any shape; ``hit`` where a surface lies
    within ``max_range``, ``power`` its clear-air received power, :mod:`streetloc.sensor_models.intensity`)
    under ``cond``: fog, rain, the detection ``threshold``, range noise, dropout."""
    r = np.where(hit, ranges, np.inf)
    p = np.where(hit, power, 0.0)
    valid = hit & (p >= threshold)
    if math.isfinite(cond.mor_m):
        fog = weather.apply_lidar_fog(r, hit, p, cond.mor_m, threshold, rng, max_range_m=max_range)
        r, valid, p = fog.ranges, fog.valid, fog.power
    if cond.rain_mmh > 0.0:
        rain = weather.apply_lidar_rain(r, valid, p, cond.rain_mmh, threshold, rng, min_range,
                                        max_range_m=max_range)
        r, valid, p = rain.ranges, rain.valid, rain.power
    r = np.where(valid, r, 0.0) + rng.normal(0.0, cond.range_sigma_m, ranges.shape)
    valid &= rng.random(ranges.shape) >= cond.dropout
    return LidarReturns(np.maximum(r, min_range), valid,
                        np.where(valid, intensity_8bit(p, saturation_m), 0).astype(np.uint8))
