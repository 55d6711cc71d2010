"""Dynamic Radius Outlier Removal (DROR) for LiDAR scans corrupted by snow, rain or fog returns.

N. Charron, S. Phillips, S. L. Waslander, "De-noising of Lidar Point Clouds Corrupted by Snowfall",
CRV 2018 (below "Charron"). A fixed-radius outlier filter removes distant surface points, because
a LiDAR's points thin out with range; DROR scales the search radius with each point's horizontal
range (Charron, section III):

    SR_p = max(SR_min, β_d · (r_p · α))

where r_p is the point's horizontal (x–y) range, α the sensor's horizontal angular resolution in
radians (r_p·α is the spacing of neighbouring points on a ring), β_d a multiplier and SR_min a floor
for points near the sensor. A point is kept when at least k_min other points lie within SR_p.

Defaults are Charron's: β_d = 3, k_min = 3, SR_min = 0.04 m and α = 0.16°, the value of the authors'
release (lidar_snow_removal) for their Velodyne. For the simulated 360-step LiDAR of this project
pass ``azimuth_angle_deg=1.0`` (360° / 360 steps).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

PAPER_RADIUS_MULTIPLIER = 3.0
PAPER_AZIMUTH_ANGLE_DEG = 0.16
PAPER_MIN_NEIGHBOURS = 3
PAPER_MIN_SEARCH_RADIUS_M = 0.04


def dror_search_radius(points: np.ndarray, radius_multiplier: float = PAPER_RADIUS_MULTIPLIER,
                       azimuth_angle_deg: float = PAPER_AZIMUTH_ANGLE_DEG,
                       min_search_radius_m: float = PAPER_MIN_SEARCH_RADIUS_M) -> np.ndarray:
    """Per-point search radius ``max(SR_min, β_d · r_xy · α)`` (Charron, section III), in metres."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    horizontal_range = np.sqrt(points[:, 0] * points[:, 0] + points[:, 1] * points[:, 1])
    azimuth_rad = math.radians(azimuth_angle_deg)
    return np.maximum(min_search_radius_m, radius_multiplier * (horizontal_range * azimuth_rad))


def dror_keep_mask(points: np.ndarray, radius_multiplier: float = PAPER_RADIUS_MULTIPLIER,
                   azimuth_angle_deg: float = PAPER_AZIMUTH_ANGLE_DEG,
                   min_neighbours: int = PAPER_MIN_NEIGHBOURS,
                   min_search_radius_m: float = PAPER_MIN_SEARCH_RADIUS_M) -> np.ndarray:
    """True for the points DROR keeps: those with at least ``min_neighbours`` other points within
    their dynamic search radius (Charron, Algorithm 1).

    ``points``: (n, 3) in the sensor frame (the radius grows with the range from the sensor's
    vertical axis). Neighbour counts come from an exact k-d tree ball search, whose count does not
    depend on the tree's traversal order, so the mask is deterministic.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if points.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    radius = dror_search_radius(points, radius_multiplier, azimuth_angle_deg, min_search_radius_m)
    tree = cKDTree(points)
    # The ball around a point contains the point itself; Charron counts the others.
    within = np.asarray(tree.query_ball_point(points, r=radius, return_length=True), dtype=np.int64)
    return within - 1 >= min_neighbours
