"""LiDAR return intensity: the surface's reflectivity, the incidence angle and the range.

Received power of a Lambertian hard target (the LiDAR equation as Hahner et al., ICCV 2021,
eq. 2 write it for R beyond the crossover, with the differential reflectivity
β₀ = ρ·cos θ / π), in units of the system constant times the pulse's peak power C_A·P₀:

    P = (ρ · cos θ / π) / R²

A return is detected when P reaches the receiver's threshold, given here the way data
sheets give range: the power of a target of reflectivity ``min_reflectivity`` at normal
incidence at ``max_range_m`` (``lidar.min_reflectivity``; VLP-16: a 10 % target at its rated
range). Intensity is that power on an 8-bit scale, as the raw intensity of a real sensor:
``round(255 · P / P_sat)``, capped at 255, with P_sat the power of a white (ρ = 1) target at
normal incidence at ``intensity_saturation_m``; so it falls with 1/R² and with cos θ.

Reflectivity at 905 nm per city category (diffuse, documented figures from the LiDAR
literature's material tables — e.g. Wojtanowski et al., Opto-Electron. Rev. 2014, and the
near-infrared plateau of vegetation — rounded; they are defaults, not measurements):
asphalt road 0.10, concrete sidewalk and curbs 0.30, plastered or brick wall 0.35, window
glass 0.08 (most light passes or reflects away from the sensor), tree bark 0.25, foliage
0.50, car paint 0.25, white road marking 0.55, metal lamp posts 0.30, wooden benches 0.40,
plastic bins 0.30, traffic cones and barriers 0.45, the robot's painted body 0.25. A
building's facade mixes wall and glass by its window style's glazed share (its texture's
window grid).
"""

from __future__ import annotations

import math

import numpy as np

WALL_REFLECTIVITY = 0.35
GLASS_REFLECTIVITY = 0.08
REFLECTIVITY: dict[str, float] = {
    "ground": 0.10,
    "sidewalk": 0.30,
    "building": WALL_REFLECTIVITY,
    "tree_trunk": 0.25,
    "tree_crown": 0.50,
    "car": 0.25,
    "marking": 0.55,
    "lamp": 0.30,
    "bench": 0.40,
    "bin": 0.30,
    "obstacle": 0.45,
    "robot": 0.25,
}


def facade_reflectivity(glazed_share: float) -> float:
    """A facade's mean reflectivity: wall and glass mixed by area."""
    return (1.0 - glazed_share) * WALL_REFLECTIVITY + glazed_share * GLASS_REFLECTIVITY


def received_power(reflectivity: np.ndarray, cos_incidence: np.ndarray, range_m: np.ndarray) -> np.ndarray:
    """P = (ρ·cos θ/π)/R² in units of C_A·P₀ (module docstring); element-wise only."""
    rho = np.asarray(reflectivity, np.float64) * np.clip(cos_incidence, 0.0, 1.0)
    r = np.asarray(range_m, np.float64)
    return rho / math.pi / (r * r)


def detection_threshold(min_reflectivity: float, max_range_m: float) -> float:
    """The weakest power detected: a ``min_reflectivity`` target, normal incidence, at
    ``max_range_m``."""
    return min_reflectivity / math.pi / (max_range_m * max_range_m)


def intensity_8bit(power: np.ndarray, saturation_m: float) -> np.ndarray:
    """Power on the sensor's 8-bit intensity scale (uint8): 255 for a white target at normal
    incidence at ``saturation_m`` or nearer."""
    scale = 255.0 * math.pi * saturation_m * saturation_m
    return np.minimum(np.rint(np.asarray(power, np.float64) * scale), 255.0).astype(np.uint8)


def apparent_reflectivity(intensity: np.ndarray, range_m: np.ndarray, saturation_m: float) -> np.ndarray:
    """The reflectivity at normal incidence that an 8-bit ``intensity`` at ``range_m`` stands
    for: the inverse of :func:`intensity_8bit` with the 1/R² fall-off compensated, as a
    sensor's calibrated reflectivity channel reports it. A saturated (255) return gives only a
    lower bound."""
    r = np.asarray(range_m, np.float64) / saturation_m
    return np.asarray(intensity, np.float64) / 255.0 * (r * r)
