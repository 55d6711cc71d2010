"""PCA 2.5D images of 3D scans (paper II-A, eq. 1–3).

A scan (points in the LiDAR's frame) becomes a 224×224×3 image in four steps:

1. **Ground.** The ground plane is found by PCA of the points near the
   expected ground height (its weakest eigenvector is the ground normal),
   refitted on the points within ever narrower bands (2, 1, 0.6, 0.4, 0.2 ×
   ``band_m``) of the previous plane.
   Heights are measured above that plane; points at or below
   ``ground_clearance_m`` are removed ("negative Z values are invisible
   below ground", paper II-A).
2. **Noise.** :func:`pca_noise_mask` (the paper's ref. [13]) removes points
   whose local neighbourhood says they are not on a surface.
3. **Axes** (eq. 1–3). ``pca``: U, V are the first two principal axes of the
   remaining points, Y = P·ξ; the image does not depend on the robot's yaw.
   Eigenvector signs are ambiguous, so each axis is oriented so that the
   third moment of the points along it is positive (the longer tail points
   to +U / +V). ``heading``: the scan is levelled onto the ground plane and
   U is the robot's heading projected onto it (V to its left), so the image
   keeps the robot's orientation.
4. **Raster** onto U–V, ``extent_m`` either side of the sensor (pixel size
   2·extent/224, 0.18 m at the default 20 m), U up the image, V to the left:
   channel 0 = the highest point in the pixel (0–``height_max_m`` → 0–255),
   channel 1 = the number of points (saturating at ``density_max``),
   channel 2 = the mean range of the pixel's points from the sensor
   (0–``range_max_m`` → 0–255). Empty pixels are 0 in every channel.
   Camera-view images (``forward``) put the sensor at the bottom edge, U from
   0 to 2·extent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from streetloc.exact import exactmath

AXES = ("heading", "pca")


@dataclass(frozen=True)
class RasterSpec:
    size_px: int = 224
    extent_m: float = 20.0
    height_max_m: float = 8.0
    density_max: int = 8
    range_max_m: float = 30.0
    # Forward-looking views (the camera's wedge) put the sensor at the bottom
    # edge: U runs from 0 to 2·extent_m up the image.
    forward: bool = False


@dataclass(frozen=True)
class GroundSpec:
    sensor_height_m: float  # sensor above the ground when the robot stands level
    band_m: float = 0.25
    clearance_m: float = 0.05


@dataclass(frozen=True)
class NoiseSpec:
    """The PCA noise filter's rule (see :func:`pca_noise_mask`)."""

    enabled: bool = True
    min_radius_m: float = 0.5
    spacing_factor: float = 6.0
    min_close: int = 2
    residual_factor: float = 3.0


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigen-decomposition of the scan's covariance (eq. 1–2).

    ``points`` is (m, 3). ξ = the 3×m zero-centred matrix, C = (1/m)·ξξᵀ
    (eq. 1), Eᵀ C E = Λ (eq. 2). Returns the eigenvalues in decreasing order
    and the unit eigenvectors as the rows of a 3×3 matrix, in the same order.
    """
    _, entries = _covariance(points)
    (l1, l2, l3), e3 = _eigen3(*entries)
    e1 = _eigenvector(*entries, l1)
    e3, e1 = np.array([float(c) for c in e3]), np.array([float(c) for c in e1])
    return np.array([float(l1), float(l2), float(l3)]), np.stack([e1, np.cross(e3, e1), e3])


def _covariance(points: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """The points' mean and the six entries of C (eq. 1): C00, C11, C22, C01, C02, C12.

    Entry by entry (element-wise products, fixed-order sums) for the closed-form
    eigen-decomposition: LAPACK's eigh and BLAS products differ by CPU."""
    mean = points.mean(axis=0)
    xi = points - mean
    x, y, z = xi[:, 0], xi[:, 1], xi[:, 2]
    m = points.shape[0]
    return mean, [float(np.sum(u * v)) / m for u, v in ((x, x), (y, y), (z, z), (x, y), (x, z), (y, z))]


def _orient_by_third_moment(axes: np.ndarray, centred: np.ndarray) -> np.ndarray:
    """Flip each axis so that the points' third moment along it is ≥ 0."""
    along = exactmath.rotate(centred, axes)
    moments = np.sum(along * along * along, axis=0)
    return axes * np.where(moments < 0, -1.0, 1.0)[:, None]


def project_uv(points: np.ndarray) -> np.ndarray:
    """Y of eq. 3, transposed: (m, 2) coordinates on the first two principal axes.

    P (2×3) holds the first two eigenvectors as rows, Y = P·ξ. Signs follow
    the third-moment rule, so the result is unique for a given point set.
    """
    _, axes = principal_axes(points)
    centred = points - points.mean(axis=0)
    return exactmath.rotate(centred, _orient_by_third_moment(axes[:2], centred))


def fit_ground(points: np.ndarray, g: GroundSpec) -> tuple[np.ndarray, float]:
    """Ground plane (unit normal pointing up, offset) with ``normal·p + offset`` = height."""
    normal, offset = np.array([0.0, 0.0, 1.0]), g.sensor_height_m
    # A wide band first (the robot may tilt), then narrower ones, so that raised
    # sidewalks next to the road stop pulling the plane up.
    for band in np.array([2.0, 1.0, 0.6, 0.4, 0.2]) * g.band_m:
        near = points[np.abs(exactmath.matmul(points, normal) + offset) < band]
        if len(near) < 10:
            break
        mean, entries = _covariance(near)
        e3 = np.array([float(c) for c in _eigen3(*entries)[1]])  # principal_axes' third axis
        n = e3 if e3[2] > 0 else -e3
        normal, offset = n, -exactmath.dot(mean, n)
    return normal, offset


def _eigen3(a00, a11, a22, a01, a02, a12):
    """Closed-form eigen-decomposition of symmetric 3×3 matrices given by their six
    entries (arrays): (λ1, λ2, λ3) decreasing and the weakest eigenvector (x, y, z)."""
    q = (a00 + a11 + a22) / 3.0
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    d0, d1, d2 = a00 - q, a11 - q, a22 - q
    p = np.sqrt((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1) / 6.0)
    inv = 1.0 / np.where(p > 1e-30, p, 1.0)
    b00, b11, b22, b01, b02, b12 = d0 * inv, d1 * inv, d2 * inv, a01 * inv, a02 * inv, a12 * inv
    det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
    phi = exactmath.arccos(np.clip(det / 2.0, -1.0, 1.0)) / 3.0
    l1 = q + 2.0 * p * np.cos(phi)
    l3 = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    l2 = 3.0 * q - l1 - l3
    return (l1, l2, l3), _eigenvector(a00, a11, a22, a01, a02, a12, l3)


def _eigenvector(a00, a11, a22, a01, a02, a12, lam):
    """The unit eigenvector of eigenvalue ``lam``: orthogonal to the rows of (C − λ·I),
    the longest of the cross products of two of its rows."""
    m00, m11, m22 = a00 - lam, a11 - lam, a22 - lam
    rows = ((m00, a01, a02), (a01, m11, a12), (a02, a12, m22))
    best = best_norm = None
    for i, j in ((0, 1), (0, 2), (1, 2)):
        (ux, uy, uz), (vx, vy, vz) = rows[i], rows[j]
        cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        norm = cx * cx + cy * cy + cz * cz
        if best is None:
            best, best_norm = [cx, cy, cz], norm
        else:
            take = norm > best_norm
            best = [np.where(take, n, o) for n, o in zip((cx, cy, cz), best)]
            best_norm = np.where(take, norm, best_norm)
    length = np.sqrt(best_norm)
    ok = length > 1e-30
    inv_len = 1.0 / np.where(ok, length, 1.0)
    return (np.where(ok, best[0] * inv_len, 0.0), np.where(ok, best[1] * inv_len, 0.0),
            np.where(ok, best[2] * inv_len, 1.0))


def symmetric_eigen3(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (…, 3), decreasing, and the weakest unit eigenvector (…, 3) of
    symmetric 3×3 matrices (…, 3, 3).

    Written by hand (the trigonometric closed form, Smith 1961) because numpy's
    batched ``eigh`` costs about 0.5 µs per 3×3 matrix in LAPACK call overhead,
    which is most of a scan's budget; ``tests/test_pca25d.py`` checks it against
    ``numpy.linalg.eigh``.
    """
    values, e3 = _eigen3(cov[..., 0, 0], cov[..., 1, 1], cov[..., 2, 2], cov[..., 0, 1], cov[..., 0, 2],
                         cov[..., 1, 2])
    return np.stack(values, axis=-1), np.stack(e3, axis=-1)


def organise_scan(points: np.ndarray, elevations_deg: np.ndarray, azimuth_steps: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Put a LiDAR scan back on its beam × azimuth grid from each point's direction.

    Returns the (beams, azimuths, 3) grid and its validity mask. Sensor noise
    changes ranges, not directions, so the indices are exact.
    """
    # exactmath's arctan2, not numpy's (an ULP apart on AVX-512 and AVX2 CPUs): a scan's own
    # points lie at their cells' centres, but a view turned by half a cell (the camera-view
    # wedges turned by 2.5° at 1° azimuth steps) puts every point on a rounding edge, where
    # that ULP picks the cell.
    el = np.degrees(exactmath.arctan2(points[:, 2], np.sqrt(points[:, 0] * points[:, 0]
                                                            + points[:, 1] * points[:, 1])))
    az = np.degrees(exactmath.arctan2(points[:, 1], points[:, 0])) % 360.0
    beams = len(elevations_deg)
    step_el = (elevations_deg[-1] - elevations_deg[0]) / max(beams - 1, 1)
    b = np.clip(np.rint((el - elevations_deg[0]) / (step_el if beams > 1 else 1.0)), 0, beams - 1)
    a = np.rint(az / (360.0 / azimuth_steps)).astype(np.int64) % azimuth_steps
    grid = np.zeros((beams, azimuth_steps, 3))
    valid = np.zeros((beams, azimuth_steps), bool)
    grid[b.astype(np.int64), a] = points
    valid[b.astype(np.int64), a] = True
    return grid, valid


def pca_noise_mask(grid: np.ndarray, valid: np.ndarray, angular_step_rad: float, spec: NoiseSpec,
                   wrap_columns: bool = True) -> np.ndarray:
    """True where the PCA noise rule keeps a point of an organised scan (rows, cols, 3).

    The neighbourhood of a point is the valid cells of its 3×3 window on the
    scan's grid (columns wrap round for a 360° LiDAR) that lie closer than
    R = max(``min_radius_m``, ``spacing_factor`` · range · ``angular_step_rad``),
    the distance a surface sampled at the scan's resolution may put between
    neighbours. A point is noise if

    * fewer than ``min_close`` neighbours are that close — an isolated return
      such as a rain drop, which has no surface around it; or
    * with at least three close neighbours, its distance from their centroid
      along their covariance's weakest eigenvector e3 exceeds
      ``residual_factor`` · √λ1 — it sticks out of its neighbours' surface
      along the direction in which that surface has no extent.
    """
    if not spec.enabled:
        return valid.copy()
    rows, cols = valid.shape
    flat_grid, flat_valid = grid.reshape(-1, 3), valid.reshape(-1)
    idx = np.flatnonzero(flat_valid)
    r, c = np.divmod(idx, cols)
    dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    nr, nc = r[:, None] + dr, c[:, None] + dc
    inside = (nr >= 0) & (nr < rows)
    if wrap_columns:
        nc %= cols
    else:
        inside &= (nc >= 0) & (nc < cols)
    nidx = np.where(inside, nr * cols + nc, 0).T  # (8, m): neighbour-major, for fast reductions
    px, py, pz = (flat_grid[idx, k] for k in range(3))
    qx, qy, qz = (flat_grid[nidx, k] for k in range(3))
    radius = np.maximum(spec.min_radius_m, spec.spacing_factor * np.sqrt(px * px + py * py + pz * pz)
                        * angular_step_rad)
    dist2 = (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2
    close = inside.T & flat_valid[nidx] & (dist2 < radius * radius)
    n_close = close.sum(0)
    keep = n_close >= spec.min_close
    w = close.astype(np.float64)
    inv_n = 1.0 / np.maximum(n_close, 1)
    cx, cy, cz = (qx * w).sum(0) * inv_n, (qy * w).sum(0) * inv_n, (qz * w).sum(0) * inv_n
    dx, dy, dz = (qx - cx) * w, (qy - cy) * w, (qz - cz) * w
    (l1, _, _), (ex, ey, ez) = _eigen3((dx * dx).sum(0) * inv_n, (dy * dy).sum(0) * inv_n,
                                       (dz * dz).sum(0) * inv_n, (dx * dy).sum(0) * inv_n,
                                       (dx * dz).sum(0) * inv_n, (dy * dz).sum(0) * inv_n)
    residual = np.abs((px - cx) * ex + (py - cy) * ey + (pz - cz) * ez)
    keep &= ~((n_close >= 3) & (residual > spec.residual_factor * np.sqrt(np.maximum(l1, 0.0))))
    out = np.zeros(rows * cols, bool)
    out[idx[keep]] = True
    return out.reshape(rows, cols)


def _rotation_taking(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation that takes unit vector ``a`` onto unit vector ``b``."""
    v, c = np.cross(a, b), exactmath.dot(a, b)
    if exactmath.norm(v) < 1e-12:
        return np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + exactmath.matmul(vx, vx) / (1.0 + c)


def scan_to_uvh(grid: np.ndarray, valid: np.ndarray, angular_step_rad: float, axes: str,
                ground: GroundSpec, noise: NoiseSpec, wrap_columns: bool = True
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps 1–3 on an organised scan: (u, v), height above ground and range of the kept points."""
    if axes not in AXES:
        raise ValueError(f"axes must be one of {AXES}, got {axes!r}")
    keep = pca_noise_mask(grid, valid, angular_step_rad, noise, wrap_columns)
    points = grid[keep]
    normal, offset = fit_ground(grid[valid], ground)
    height = exactmath.matmul(points, normal) + offset
    above = height > ground.clearance_m
    pts, height = points[above], height[above]
    ranges = np.linalg.norm(pts, axis=1)
    if len(pts) < 3:
        return np.zeros((0, 2)), height, ranges
    if axes == "pca":
        uv = project_uv(pts)  # eq. 3 centres the scan on its centroid
    else:
        level = _rotation_taking(normal, np.array([0.0, 0.0, 1.0]))
        uv = exactmath.rotate(pts, level)[:, :2]
    return uv, height, ranges


def rasterise(uv: np.ndarray, height: np.ndarray, ranges: np.ndarray, r: RasterSpec) -> np.ndarray:
    """Step 4: the (size, size, 3) uint8 image; U up the image, V to the left."""
    n = r.size_px
    scale = n / (2 * r.extent_m)
    top_u = 2 * r.extent_m if r.forward else r.extent_m
    row = np.floor((top_u - uv[:, 0]) * scale).astype(np.int64)
    col = np.floor((r.extent_m - uv[:, 1]) * scale).astype(np.int64)
    inside = (row >= 0) & (row < n) & (col >= 0) & (col < n)
    flat = row[inside] * n + col[inside]
    h, rg = height[inside], ranges[inside]
    top = np.zeros(n * n)
    np.maximum.at(top, flat, np.clip(h / r.height_max_m, 0.0, 1.0) * 254.0 + 1.0)
    count = np.bincount(flat, minlength=n * n)
    range_sum = np.bincount(flat, weights=rg, minlength=n * n)
    # The channels of the pixels with points only (a few % of the image); the rest stay 0.
    hit = np.flatnonzero(count)
    hits = count[hit]
    img = np.zeros((n * n, 3), np.uint8)
    img[hit, 0] = np.rint(top[hit])
    img[hit, 1] = np.rint(np.minimum(hits, r.density_max) * (255.0 / r.density_max))
    img[hit, 2] = np.rint(np.clip(range_sum[hit] / hits / r.range_max_m, 0, 1) * 254.0 + 1.0)
    return img.reshape(n, n, 3)


@dataclass(frozen=True)
class BeamPattern:
    """The LiDAR's scan grid, to put its points back in order (default: VLP-16-like)."""

    elevations_deg: tuple[float, ...] = tuple(np.linspace(-15.0, 15.0, 16))
    azimuth_steps: int = 360

    @property
    def angular_step_rad(self) -> float:
        el = self.elevations_deg
        step_el = (el[-1] - el[0]) / max(len(el) - 1, 1)
        return math.radians(max(step_el, 360.0 / self.azimuth_steps))


def lidar_to_25d_image(points: np.ndarray, axes: str = "heading", *, ground: GroundSpec,
                       beams: BeamPattern = BeamPattern(), noise: NoiseSpec = NoiseSpec(),
                       raster: RasterSpec = RasterSpec()) -> np.ndarray:
    """A LiDAR scan (m, 3) in the sensor frame → the (224, 224, 3) uint8 2.5D image (steps 1–4)."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"expected a non-empty (m, 3) point array, got shape {points.shape}")
    grid, valid = organise_scan(points, np.asarray(beams.elevations_deg), beams.azimuth_steps)
    uv, height, ranges = scan_to_uvh(grid, valid, beams.angular_step_rad, axes, ground, noise)
    return rasterise(uv, height, ranges, raster)
