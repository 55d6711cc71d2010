"""Scan Context (Kim & Kim, IROS 2018), a LiDAR place-recognition baseline.

Following the paper's defaults: a polar grid of 20 rings × 60 sectors around
the sensor, each bin holding the maximum point height (here: above the
ground, so empty bins are 0); the radius is the LiDAR's maximum range (the
paper's 80 m suits a 120 m HDL-64; ours reaches 30 m). Retrieval: the ring
key (per ring, the fraction of occupied sectors: rotation-invariant) finds 10
candidates in a k-d tree; each candidate is scored by the column-shift
distance — the mean over sectors of 1 − cosine similarity of matching
columns, minimised over all 60 shifts — and the best candidate wins. The
winning shift gives the yaw between the scans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from streetloc import exactmath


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
    """Per ring, the fraction of occupied sectors (invariant to the sensor's yaw)."""
    return (desc > 0).mean(axis=-1)


def column_shift_distance(query: np.ndarray, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of a (rings, sectors) query to (c, rings, sectors) candidates, minimised over
    every column shift: (best distance (c,), best shift (c,)). Columns empty in both count as
    a match; a column empty in one only counts as dissimilar."""
    rings, sectors = query.shape
    shifts = np.arange(sectors)
    idx = (np.arange(sectors)[None, :] + shifts[:, None]) % sectors  # (shift, sector)
    shifted = query[:, idx]  # (rings, shift, sector): query rolled by each shift
    q_norm = np.linalg.norm(shifted, axis=0)  # (shift, sector)
    c_norm = np.linalg.norm(candidates, axis=1)  # (c, sector)
    dot = (shifted[None] * candidates[:, :, None, :]).sum(axis=1)  # (c, shift, sector)
    denom = q_norm[None] * c_norm[:, None, :]
    both_empty = (q_norm[None] == 0) & (c_norm[:, None, :] == 0)
    cos = np.where(denom > 0, dot / np.where(denom > 0, denom, 1.0), np.where(both_empty, 1.0, 0.0))
    dist = (1.0 - cos).mean(axis=2)  # (c, shift)
    best = dist.argmin(axis=1)
    return dist[np.arange(len(candidates)), best], best


class ScanContextIndex:
    """Database of descriptors with a ring-key k-d tree."""

    def __init__(self, descriptors: np.ndarray, spec: ScanContextSpec = ScanContextSpec()) -> None:
        self.descriptors, self.spec = descriptors, spec
        self.tree = cKDTree(ring_key(descriptors))

    def query(self, desc: np.ndarray) -> tuple[int, float, float]:
        """(database index, distance, yaw of the query relative to the match in radians)."""
        k = min(self.spec.candidates, len(self.descriptors))
        _, cand = self.tree.query(ring_key(desc), k=k)
        cand = np.atleast_1d(cand)
        dist, shift = column_shift_distance(desc, self.descriptors[cand])
        best = int(np.argmin(dist))
        # Query column j matched database column j + shift: the query's yaw is −shift sectors.
        yaw = -shift[best] * 2 * np.pi / self.spec.sectors
        return int(cand[best]), float(dist[best]), float((yaw + np.pi) % (2 * np.pi) - np.pi)
