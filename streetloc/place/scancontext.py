"""Scan Context (Kim & Kim, IROS 2018), a LiDAR place-recognition baseline, as its authors
publish it (the paper and their public C++/MATLAB/Python code).

* Descriptor (Sec. III-A): a polar grid of 20 rings × 60 sectors (the published defaults)
  around the sensor, each bin the maximum height of its points. Heights are the points' z
  plus the sensor's height above the ground (the code's ``LIDAR_HEIGHT`` offset), so the
  ground is at 0 and bins are non-negative; an empty bin is 0. Adapted: the radius is the
  LiDAR's maximum range (the published 80 m suits a 120 m HDL-64; ours reaches 30 m).
* Ring key (Sec. III-C): per ring, the mean of its bins, as the authors' code computes it
  (``makeRingkeyFromScancontext``, ``sc2rk``; the paper's eq. 7 writes the occupancy ratio
  ‖r‖₀/N_s instead). Rotation-invariant; 10 candidates from a k-d tree over it (the
  code's ``NUM_CANDIDATES_FROM_TREE``).
* Distance (Sec. III-B, eq. 5–6): for each column shift, the mean cosine similarity over
  the columns non-empty in both descriptors (a column empty on either side is skipped,
  as the code does), distance = 1 − similarity, minimised over every shift; the best
  candidate wins and its shift gives the yaw between the scans. Kept: the exhaustive
  search over all 60 shifts of the authors' Python code, not the C++ sector-key
  pre-alignment (which only saves time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from streetloc.exact import exactmath


@dataclass(frozen=True)
class ScanContextSpec:
    rings: int = 20
    sectors: int = 60
    max_radius_m: float = 30.0
    candidates: int = 10


def scan_context(points: np.ndarray, sensor_height_m: float, spec: ScanContextSpec = ScanContextSpec()
                 ) -> np.ndarray:
    """(rings, sectors) descriptor of one scan (sensor frame, z up)."""
    r = np.hypot(points[:, 0], points[:, 1])
    theta = exactmath.arctan2(points[:, 1], points[:, 0]) % (2 * np.pi)
    height = points[:, 2] + sensor_height_m
    keep = (r < spec.max_radius_m) & (height > 0)
    ring = np.minimum((r[keep] / spec.max_radius_m * spec.rings).astype(np.int64), spec.rings - 1)
    sector = np.minimum((theta[keep] / (2 * np.pi) * spec.sectors).astype(np.int64), spec.sectors - 1)
    desc = np.zeros(spec.rings * spec.sectors)
    np.maximum.at(desc, ring * spec.sectors + sector, height[keep])
    return desc.reshape(spec.rings, spec.sectors)


def ring_key(desc: np.ndarray) -> np.ndarray:
    """Per ring, the mean of its bins (the authors' code; invariant to the sensor's yaw)."""
    return desc.mean(axis=-1)


def column_shift_distance(query: np.ndarray, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of a (rings, sectors) query to (c, rings, sectors) candidates, minimised over
    every column shift: (best distance (c,), best shift (c,)). At shift k, query column
    j + k is compared with candidate column j; only columns non-empty in both count, and
    a shift with none scores similarity 0 (distance 1)."""
    rings, sectors = query.shape
    shifts = np.arange(sectors)
    idx = (np.arange(sectors)[None, :] + shifts[:, None]) % sectors  # (shift, sector)
    shifted = query[:, idx]  # (rings, shift, sector): query rolled by each shift
    q_norm = np.linalg.norm(shifted, axis=0)  # (shift, sector)
    c_norm = np.linalg.norm(candidates, axis=1)  # (c, sector)
    dot = (shifted[None] * candidates[:, :, None, :]).sum(axis=1)  # (c, shift, sector)
    engaged = (q_norm[None] > 0) & (c_norm[:, None, :] > 0)
    denom = np.where(engaged, q_norm[None] * c_norm[:, None, :], 1.0)
    cos_sum = np.where(engaged, dot / denom, 0.0).sum(axis=2)  # (c, shift)
    n_engaged = engaged.sum(axis=2)
    dist = 1.0 - np.where(n_engaged > 0, cos_sum / np.maximum(n_engaged, 1), 0.0)
    best = dist.argmin(axis=1)
    return dist[np.arange(len(candidates)), best], best


class ScanContextIndex:
    """Database of descriptors with a ring-key k-d tree."""

    def __init__(self, descriptors: np.ndarray, spec: ScanContextSpec = ScanContextSpec()) -> None:
        self.descriptors, self.spec = descriptors, spec
        self.tree = cKDTree(ring_key(descriptors))

    def query_candidates(self, desc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ring-key candidates, best first: (database indices, distances, yaws of the query
        relative to each in radians). Ties keep the ring-key order."""
        k = min(self.spec.candidates, len(self.descriptors))
        _, cand = self.tree.query(ring_key(desc), k=k)
        cand = np.atleast_1d(cand)
        dist, shift = column_shift_distance(desc, self.descriptors[cand])
        order = np.argsort(dist, kind="stable")
        # Query column j matched database column j + shift: the query's yaw is −shift sectors.
        yaw = -shift[order] * 2 * np.pi / self.spec.sectors
        return cand[order].astype(np.int64), dist[order], (yaw + np.pi) % (2 * np.pi) - np.pi

    def query(self, desc: np.ndarray) -> tuple[int, float, float]:
        """(database index, distance, yaw of the query relative to the match in radians)."""
        cand, dist, yaw = self.query_candidates(desc)
        return int(cand[0]), float(dist[0]), float(yaw[0])
