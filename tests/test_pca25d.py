import math

import numpy as np
import pytest

from streetloc.imaging.pca25d import (
    BeamPattern,
    GroundSpec,
    NoiseSpec,
    RasterSpec,
    lidar_to_25d_image,
    organise_scan,
    pca_noise_mask,
    principal_axes,
    project_uv,
    symmetric_eigen3,
)
from streetloc.sensor_models.beams import beam_directions

BEAMS = BeamPattern()
GROUND = GroundSpec(sensor_height_m=0.55)


def synthetic_scan(yaw: float = 0.0, tilt_deg: float = 0.0, rain: int = 0, seed: int = 0,
                   with_rain_mask: bool = False):
    """A VLP-16 scan (sensor frame) of a ground plane 0.55 m below, two walls and a box, ray-traced
    analytically; the sensor is yawed by ``yaw`` and tilted about its x axis by ``tilt_deg``."""
    rng = np.random.default_rng(seed)
    azimuths = np.arange(BEAMS.azimuth_steps) * 1.0
    dirs = beam_directions(np.array(BEAMS.elevations_deg), azimuths).reshape(-1, 3)
    c, s = math.cos(yaw), math.sin(yaw)
    t = math.radians(tilt_deg)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.array(
        [[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    world = dirs @ rot.T  # sensor → world
    best = np.full(len(dirs), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for normal, offset in (((0, 0, 1), 0.55), ((0, 1, 0), -6.0), ((0, -1, 0), -9.0), ((-1, 0, 0), 25.0)):
            n = np.array(normal, float)
            tt = -offset / (world @ n)
            best = np.where((tt > 0.1) & (tt < best), tt, best)
        box_lo, box_hi = np.array([4.0, -3.0, -0.55]), np.array([6.0, -1.5, 1.0])
        t1, t2 = (box_lo - 0) / world, (box_hi - 0) / world
        tmin, tmax = np.minimum(t1, t2).max(1), np.maximum(t1, t2).min(1)
        box = (tmax >= tmin) & (tmin > 0.1)
        best = np.where(box & (tmin < best), tmin, best)
    hit = best < 30.0
    ranges = best[hit] + rng.normal(0, 0.01, hit.sum())
    pts = dirs[hit] * ranges[:, None]
    is_rain = np.zeros(len(pts), bool)
    if rain:
        idx = rng.choice(len(pts), rain, replace=False)
        pts[idx] = dirs[hit][idx] * rng.uniform(0.3, 1.5, rain)[:, None]  # clear of any surface
        is_rain[idx] = True
    return (pts, is_rain) if with_rain_mask else pts


def test_principal_axes_of_a_noisy_plane():
    rng = np.random.default_rng(0)
    normal = np.array([0.2, -0.3, 0.93])
    normal /= np.linalg.norm(normal)
    a = np.cross(normal, [1, 0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    pts = (rng.uniform(-5, 5, (2000, 1)) * a + rng.uniform(-2, 2, (2000, 1)) * b
           + rng.normal(0, 0.01, (2000, 1)) * normal + [3.0, 1.0, -2.0])
    values, axes = principal_axes(pts)
    assert values[0] >= values[1] >= values[2]
    assert abs(abs(axes[2] @ normal) - 1) < 1e-4
    np.testing.assert_allclose(np.sort(values), np.linalg.eigvalsh(np.cov(pts.T, bias=True)), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0)
    uv = project_uv(pts)
    assert uv.shape == (2000, 2)
    np.testing.assert_allclose(uv.var(axis=0), values[:2], rtol=1e-9)


def test_closed_form_eigen_matches_numpy():
    m = np.random.default_rng(1).normal(size=(500, 3, 3))
    cov = m @ m.transpose(0, 2, 1)
    values, e3 = symmetric_eigen3(cov)
    ref_values, ref_vectors = np.linalg.eigh(cov)
    np.testing.assert_allclose(values, ref_values[:, ::-1], atol=1e-10)
    np.testing.assert_allclose(np.abs(np.einsum("mi,mi->m", e3, ref_vectors[:, :, 0])), 1.0, atol=1e-9)


def _same(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of occupied pixels (either image) that are occupied in both."""
    occ_a, occ_b = a.any(2), b.any(2)
    return (occ_a & occ_b).sum() / max((occ_a | occ_b).sum(), 1)


def test_pca_axes_make_the_image_invariant_to_yaw():
    """Rasterisation tolerance: ≥ 90 % of occupied pixels coincide (a point on a pixel border
    may land on either side after the rotation's round-off)."""
    level = lidar_to_25d_image(synthetic_scan(), "pca", ground=GROUND)
    for yaw in (0.7, 2.0, -2.5):
        pts = synthetic_scan()
        c, s = math.cos(yaw), math.sin(yaw)
        rotated = pts @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
        img = lidar_to_25d_image(rotated, "pca", ground=GROUND, noise=NoiseSpec(enabled=False))
        ref = lidar_to_25d_image(pts, "pca", ground=GROUND, noise=NoiseSpec(enabled=False))
        assert _same(img, ref) >= 0.9
    assert level.any()


def test_heading_axes_undo_a_small_tilt():
    """The same points seen by a sensor tilted about x or y: levelling on the PCA ground
    normal brings them back (tolerance as for yaw)."""
    pts = synthetic_scan()
    level = lidar_to_25d_image(pts, "heading", ground=GROUND, noise=NoiseSpec(enabled=False))
    for axis, tilt in ((0, 2.0), (1, -3.0), (0, -4.0)):
        t = math.radians(tilt)
        c, s = math.cos(t), math.sin(t)
        rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) if axis == 0 else np.array(
            [[c, 0, s], [0, 1, 0], [-s, 0, c]])
        tilted = lidar_to_25d_image(pts @ rot, "heading", ground=GROUND, noise=NoiseSpec(enabled=False))
        assert _same(tilted, level) >= 0.9
        both = level.any(2) & tilted.any(2)  # heights are measured from the fitted ground
        assert np.median(np.abs(level[both, 0].astype(int) - tilted[both, 0].astype(int))) <= 2


def test_heading_axes_keep_the_robot_orientation():
    a = lidar_to_25d_image(synthetic_scan(), "heading", ground=GROUND)
    b = lidar_to_25d_image(synthetic_scan(yaw=math.pi / 2), "heading", ground=GROUND)
    assert _same(a, b) < 0.5


def test_noise_filter_removes_rain_and_keeps_surfaces():
    rainy, is_rain = synthetic_scan(seed=3, rain=60, with_rain_mask=True)
    grid, valid = organise_scan(rainy, np.array(BEAMS.elevations_deg), BEAMS.azimuth_steps)
    keep = pca_noise_mask(grid, valid, BEAMS.angular_step_rad, NoiseSpec())
    _, rain_cells = organise_scan(rainy[is_rain], np.array(BEAMS.elevations_deg), BEAMS.azimuth_steps)
    assert (rain_cells & ~keep).sum() >= 0.9 * is_rain.sum()  # rain removed
    assert (valid & ~rain_cells & ~keep).sum() <= 0.02 * (~is_rain).sum()  # surfaces kept


def test_ground_is_removed_and_heights_are_above_it():
    img = lidar_to_25d_image(synthetic_scan(), "heading", ground=GROUND, noise=NoiseSpec(enabled=False),
                             raster=RasterSpec())
    # The ground ring 2 m around the sensor (beam at −15°) leaves no pixel.
    n = 224
    yy, xx = np.mgrid[0:n, 0:n]
    r = np.hypot(yy - n / 2, xx - n / 2) * (40.0 / n)
    assert not img[(r > 1.5) & (r < 3.0)].any()
    assert img[..., 0].max() > 0


@pytest.mark.parametrize("bad", [np.zeros((0, 3)), np.zeros((5, 2))])
def test_bad_point_arrays_are_rejected(bad):
    with pytest.raises(ValueError):
        lidar_to_25d_image(bad, ground=GROUND)
