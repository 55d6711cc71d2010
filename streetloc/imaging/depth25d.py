"""Depth images to 2.5D images, and LiDAR scans cut to the camera's view (beyond the paper).

A depth image is back-projected with the camera's intrinsics into a point
cloud, moved from the camera into the LiDAR's frame (both are fixed to the
robot body with the same orientation, so this is a translation) and rendered
by the same PCA 2.5D steps as a LiDAR scan (:mod:`streetloc.imaging.pca25d`), on the
depth image's own pixel grid as its organised neighbourhood. A camera-only
query can then be matched against a LiDAR 2.5D map. The camera sees a 57°
wedge within its depth range where the LiDAR sees 360°, so
:func:`lidar_in_camera_view` cuts each scan to that wedge and range, for a
like-with-like database.

Cut to the same wedge, the two still differ in texture: the depth image
samples the wedge densely (a point every quarter of a degree, rows and
columns alike) where the LiDAR has 16 rings 2° apart with a return every
degree along each, so the density and range channels of their 2.5D images do
not look alike.
:func:`depth_to_beam_points` therefore resamples the depth image at the
LiDAR's own beam pattern: one return per beam × azimuth cell, from the depth
point nearest that ray in angle, at its range along the LiDAR's exact ray,
up to the LiDAR's maximum range; :func:`beam_sampled_depth_to_25d_image`
renders those points through exactly the LiDAR's path
(:func:`~streetloc.imaging.pca25d.lidar_to_25d_image`), so that a camera query and
the cut LiDAR map compare like with like.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from streetloc.imaging.pca25d import (
    BeamPattern,
    GroundSpec,
    NoiseSpec,
    RasterSpec,
    lidar_to_25d_image,
    rasterise,
    scan_to_uvh,
)
from streetloc.sensor_models.beams import beam_directions


@dataclass(frozen=True)
class CameraModel:
    """What ``sensors.json`` says of the camera, relative to the LiDAR."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    depth_min_m: float
    depth_max_m: float
    camera_in_lidar: tuple[float, float, float]  # camera position in the LiDAR frame

    @classmethod
    def from_sensors(cls, sensors: dict) -> CameraModel:
        cam, lidar = sensors["camera"], sensors["lidar"]
        k = cam["intrinsics"]
        offset = np.asarray(cam["mount_xyz_base"]) - np.asarray(lidar["mount_xyz_base"])
        return cls(k["fx"], k["fy"], k["cx"], k["cy"], k["width"], k["height"], cam["depth_min_m"],
                   cam["depth_max_m"], tuple(float(v) for v in offset))

    @property
    def half_hfov(self) -> float:
        return math.atan((self.width / 2) / self.fx)

    @property
    def half_vfov(self) -> float:
        return math.atan((self.height / 2) / self.fy)


def _back_project(depth_m: np.ndarray, cam: CameraModel, stride: int = 1, rows: tuple[int, int] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The back-projection as (3, h', w') coordinate planes (x, y, z in the LiDAR frame) and
    the validity (h', w'), of every ``stride``-th pixel, or of the image rows ``rows`` =
    (start, stop) only (the resampling works through the image a few rows at a time)."""
    start, stop = rows if rows is not None else (0, depth_m.shape[0])
    z = np.asarray(depth_m, dtype=np.float64)[start:stop:stride, ::stride]
    u = np.arange(0, z.shape[1] * stride, stride)
    v = np.arange(start, start + z.shape[0] * stride, stride)
    # Robot-frame camera axes: x along the optical axis, y left (−u), z up (−v). One
    # coefficient per column / row: the same operations, so the same bits, as a full pixel
    # grid would give, in a sixth of the time.
    off = cam.camera_in_lidar
    planes = np.empty((3, *z.shape))
    np.add(z, off[0], out=planes[0])
    np.multiply((-(u - cam.cx) / cam.fx)[None, :], z, out=planes[1])
    np.multiply((-(v - cam.cy) / cam.fy)[:, None], z, out=planes[2])
    planes[1] += off[1]
    planes[2] += off[2]
    return planes, z > 0


def depth_to_points(depth_m: np.ndarray, cam: CameraModel, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image (0 = no reading) → organised (h', w', 3) points in the
    LiDAR frame and their validity, keeping every ``stride``-th pixel."""
    planes, valid = _back_project(depth_m, cam, stride)
    return np.stack(planes, axis=-1), valid


def depth_to_25d_image(depth_m: np.ndarray, cam: CameraModel, axes: str, *, ground: GroundSpec,
                       noise: NoiseSpec = NoiseSpec(), raster: RasterSpec = RasterSpec(),
                       stride: int = 2) -> np.ndarray:
    """A depth image → the (224, 224, 3) uint8 2.5D image, as a LiDAR scan would give."""
    grid, valid = depth_to_points(depth_m, cam, stride)
    if not valid.any():
        raise ValueError("depth image has no valid reading")
    uv, height, ranges = scan_to_uvh(grid, valid, stride / cam.fx, axes, ground, noise, wrap_columns=False)
    return rasterise(uv, height, ranges, raster)


def lidar_in_camera_view(points: np.ndarray, cam: CameraModel) -> np.ndarray:
    """The scan's points inside the camera's field of view and depth range."""
    rel = points - np.asarray(cam.camera_in_lidar)
    x = rel[:, 0]
    ahead = x > 1e-6
    safe_x = np.where(ahead, x, 1.0)
    inside = (ahead & (np.abs(rel[:, 1]) / safe_x <= math.tan(cam.half_hfov))
              & (np.abs(rel[:, 2]) / safe_x <= math.tan(cam.half_vfov))
              & (x >= cam.depth_min_m) & (x <= cam.depth_max_m))
    return points[inside]


class NoBeamReturnError(ValueError):
    """The depth image has no return on the LiDAR's beams (the caller makes a blank image);
    a ValueError of its own, so that callers need not catch the argument errors with it."""


@dataclass(frozen=True)
class _Intervals:
    """Which of the intervals cut by increasing tangent edges (of angles in (−90°, 90°)) holds
    each value: ``index(v)`` = the number of edges ≤ v.

    ``numpy.searchsorted`` costs about 25 ns a value here (a binary search per unsorted
    value), a third of a frame's budget for the azimuths alone. Instead a uniform lookup table
    over the pseudo-angle q = v / (1 + |v|) ∈ (−1, 1), which is monotonic in the angle with
    dq/dangle ≥ ½, gives a first guess: its bins are a sixteenth of the narrowest interval's
    angle, so the guess is off by at most one interval, and one exact comparison with each of
    the two edges around it settles the index. Only element-wise arithmetic and comparisons,
    so the same bits on every CPU.
    """

    edges: np.ndarray  # (E + 2,): −inf, the E edges, +inf
    table: np.ndarray  # (bins,) interval index at each bin's centre
    inv_width: float

    @classmethod
    def of(cls, angles_deg: list[float]) -> _Intervals:
        tans = [math.tan(math.radians(a)) for a in angles_deg]
        gaps = np.diff(np.radians(angles_deg))
        width = (float(gaps.min()) if len(gaps) else 1.0) / 16.0
        bins = int(math.ceil(2.0 / width)) + 1
        centres = -1.0 + (np.arange(bins) + 0.5) * width
        pseudo = np.array([t / (1.0 + abs(t)) for t in tans])
        table = np.searchsorted(pseudo, centres, side="right")
        edges = np.array([-np.inf, *tans, np.inf])
        for a in (table, edges):
            a.flags.writeable = False
        return cls(edges, table, 1.0 / width)

    def index(self, v: np.ndarray) -> np.ndarray:
        bins = ((v / (1.0 + np.abs(v)) + 1.0) * self.inv_width).astype(np.intp)
        guess = self.table[np.minimum(bins, len(self.table) - 1)]
        return guess - (v < self.edges[guess]) + (v >= self.edges[guess + 1])


@dataclass(frozen=True)
class _BeamWindows:
    """Which of a group of beams' elevation windows (tangents ``low``…``high``, apart from each
    other) holds each elevation tangent.

    A uniform lookup table over the windows' span: each bin names the one beam whose window
    lies within a bin of it (or −1). Bins are a quarter of the narrowest gap between windows,
    so no bin is that close to two windows, and a value's bin — even one computed a rounding
    off at a bin edge — names the beam whose window may hold it; one exact comparison with
    that window's two ends decides. The cheap table lookup also sorts out the great majority
    of pixels, on no beam, before any exact test.
    """

    beams: np.ndarray  # (n,) the group's beam indices in the pattern
    low: np.ndarray  # (n,) tan(elevation − tolerance)
    high: np.ndarray  # (n,) tan(elevation + tolerance)
    table: np.ndarray  # (bins,) int16 index into the group, −1 where no window is within a bin
    origin: float  # tangent at the start of bin 0
    inv_width: float

    @classmethod
    def of(cls, beams: list[int], low: list[float], high: list[float], max_bins: int = 1 << 16
           ) -> _BeamWindows | None:
        """The table, or None where the windows overlap or lie too close for ``max_bins``."""
        gaps = [lo - hi for hi, lo in zip(high, low[1:])]
        width = (min(gaps) if gaps else high[0] - low[0]) / 4.0
        if not width > 0 or (high[-1] - low[0]) / width > max_bins:
            return None
        origin = low[0] - 2.0 * width
        table = np.full(int(math.floor((high[-1] - low[0]) / width)) + 5, -1, np.int16)
        for i, (lo, hi) in enumerate(zip(low, high)):
            first, last = (int(math.floor((e - origin) / width)) for e in (lo, hi))
            span = table[max(first - 1, 0) : last + 2]
            assert (span == -1).all(), "beam windows closer than two bins"
            span[:] = i
        arrays = np.array(beams, np.intp), np.array(low), np.array(high), table
        for a in arrays:
            a.flags.writeable = False
        return cls(*arrays, origin, 1.0 / width)


@dataclass(frozen=True)
class _BeamTables:
    """What :func:`depth_to_beam_points` needs of a beam pattern, computed once per pattern."""

    windows: tuple[_BeamWindows, ...]  # groups of beams whose windows do not overlap
    azimuth: _Intervals  # y / x → azimuth cell, counted from first_cell
    first_cell: int  # the (signed) azimuth cell below the first edge
    directions: np.ndarray  # (beams · azimuth_steps, 3) the LiDAR's unit rays, beam-major


@lru_cache(maxsize=8)
def _beam_tables(elevations_deg: tuple[float, ...], azimuth_steps: int, tolerance_deg: float
                 ) -> _BeamTables:
    el = list(elevations_deg)
    if not tolerance_deg > 0:
        raise ValueError(f"tolerance_deg must be positive, got {tolerance_deg}")
    if el != sorted(el):
        raise ValueError("the beam elevations must be in increasing order")
    if el[0] - tolerance_deg <= -90.0 or el[-1] + tolerance_deg >= 90.0:
        raise ValueError("beam elevations ± tolerance must lie within (−90°, 90°)")
    # Python's math.tan on scalars: the same bits on every CPU (numpy's vector tan is not).
    low = [math.tan(math.radians(e - tolerance_deg)) for e in el]
    high = [math.tan(math.radians(e + tolerance_deg)) for e in el]
    # Every n-th beam in a group, with n as small as keeps each group's windows apart: one
    # group (one pass over the image) unless the tolerance reaches half the beam spacing.
    for n in range(1, len(el) + 1):
        groups = [_BeamWindows.of(list(range(g, len(el), n)), low[g::n], high[g::n]) for g in range(n)]
        if all(w is not None for w in groups):
            break
    step = 360.0 / azimuth_steps
    # Cell j covers [(j − ½)·step, (j + ½)·step); the edges that a point ahead (x > 0) can fall
    # between are those strictly inside (−90°, 90°).
    cells = [j for j in range(-azimuth_steps, azimuth_steps + 1) if -90.0 < (j - 0.5) * step < 90.0]
    # The very rays Lidar casts (same elevations, same azimuth expression, same function).
    azimuths = np.arange(azimuth_steps) * 360.0 / azimuth_steps
    directions = beam_directions(np.asarray(el, dtype=np.float64), azimuths).reshape(-1, 3)
    directions.flags.writeable = False
    return _BeamTables(tuple(groups), _Intervals.of([(j - 0.5) * step for j in cells]), cells[0] - 1,
                       directions)


def _beam_candidates(depth_m: np.ndarray, cam: CameraModel, w: _BeamWindows
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The valid depth points ahead of the LiDAR (x > 1 µm) whose elevation lies within the
    window of a beam of ``w``: their pixel indices, beams and LiDAR-frame coordinates.

    The image is worked through a few rows at a time: the whole-image passes on blocks that
    stay in the cache, without the page faults of fresh image-sized temporaries (which cost
    more than the arithmetic).
    """
    height, width = depth_m.shape
    block = max(1, 16384 // max(width, 1))
    found: list[tuple[np.ndarray, ...]] = []
    for start in range(0, height, block):
        (x, y, z), valid = _back_project(depth_m, cam, 1, (start, min(start + block, height)))
        tan_el = x * x
        tan_el += y * y
        np.sqrt(tan_el, out=tan_el)
        np.divide(z, tan_el, out=tan_el)
        bins = tan_el - w.origin
        bins *= w.inv_width
        # fmax / fmin, not clip: a non-finite reading's NaN goes to bin 0, which names no beam.
        np.fmax(bins, 0.0, out=bins)
        np.fmin(bins, len(w.table) - 1, out=bins)
        beam = w.table[bins.astype(np.intp)]
        near = np.flatnonzero((beam >= 0) & valid & (x > 1e-6))
        beam, tan_el = beam.reshape(-1)[near], tan_el.reshape(-1)[near]
        on = np.flatnonzero((tan_el >= w.low[beam]) & (tan_el <= w.high[beam]))
        near = near[on]
        coords = (c.reshape(-1)[near] for c in (x, y, z))
        found.append((near + start * width, w.beams[beam[on]], *coords))
    if not found:
        return tuple(np.zeros(0, dt) for dt in (np.intp, np.intp, float, float, float))
    return tuple(np.concatenate(parts) for parts in zip(*found))


def depth_to_beam_points(depth_m: np.ndarray, cam: CameraModel, beams: BeamPattern, max_range_m: float,
                         tolerance_deg: float) -> np.ndarray:
    """A depth image resampled at the LiDAR's beam pattern → (m, 3) float64 points in the LiDAR
    frame, beam-major like ``LidarScan.points()``.

    Every pixel is back-projected into the LiDAR frame. Each beam × azimuth cell (azimuth cell
    k covers ±½ step around k·360°/steps) gets at most one return: among the depth points
    whose elevation, seen from the LiDAR origin, lies within ``tolerance_deg`` of the beam's
    and whose azimuth falls in the cell, the one nearest the cell's ray in angle (ties: the
    smaller range, then the lower pixel index). The return is its range r times the LiDAR's
    exact ray direction, so that :func:`~streetloc.imaging.pca25d.organise_scan` puts it back in that
    very cell as it does a real scan's point. It is dropped where r > ``max_range_m`` (the
    LiDAR would see nothing) and where :func:`lidar_in_camera_view` would drop it from a real
    scan (a cell on the edge of the wedge whose ray leaves the camera's view at that range),
    so that the result compares with a scan cut to the camera's view. A point may be a
    candidate for two beams where ``tolerance_deg`` reaches half their spacing. Depth 0 (or
    not finite) is no reading.

    Angles are never computed: elevations and azimuths are compared as tangents (z / ρ, y / x)
    with tangents of the beam windows and cell edges taken once with ``math.tan``, and the
    angular distance is ranked by sin²θ = |p × d|² / |p|²; element-wise arithmetic only, so
    the result has the same bits on every CPU. Only points ahead of the LiDAR (x > 0) count:
    the camera looks forward.
    """
    depth_m = np.asarray(depth_m, dtype=np.float64)
    if depth_m.ndim != 2:
        raise ValueError(f"expected an (h, w) depth image, got shape {depth_m.shape}")
    t = _beam_tables(tuple(float(e) for e in beams.elevations_deg), int(beams.azimuth_steps),
                     float(tolerance_deg))
    groups = [_beam_candidates(depth_m, cam, w) for w in t.windows]
    pixel, beam, x, y, z = groups[0] if len(groups) == 1 else (np.concatenate(c) for c in zip(*groups))
    cell = beam * beams.azimuth_steps + (t.azimuth.index(y / x) + t.first_cell) % beams.azimuth_steps
    dx, dy, dz = (t.directions[cell, i] for i in range(3))
    cx, cy, cz = y * dz - z * dy, z * dx - x * dz, x * dy - y * dx
    r2 = x * x + y * y + z * z
    sin2 = (cx * cx + cy * cy + cz * cz) / r2
    # The winner of each cell by successive minima (nearest in angle, then range, then pixel;
    # the later keys only where the earlier ones tie): exact comparisons, and several times
    # cheaper than sorting the candidates.
    n_cells = len(t.directions)
    win = np.ones(len(cell), bool)
    for key in (sin2, r2, pixel):
        best = np.full(n_cells, np.inf)
        np.minimum.at(best, cell[win], key[win])
        win[win] = key[win] == best[cell[win]]
        if np.count_nonzero(win) == np.count_nonzero(best < np.inf):
            break
    # A pixel falls in one cell per beam, so one winner is left per cell; scattering by cell
    # sorts them.
    ranges = np.zeros(n_cells)
    hit = np.zeros(n_cells, bool)
    ranges[cell[win]] = np.sqrt(r2[win])
    hit[cell[win]] = True
    hit &= ranges <= max_range_m
    return lidar_in_camera_view(t.directions[hit] * ranges[hit, None], cam)


def beam_sampled_depth_to_25d_image(depth_m: np.ndarray, cam: CameraModel, axes: str, *,
                                    ground: GroundSpec, beams: BeamPattern,
                                    noise: NoiseSpec = NoiseSpec(), raster: RasterSpec = RasterSpec(),
                                    max_range_m: float, tolerance_deg: float,
                                    keep: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """A depth image → the (224, 224, 3) uint8 2.5D image of its LiDAR-beam resampling
    (:func:`depth_to_beam_points`), through exactly the LiDAR's path
    (:func:`~streetloc.imaging.pca25d.lidar_to_25d_image`), so that it compares like with like
    with a LiDAR scan cut to the camera's view; ``keep`` (points → bool mask), where given,
    is the outlier filter the scans get first (DROR). Raises :class:`NoBeamReturnError` (a
    ValueError) where no depth point gives a return (the caller makes a blank image then)."""
    points = depth_to_beam_points(depth_m, cam, beams, max_range_m, tolerance_deg)
    if keep is not None and len(points):
        points = points[keep(points)]
    if not len(points):
        raise NoBeamReturnError("depth image has no return on the LiDAR's beams")
    return lidar_to_25d_image(points, axes, ground=ground, beams=beams, noise=noise, raster=raster)
