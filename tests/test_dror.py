"""Dynamic Radius Outlier Removal (Charron et al., CRV 2018) on synthetic LiDAR-like scenes."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from streetloc.imaging.dror import dror_keep_mask, dror_search_radius

AZIMUTH_DEG = 1.0  # the project's LiDAR: 360 azimuth steps
ELEVATIONS_DEG = np.linspace(-15.0, 15.0, 16)


def ring_wall(distance_m: float, half_width_deg: float = 30.0) -> np.ndarray:
    """Points where a 16-beam, 1°-azimuth LiDAR's rays hit the plane x = distance_m."""
    azimuths = np.radians(np.arange(-half_width_deg, half_width_deg + 0.5, AZIMUTH_DEG))
    elevations = np.radians(ELEVATIONS_DEG)
    az, el = np.meshgrid(azimuths, elevations)
    direction = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    scale = distance_m / direction[..., 0]
    return (direction * scale[..., None]).reshape(-1, 3)


def isolated_points(rng: np.random.Generator) -> np.ndarray:
    """Sparse 'snowflakes' 1.5–6 m from the sensor, at least 1 m from one another."""
    grid = np.stack(np.meshgrid(np.arange(1.5, 6.1, 1.5), np.arange(-3.0, 3.1, 1.5),
                                np.arange(-1.0, 1.1, 1.0)), axis=-1).reshape(-1, 3)
    return grid + rng.uniform(-0.2, 0.2, grid.shape)


def test_isolated_points_are_removed_and_the_wall_kept():
    rng = np.random.default_rng(3)
    wall = ring_wall(8.0)
    flakes = isolated_points(rng)
    cloud = np.concatenate([wall, flakes])
    keep = dror_keep_mask(cloud, azimuth_angle_deg=AZIMUTH_DEG)
    assert keep[: len(wall)].all()
    assert not keep[len(wall):].any()


def test_radius_grows_with_horizontal_range_from_the_floor():
    points = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 0.0], [10.0, 0.0, 5.0], [0.0, 20.0, -1.0]])
    radius = dror_search_radius(points, azimuth_angle_deg=AZIMUTH_DEG)
    step = np.radians(AZIMUTH_DEG)
    np.testing.assert_allclose(radius, [0.04, 0.04, 3.0 * 10.0 * step, 3.0 * 20.0 * step])


def test_far_sparse_wall_is_kept_where_a_fixed_radius_filter_drops_it():
    near, far = ring_wall(8.0), ring_wall(25.0)
    cloud = np.concatenate([near, far])
    keep = dror_keep_mask(cloud, azimuth_angle_deg=AZIMUTH_DEG)
    assert keep.all()
    # A fixed radius that suits the near wall (its DROR radius) finds no neighbour on the far wall,
    # whose points are 25 m × 1° = 0.44 m apart.
    fixed_radius = 3.0 * 8.0 * np.radians(AZIMUTH_DEG)
    counts = cKDTree(cloud).query_ball_point(cloud, r=fixed_radius, return_length=True) - 1
    assert (counts[len(near):] < 3).all()
    assert (counts[: len(near)] >= 3).all()


def test_mask_is_deterministic_and_follows_the_points():
    rng = np.random.default_rng(5)
    cloud = np.concatenate([ring_wall(12.0), isolated_points(rng), rng.uniform(-20, 20, (200, 3))])
    keep = dror_keep_mask(cloud, azimuth_angle_deg=AZIMUTH_DEG)
    np.testing.assert_array_equal(keep, dror_keep_mask(cloud.copy(), azimuth_angle_deg=AZIMUTH_DEG))
    order = rng.permutation(len(cloud))
    np.testing.assert_array_equal(dror_keep_mask(cloud[order], azimuth_angle_deg=AZIMUTH_DEG), keep[order])
    assert dror_keep_mask(np.zeros((0, 3))).shape == (0,)


def test_paper_defaults_use_the_finer_resolution():
    # With Charron's 0.16° the radius at 25 m is 0.21 m, smaller than our 1° ring spacing: the far
    # wall would be removed, which is why the project's resolution must be passed in.
    far = ring_wall(25.0)
    assert not dror_keep_mask(far).any()
    assert dror_keep_mask(far, azimuth_angle_deg=AZIMUTH_DEG).all()
