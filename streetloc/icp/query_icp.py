"""A mode's matches refined by point-to-plane ICP of the query's cloud (its scan, or its
camera's depth back-projected) against the matched map scan."""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.core.io import (
    InputError,
    atomic_write_npz,
    read_depth_png,
    read_npz,
    read_pcd,
)
from streetloc.core.protocols import DriveFrames
from streetloc.icp.registration import (
    IcpSpec,
    icp_relative_pose,
    icp_source,
    icp_target,
    plausible_registration,
    refine_pose,
    yaw_matrix,
)
from streetloc.imaging.depth25d import CameraModel, depth_to_points
from streetloc.imaging.dror import dror_keep_mask
from streetloc.sensor_models.beams import lidar_height_m


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """Angles (radians) wrapped to [−π, π)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def map_icp_targets(db: pd.DataFrame, db_raw: Path, frames: np.ndarray, spec: IcpSpec,
                    targets_file: Path | None = None, reuse: bool = False) -> dict[int, tuple]:
    """The ICP targets (:func:`streetloc.icp.registration.icp_target`) of the database ``frames``.

    With ``targets_file`` the targets of every database frame are made and saved there (or,
    with ``reuse``, read from there: every query drive refines against the same map)."""
    if reuse and targets_file is not None:
        z = read_npz(targets_file, "ICP targets")
        if not {"frames", "offsets", "points", "normals"} <= set(z) or len(z["frames"]) != len(db):
            raise InputError(f"{targets_file}: missing or corrupt ICP targets (not one per map frame)")
        o = z["offsets"]
        return {int(f): (z["points"][o[i]:o[i + 1]], z["normals"][o[i]:o[i + 1]])
                for i, f in enumerate(z["frames"])}
    wanted = db["frame"].to_numpy() if targets_file is not None else np.unique(frames)
    targets = {int(f): icp_target(read_pcd(db_raw / "lidar" / f"{int(f):06d}.pcd"), spec) for f in wanted}
    if targets_file is not None:
        sizes = [len(targets[int(f)][0]) for f in wanted]
        atomic_write_npz(targets_file, frames=np.asarray(wanted, np.int64),
                         offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                         points=np.concatenate([targets[int(f)][0] for f in wanted]),
                         normals=np.concatenate([targets[int(f)][1] for f in wanted]))
    return targets


def query_cloud(q_raw: Path, frame: int, cloud: str, camera: CameraModel | None, max_range_m: float,
                dror_azimuth_deg: float | None = None, min_z_m: float | None = None) -> np.ndarray:
    """A query frame's points in the LiDAR frame: its scan (de-noised by DROR at that azimuth
    step where one is given), or its depth image back-projected (every second pixel) within
    the LiDAR's range; only points above ``min_z_m`` (LiDAR frame) where given."""
    if cloud == "lidar":
        pts = read_pcd(q_raw / "lidar" / f"{frame:06d}.pcd")
        if dror_azimuth_deg is not None:
            pts = pts[dror_keep_mask(pts, azimuth_angle_deg=dror_azimuth_deg)]
    else:
        grid, valid = depth_to_points(read_depth_png(q_raw / "depth" / f"{frame:06d}.png"), camera, 2)
        pts = grid[valid]
        pts = pts[np.linalg.norm(pts, axis=1) <= max_range_m]
    return pts if min_z_m is None else pts[pts[:, 2] > min_z_m]


class QueryClouds:
    """One query drive's ICP sources (:func:`streetloc.icp.registration.icp_source` of
    :func:`query_cloud`), made once per frame and kept for every mode that registers the frame
    again: reading a scan and de-noising it costs more than registering it, and a variant's
    drive is registered by up to four LiDAR ICP modes (single frame and tracked). Clouds are
    kept up to ``budget_bytes`` (the first frames asked for); beyond it they are made afresh
    each time, with the same result. Shared by threads (a lock guards the store)."""

    def __init__(self, budget_bytes: int = 256 << 20) -> None:
        self.budget_bytes = budget_bytes
        self._kept: dict[tuple, np.ndarray | None] = {}
        self._bytes = 0
        self._lock = threading.Lock()

    def __len__(self) -> int:
        """How many sources are kept."""
        return len(self._kept)

    @property
    def kept_bytes(self) -> int:
        return self._bytes

    def get(self, key: tuple, make: Callable[[], np.ndarray | None]) -> np.ndarray | None:
        """The source kept under ``key``, else ``make()`` (kept while the budget lasts)."""
        with self._lock:
            if key in self._kept:
                return self._kept[key]
        source = make()
        size = 0 if source is None else source.nbytes
        with self._lock:
            if key not in self._kept and self._bytes + size <= self.budget_bytes:
                self._kept[key] = source
                self._bytes += size
        return source


class QueryRegistration:
    """Point-to-plane ICP of one query drive's frames against the map's saved scans.

    :meth:`register` aligns a query frame's ``cloud`` (:func:`query_cloud`) with a map frame's
    target from an initial relative pose; :meth:`world_pose` turns the result into a world
    pose. The tracked ICP modes (:mod:`streetloc.tracking.icp_follow`) register each frame at a guess of
    their own, :func:`refine_with_icp` at the match. ``clouds``: the drive's sources shared
    with the other modes registering it (None: made here, the last one kept)."""

    def __init__(self, db: pd.DataFrame, q_raw: Path, spec: IcpSpec, targets: dict[int, tuple],
                 cloud: str = "lidar", sensors: dict | None = None,
                 clouds: QueryClouds | None = None) -> None:
        self.spec, self.targets, self.cloud, self.q_raw = spec, targets, cloud, q_raw
        self.clouds = clouds if clouds is not None else QueryClouds(0)
        self._last: tuple[int, np.ndarray | None] | None = None  # (frame, its source)
        self.db_by_frame = db.set_index("frame")
        self.camera = CameraModel.from_sensors(sensors) if cloud == "depth" else None
        self.max_range = sensors["lidar"]["max_range_m"] if sensors is not None else math.inf
        self.dror_azimuth = None
        if spec.dror_query and cloud == "lidar":
            self.dror_azimuth = 360.0 / sensors["lidar"]["azimuth_steps"] if sensors is not None else 1.0
        self.min_z = None
        if spec.min_height_m is not None and sensors is not None:
            # Level ground under the sensor (the city's roads are flat; the robot barely tilts).
            self.min_z = spec.min_height_m - lidar_height_m(sensors)

    def _make_source(self, query_frame: int) -> np.ndarray | None:
        points = query_cloud(self.q_raw, query_frame, self.cloud, self.camera, self.max_range,
                             self.dror_azimuth, self.min_z)
        return icp_source(points, self.spec) if len(points) >= 3 else None

    def query_source(self, query_frame: int) -> np.ndarray | None:
        """A query frame's ICP source (None: fewer than three points to register). The last
        frame's is kept here too: a tracked frame is often registered twice in a row (from the
        odometry's prediction, then at the filter's match)."""
        if self._last is None or self._last[0] != query_frame:
            key = (str(self.q_raw), query_frame, self.cloud, self.spec, self.dror_azimuth, self.min_z,
                   self.max_range)
            self._last = query_frame, self.clouds.get(key, lambda: self._make_source(query_frame))
        return self._last[1]

    def register(self, query_frame: int, map_frame: int, init: np.ndarray) -> tuple[np.ndarray, float] | None:
        """(relative pose, fitness) of the query in the map frame's sensor frame, or None when
        the query cloud has nothing to register (a blank depth image)."""
        source = self.query_source(query_frame)
        if source is None:
            return None
        return icp_relative_pose(source, self.targets[map_frame], init, self.spec, downsampled=True)

    def world_pose(self, map_frame: int, rel: np.ndarray) -> tuple[np.ndarray, float]:
        row = self.db_by_frame.loc[map_frame]
        return refine_pose(np.array([row["x"], row["y"]]), float(row["yaw"]), rel)


def run_in_threads(fn: Callable[[Sequence], list], blocks: Sequence[Sequence], threads: int) -> list:
    """``fn`` of each block, ``threads`` at a time, the results concatenated in block order.

    For registrations: Open3D releases the interpreter lock while it registers, and each
    registration runs on one thread of its own (``streetloc.icp.registration``), so a registration's
    result does not depend on what runs beside it (tests/test_pipeline.py: the ICP tables
    with one, two and three threads are the same bytes)."""
    if threads <= 1 or len(blocks) <= 1:
        return [r for block in blocks for r in fn(block)]
    with ThreadPoolExecutor(threads) as pool:
        return [r for part in pool.map(fn, blocks) for r in part]


def contiguous_blocks(n: int, parts: int) -> list[range]:
    """``0 … n−1`` cut into ``parts`` contiguous ranges of near-equal length (none empty)."""
    edges = np.linspace(0, n, max(1, min(parts, n)) + 1).round().astype(int)
    return [range(a, b) for a, b in itertools.pairwise(edges) if b > a]


def register_at_matches(query_frames: np.ndarray, top_frames: np.ndarray, top_turned: np.ndarray,
                        database: DriveFrames, query: DriveFrames, spec: IcpSpec,
                        targets_file: Path | None = None, reuse: bool = False, cloud: str = "lidar",
                        sensors: dict | None = None, threads: int = 1, clouds: QueryClouds | None = None
                        ) -> dict[str, np.ndarray]:
    """Point-to-plane ICP of each query's ``cloud`` (its LiDAR scan, or its camera's depth
    cloud: :func:`query_cloud`) against its top-1 map scan, initialised from the match (turned
    round by 180° when the match was a turned view); the map's targets saved to or read from
    ``targets_file`` (:func:`map_icp_targets`).

    Per query: ``x``, ``y``, ``yaw`` (the registered world pose; NaN where not accepted),
    ``fitness`` (0 where the cloud had nothing to register) and ``accepted`` (1 where the
    registration passed :func:`streetloc.icp.registration.plausible_registration`). A function of
    the top-1 match alone, not of the vote's K: :func:`apply_registrations` puts it on a voted
    table. The queries are registered ``threads`` blocks at a time (the same arrays whatever
    ``threads``); ``clouds``: the query drive's sources shared with other ICP modes."""
    db, db_raw, q_raw = database.rows, database.raw, query.raw
    targets = map_icp_targets(db, db_raw, np.asarray(top_frames), spec, targets_file, reuse)
    rows = list(zip(query_frames, top_frames, top_turned))

    def register_block(block: range) -> list[tuple[float, float, float, float, int]]:
        registration = QueryRegistration(db, q_raw, spec, targets, cloud, sensors, clouds)  # one per thread
        registered = []
        for qf, mf, turned in (rows[i] for i in block):
            fit, keep = 0.0, False
            result = registration.register(int(qf), int(mf), yaw_matrix(math.pi if turned else 0.0))
            if result is not None:
                rel, fit = result
                keep = plausible_registration(rel, fit, spec)
            xy, yaw = registration.world_pose(int(mf), rel) if keep else ((math.nan, math.nan), math.nan)
            registered.append((float(xy[0]), float(xy[1]), float(yaw), float(fit), int(keep)))
        return registered

    done = run_in_threads(register_block, contiguous_blocks(len(rows), threads), threads)
    cols = np.array(done, dtype=np.float64).reshape(len(done), 5)
    return {"x": cols[:, 0], "y": cols[:, 1], "yaw": cols[:, 2], "fitness": cols[:, 3],
            "accepted": cols[:, 4].astype(np.int64)}


def apply_registrations(table: pd.DataFrame, registered: dict[str, np.ndarray], query_yaw: np.ndarray
                        ) -> pd.DataFrame:
    """A mode's per-query table with its accepted registrations (:func:`register_at_matches`)
    in place of its estimates; a query without one keeps the mode's own (``icp_accepted`` 0).

    Registrations that also name the map view they were made at (``frame``, ``turned``, its
    ``top_x``, ``top_y``, ``street`` and ``rank``: :func:`streetloc.place.rerank.rerank_by_icp`)
    make that view the top-1 match, and its street the prediction where accepted."""
    out = table.copy()
    keep = registered["accepted"].astype(bool)
    if "frame" in registered:
        top_xy = np.column_stack([registered["top_x"], registered["top_y"]])
        out["pred_street"] = np.where(keep, registered["street"], table["pred_street"].to_numpy())
        out["top1_frame"] = registered["frame"]
        out["top1_turned"] = registered["turned"].astype(int)
        out["top1_true_distance_m"] = np.linalg.norm(top_xy - table[["true_x", "true_y"]].to_numpy(), axis=1)
    xs = np.where(keep, registered["x"], table["pred_x"].to_numpy(np.float64))
    ys = np.where(keep, registered["y"], table["pred_y"].to_numpy(np.float64))
    yaws = np.where(keep, registered["yaw"], table["pred_yaw"].to_numpy(np.float64))
    out["pred_x"], out["pred_y"], out["pred_yaw"] = xs, ys, yaws
    q_xy = table[["true_x", "true_y"]].to_numpy()
    out["error_m"] = np.linalg.norm(out[["pred_x", "pred_y"]].to_numpy() - q_xy, axis=1)
    out["yaw_error_deg"] = np.degrees(np.abs(wrap_angles(yaws - np.asarray(query_yaw))))
    out["icp_fitness"] = registered["fitness"]
    out["icp_accepted"] = registered["accepted"]
    if "rank" in registered:
        out["rerank_rank"] = registered["rank"]
    return out


def refine_with_icp(table: pd.DataFrame, database: DriveFrames, query: DriveFrames, spec: IcpSpec,
                    targets_file: Path | None = None, reuse: bool = False, cloud: str = "lidar",
                    sensors: dict | None = None, threads: int = 1, clouds: QueryClouds | None = None
                    ) -> pd.DataFrame:
    """A mode's per-query table refined by ICP at its top-1 matches: :func:`register_at_matches`
    then :func:`apply_registrations`."""
    registered = register_at_matches(table["query_frame"].to_numpy(), table["top1_frame"].to_numpy(),
                                     table["top1_turned"].to_numpy(), database, query, spec, targets_file,
                                     reuse, cloud, sensors, threads, clouds)
    return apply_registrations(table, registered, query.rows["yaw"].to_numpy())
