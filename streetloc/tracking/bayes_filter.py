"""Localization over a drive: a causal Bayes filter over the map's views.

The state space is the map's views: every map frame seen facing the way the map drive
faced there, or turned round (2 × map frames). A histogram (grid) filter over them, not
a particle set: the views are few (two per map frame, a few thousand in a city block,
10⁵ in a city), the filter is then exact and deterministic (no resampling noise, the
same bytes on every run) and an update costs O(views). The views lie along the streets
at the map drive's spacing, so the motion model is a shift along the street:

* **Motion update** (odometry): the robot moved ``forward`` metres (the odometry
  increment in its own frame); a view facing the map drive's way moves that far along
  the map drive's order of frames, a turned-round view that far against it. The belief
  is shifted by that many frame spacings (fractional shifts split between neighbours)
  and blurred by a Gaussian of ``motion_sigma_m + motion_sigma_per_m · |forward|``
  (odometry and along-track uncertainty), per run of the map (a street; a gap in the
  map drive, a step over :data:`RUN_GAP_FACTOR` times the street's median spacing, also ends
  one: a recorded map has no streets but may have gaps); mass carried past a run's end is
  lost. Then ``kidnap_probability`` of the mass is spread uniformly over all views, so
  that a filter that is wrong, or a robot that is carried off, recovers.
* **Observation update**: the mode's K nearest database views and their feature
  distances for this frame (saved by ``localize``). The distances are normalised within
  the frame, ``z = (d − d_min) / (d_max − d_min)`` over the K (a view not among them:
  z = 1), so that modes and frames with other distance scales weigh alike, and the
  likelihood is ``exp(−z / temperature)``.
* **Estimate**: the posterior's mode (ties: the lowest view) or the posterior mean of
  the positions of the views on the mode's street and heading within ``mean_window_m``.

Each recording segment (``segment`` in ``poses.csv``) starts from a uniform belief: the
robot is dropped somewhere in the city (kidnapped). The filter is causal: the estimate at
a frame reads only that frame and earlier ones.

The ICP modes track the registration along the drive from the odometry and re-localize
from this filter's estimate (:mod:`streetloc.tracking.icp_follow`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from streetloc.exact import exactmath
from streetloc.sim.odometry import odometry_increment


@dataclass(frozen=True)
class TrackSpec:
    motion_sigma_m: float = 0.25
    motion_sigma_per_m: float = 0.1
    kidnap_probability: float = 0.005
    temperature: float = 0.8
    estimate: str = "mean"
    mean_window_m: float = 2.0
    icp_hold_m: float = 10.0
    icp_follow_step_m: float = 0.5
    icp_relocalize_m: float = 5.0
    icp_threads: int = 1


# A step between consecutive map frames over this many times the run's median spacing is a
# gap: the run ends there (none in a simulated street, whose frames lie at a fixed spacing).
RUN_GAP_FACTOR = 3.0


@dataclass(frozen=True)
class MapViews:
    """The filter's states: view ``v = turned · n + i`` is map frame ``i`` (row order of the
    map's poses), turned round when ``turned`` is 1."""

    frames: np.ndarray  # (n,) map frame ids
    xy: np.ndarray  # (n, 2)
    yaw: np.ndarray  # (n,)
    street: np.ndarray  # (n,)
    runs: tuple[tuple[int, int, float], ...]  # (first row, end row, frame spacing m) per run

    @property
    def n(self) -> int:
        return len(self.frames)

    @classmethod
    def from_poses(cls, poses: pd.DataFrame) -> MapViews:
        """The map drive's poses (frame, x, y, yaw, street, s_m), in recording order."""
        street = poses["street"].to_numpy()
        s = poses["s_m"].to_numpy(dtype=float)
        cuts = np.flatnonzero(np.diff(street) != 0) + 1
        bounds = np.concatenate([[0], cuts, [len(poses)]]).astype(int)
        runs = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            steps = np.abs(np.diff(s[a:b]))
            spacing = float(np.median(steps)) if len(steps) else 1.0
            gaps = a + 1 + np.flatnonzero(steps > RUN_GAP_FACTOR * spacing)
            pieces = np.concatenate([[a], gaps, [b]]).astype(int)
            runs += [(int(p), int(q), spacing) for p, q in zip(pieces[:-1], pieces[1:])]
        return cls(poses["frame"].to_numpy(), poses[["x", "y"]].to_numpy(dtype=float),
                   poses["yaw"].to_numpy(dtype=float), street, tuple(runs))

    def view_xy(self, v: np.ndarray) -> np.ndarray:
        return self.xy[np.asarray(v) % self.n]

    def view_yaw(self, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v)
        yaw = self.yaw[v % self.n] + np.where(v >= self.n, math.pi, 0.0)
        return (yaw + math.pi) % (2 * math.pi) - math.pi

    def view_street(self, v: np.ndarray) -> np.ndarray:
        return self.street[np.asarray(v) % self.n]


def _shift_kernel(shift: float, sigma: float) -> tuple[np.ndarray, int]:
    """Weights over integer offsets (and the first offset) of a move by ``shift`` cells
    blurred by ``sigma`` cells; linear interpolation when there is no blur."""
    if sigma < 1e-6:
        lo = math.floor(shift)
        f = shift - lo
        return np.array([1.0 - f, f]), lo
    lo, hi = math.floor(shift - 4 * sigma), math.ceil(shift + 4 * sigma)
    k = np.arange(lo, hi + 1, dtype=float)
    w = exactmath.exp(-0.5 * ((k - shift) / sigma) ** 2)
    return w / w.sum(), lo


def full_convolution(seg: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``numpy.convolve(seg, w)`` summed tap by tap in index order: numpy's convolve sums each
    output with BLAS's ``ddot``, whose kernel (and so summation order) OpenBLAS picks per CPU."""
    full = np.zeros(len(seg) + len(w) - 1)
    for k, wk in enumerate(w):
        full[k:k + len(seg)] += wk * seg
    return full


def motion_update(belief: np.ndarray, views: MapViews, forward_m: float, spec: TrackSpec) -> np.ndarray:
    """The belief after the robot moved ``forward_m`` metres (see the module docstring)."""
    out = np.zeros_like(belief)
    sigma_m = spec.motion_sigma_m + spec.motion_sigma_per_m * abs(forward_m)
    for turned in (0, 1):
        sign = -1.0 if turned else 1.0
        for a, b, spacing in views.runs:
            seg = belief[turned * views.n + a: turned * views.n + b]
            w, lo = _shift_kernel(sign * forward_m / spacing, sigma_m / spacing)
            # out[j] = Σ_k w[k] · seg[j − (lo + k)]: a full convolution cropped to the run.
            full = full_convolution(seg, w)
            start = -lo  # full[m] is out[m + lo]
            dst = out[turned * views.n + a: turned * views.n + b]
            j0, j1 = max(0, lo), min(b - a, lo + len(full))
            if j1 > j0:
                dst[j0:j1] = full[j0 + start: j1 + start]
    total = out.sum()
    if total <= 0:
        out[:] = 1.0 / len(out)
    else:
        out /= total
    eps = spec.kidnap_probability
    return (1.0 - eps) * out + eps / len(out)


def observation_likelihood(n_views: int, neighbour_views: np.ndarray, distances: np.ndarray,
                           temperature: float) -> np.ndarray:
    """Likelihood of every view from a frame's K nearest views (-1: none) and distances."""
    keep = neighbour_views >= 0
    v, d = neighbour_views[keep], distances[keep].astype(float)
    z = np.ones(n_views)
    if len(v):
        lo, hi = d.min(), d.max()
        z[v] = (d - lo) / (hi - lo) if hi > lo else 0.0
    return exactmath.exp(-z / temperature)


def estimate_view(belief: np.ndarray, views: MapViews, spec: TrackSpec) -> tuple[int, np.ndarray]:
    """The estimate's view (posterior mode) and position (mode or local posterior mean)."""
    best = int(np.argmax(belief))
    xy = views.view_xy(best)
    if spec.estimate == "mean" and spec.mean_window_m > 0:
        turned, i = divmod(best, views.n)
        run = next(r for r in views.runs if r[0] <= i < r[1])
        rows = np.arange(run[0], run[1])
        near = rows[np.linalg.norm(views.xy[rows] - views.xy[i], axis=1) <= spec.mean_window_m]
        w = belief[turned * views.n + near]
        if w.sum() > 0:
            xy = (views.xy[near] * w[:, None]).sum(axis=0) / w.sum()
    return best, xy


@dataclass(frozen=True)
class TrackResult:
    view: np.ndarray  # (q,) the estimate's view per query frame
    xy: np.ndarray  # (q, 2)
    street_mass: np.ndarray  # (q, streets) posterior mass per street (columns: ``streets``)
    streets: np.ndarray


def track_drive(views: MapViews, segments: np.ndarray, forward_m: np.ndarray,
                neighbour_views: np.ndarray, distances: np.ndarray, spec: TrackSpec) -> TrackResult:
    """Filter a query drive frame by frame.

    ``segments`` (q,): recording segment per frame (a new one resets the belief);
    ``forward_m`` (q,): the odometry's forward increment since the previous frame (ignored
    at a segment's first frame); ``neighbour_views``/``distances`` (q, K): the mode's K
    nearest views per frame (-1 padded)."""
    n_states = 2 * views.n
    streets = np.unique(views.street)
    q = len(segments)
    out_view = np.zeros(q, np.int64)
    out_xy = np.zeros((q, 2))
    mass = np.zeros((q, len(streets)))
    street_of_view = np.searchsorted(streets, views.view_street(np.arange(n_states)))
    belief = np.full(n_states, 1.0 / n_states)
    for t in range(q):
        if t == 0 or segments[t] != segments[t - 1]:
            belief = np.full(n_states, 1.0 / n_states)
        else:
            belief = motion_update(belief, views, float(forward_m[t]), spec)
        belief = belief * observation_likelihood(n_states, neighbour_views[t], distances[t], spec.temperature)
        belief /= belief.sum()
        out_view[t], out_xy[t] = estimate_view(belief, views, spec)
        mass[t] = np.bincount(street_of_view, weights=belief, minlength=len(streets))
    return TrackResult(out_view, out_xy, mass, streets)


def forward_increments(poses: pd.DataFrame) -> np.ndarray:
    """Per frame, the odometry's forward motion (m) since the previous frame of its segment."""
    x, y, yaw = (poses[c].to_numpy(dtype=float) for c in ("odom_x", "odom_y", "odom_yaw"))
    seg = poses["segment"].to_numpy()
    out = np.zeros(len(poses))
    for t in range(1, len(poses)):
        if seg[t] == seg[t - 1]:
            out[t] = odometry_increment(x[t - 1], y[t - 1], yaw[t - 1], x[t], y[t], yaw[t])[0]
    return out


def first_fix_m(segments: np.ndarray, true_xy: np.ndarray, error_m: np.ndarray, within_m: float = 5.0
                ) -> float:
    """Mean over segments of the metres driven before the estimate comes within
    ``within_m`` of the truth and stays there to the segment's end (its length if never)."""
    out = []
    for seg in np.unique(segments):
        rows = np.flatnonzero(segments == seg)
        steps = np.linalg.norm(np.diff(true_xy[rows], axis=0), axis=1)
        metres = np.concatenate([[0.0], np.cumsum(steps)])
        bad = np.flatnonzero(error_m[rows] > within_m)
        if not len(bad):
            out.append(0.0)
        elif bad[-1] == len(rows) - 1:
            out.append(float(metres[-1]))
        else:
            out.append(float(metres[bad[-1] + 1]))
    return float(np.mean(out)) if out else 0.0
