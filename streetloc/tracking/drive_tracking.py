"""Every distance mode filtered over a query drive: the tracked per-query tables.

For each mode that saves its nearest views (``localize``: ``data/neighbours``), the Bayes
filter of :mod:`streetloc.tracking.bayes_filter` runs along each recording segment of the query drive on
the query's wheel odometry; its estimate per frame becomes a per-query table in the same
format as ``localize`` writes (``pred_*`` from the estimate's view, ``vote_street_*`` the
posterior's mass per street, ``top1_*`` the estimate's view). The ICP modes refine the
tracked estimate: ``lidar_icp`` from ``lidar``'s, ``depth25d_icp`` (the camera alone) from
``depth25d``'s, each frame registered from the odometry's prediction of the last kept pose
when it can be (registration tracking, ``icp_followed`` 1), else at the filter's match, else
held on the prediction (``icp_held`` 1): :mod:`streetloc.tracking.icp_follow`. Trajectories of every
mode, single frame and tracked, go to TUM files.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from streetloc.core.io import InputError, read_npz
from streetloc.core.protocols import DriveFrames
from streetloc.icp.query_icp import (
    QueryClouds,
    QueryRegistration,
    contiguous_blocks,
    map_icp_targets,
    run_in_threads,
    wrap_angles,
)
from streetloc.icp.registration import icp_spec, plausible_registration, yaw_matrix
from streetloc.place.modes import MODES
from streetloc.place.result_tables import result_table
from streetloc.sim.odometry import odometry_increment
from streetloc.tracking.bayes_filter import MapViews, TrackSpec, first_fix_m, forward_increments, track_drive
from streetloc.tracking.icp_follow import FOLLOWED, HELD, MATCH, FollowResult, FollowSpec, follow_drive

ODOMETRY_COLUMNS = ("segment", "odom_x", "odom_y", "odom_yaw")


def read_neighbours(path: Path, query_frames: np.ndarray, map_frames: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """A mode's saved nearest views (``localize.write_neighbours``), checked against the drives."""
    if not path.is_file():
        raise InputError(f"{path}: missing (run the localize stage first)")
    z = read_npz(path, "nearest views")
    if not {"query_frames", "map_frames", "views", "distances"} <= set(z):
        raise InputError(f"{path}: no saved neighbours (expected query_frames, map_frames, views, distances)")
    if (not np.array_equal(z["query_frames"], query_frames) or not np.array_equal(z["map_frames"], map_frames)
            or z["views"].shape != z["distances"].shape or len(z["views"]) != len(query_frames)):
        raise InputError(f"{path}: its neighbours do not match the map and query drives")
    return z["views"], z["distances"]


def has_odometry(query_poses: pd.DataFrame) -> bool:
    """Whether a drive's poses have any odometry column (all of them are then required)."""
    return any(c in query_poses.columns for c in ODOMETRY_COLUMNS[1:])


def query_odometry(query_poses: pd.DataFrame, frames: np.ndarray, path: Path | str = "poses.csv"
                   ) -> pd.DataFrame:
    """The query frames' segment and odometry columns, in ``frames`` order."""
    missing = [c for c in ODOMETRY_COLUMNS if c not in query_poses.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (the wheel odometry)")
    return query_poses.set_index("frame").loc[frames, list(ODOMETRY_COLUMNS)].reset_index()


def tracked_table(views: MapViews, queries: pd.DataFrame, odometry: pd.DataFrame,
                  near: tuple[np.ndarray, np.ndarray], spec: TrackSpec) -> pd.DataFrame:
    """One mode's filtered estimates as a per-query table (``streetloc.place.result_tables``'s format)."""
    segments = odometry["segment"].to_numpy()
    res = track_drive(views, segments, forward_increments(odometry), near[0], near[1], spec)
    pred_street = views.view_street(res.view)
    top_xy = views.view_xy(res.view)
    top_frame = views.frames[res.view % views.n]
    table = result_table(queries, res.streets, pred_street=pred_street, pred_xy=res.xy,
                         pred_yaw=views.view_yaw(res.view), shares=res.street_mass, top_frame=top_frame,
                         top_turned=res.view >= views.n, top_xy=top_xy,
                         neighbour_frames=[str(f) for f in top_frame], neighbour_dists=["" for _ in res.view])
    table.insert(1, "segment", segments)
    return table


def track_all(database: DriveFrames, query: DriveFrames, query_poses: pd.DataFrame,
              neighbours: dict[str, tuple[np.ndarray, np.ndarray]], spec: TrackSpec, sensors: dict,
              targets_file: Path | None, reuse_targets: bool = True,
              poses_path: Path | str = "poses.csv", clouds: QueryClouds | None = None
              ) -> dict[str, pd.DataFrame]:
    """Tracked tables of every mode in ``neighbours`` and of the ICP modes refining them
    (``clouds``: the query drive's ICP sources, shared with the single-frame ICP modes where
    given, else shared by the tracked ones)."""
    clouds = clouds if clouds is not None else QueryClouds()
    db, queries = database.rows, query.rows
    views = MapViews.from_poses(db)
    odometry = query_odometry(query_poses, queries["frame"].to_numpy(), poses_path)
    tables = {name: tracked_table(views, queries, odometry, near, spec)
              for name, near in neighbours.items()}
    for name, mode in MODES.items():
        if mode.kind == "icp" and not mode.rerank and mode.refines in tables:
            tables[name] = tracked_icp_table(tables[mode.refines], database, query, odometry,
                                             mode.cloud, sensors, targets_file, reuse_targets, spec, clouds)
    return tables


def tracked_icp_table(own: pd.DataFrame, database: DriveFrames, query: DriveFrames, odometry: pd.DataFrame,
                      cloud: str, sensors: dict, targets_file: Path | None, reuse_targets: bool,
                      spec: TrackSpec, clouds: QueryClouds | None = None) -> pd.DataFrame:
    """A tracked ICP mode's table: the query's ``cloud`` registered along the drive
    (:func:`streetloc.tracking.icp_follow.follow_drive`) from the tracked table ``own``'s estimates.
    A segment (a street's drive) starts afresh, so the segments are followed
    ``spec.icp_threads`` groups at a time, with the same result as one after another."""
    db, queries, q_raw = database.rows, query.rows, query.raw
    icp = icp_spec(cloud)
    targets = map_icp_targets(db, database.raw, db["frame"].to_numpy(), icp, targets_file, reuse_targets)
    map_frames = db["frame"].to_numpy()
    map_pose = db[["x", "y", "yaw"]].to_numpy(dtype=float)
    nearest_map = cKDTree(map_pose[:, :2])
    query_frames = queries["frame"].to_numpy()
    top_frame, top_turned = own["top1_frame"].to_numpy(), own["top1_turned"].to_numpy()
    segments = odometry["segment"].to_numpy()
    odom = odometry[["odom_x", "odom_y", "odom_yaw"]].to_numpy(dtype=float)
    own_pose = own[["pred_x", "pred_y", "pred_yaw"]].to_numpy(dtype=float)
    follow = FollowSpec(spec.icp_hold_m, spec.icp_follow_step_m, spec.icp_relocalize_m, icp.max_correction_m,
                        icp.min_fitness)

    def follow_frames(frames: range) -> list[FollowResult]:
        """``follow_drive`` over frames that start a segment and end one."""
        registration = QueryRegistration(db, q_raw, icp, targets, cloud, sensors, clouds)  # one per thread
        first = frames.start

        def register_at(t: int, predicted: np.ndarray):
            # Against the map scan nearest the prediction, from the prediction in that scan's frame.
            i = int(nearest_map.query(predicted[:2])[1])
            forward, left, turn = odometry_increment(*map_pose[i], *predicted)
            init = yaw_matrix(turn)
            init[0, 3], init[1, 3] = forward, left
            result = registration.register(int(query_frames[first + t]), int(map_frames[i]), init)
            if result is None:
                return None
            xy, yaw = registration.world_pose(int(map_frames[i]), result[0])
            return np.array([xy[0], xy[1], yaw]), result[1]

        def register_match(t: int):
            mf = int(top_frame[first + t])
            init = yaw_matrix(math.pi if top_turned[first + t] else 0.0)
            result = registration.register(int(query_frames[first + t]), mf, init)
            if result is None:
                return None
            xy, yaw = registration.world_pose(mf, result[0])
            return np.array([xy[0], xy[1], yaw]), result[1], plausible_registration(result[0], result[1], icp)

        part = slice(frames.start, frames.stop)
        return [follow_drive(segments[part], odom[part], own_pose[part], register_at, register_match, follow)]

    starts = np.flatnonzero(np.r_[True, segments[1:] != segments[:-1]])
    edges = np.r_[starts, len(segments)]
    groups = [range(int(edges[b.start]), int(edges[b.stop]))
              for b in contiguous_blocks(len(starts), spec.icp_threads)]
    parts = run_in_threads(follow_frames, groups, spec.icp_threads)  # never empty: one group at least
    res = FollowResult(*(np.concatenate([getattr(r, field) for r in parts])
                         for field in ("pose", "fitness", "source")))
    out = own.copy()
    out["pred_x"], out["pred_y"], out["pred_yaw"] = res.pose[:, 0], res.pose[:, 1], res.pose[:, 2]
    out["error_m"] = np.linalg.norm(res.pose[:, :2] - out[["true_x", "true_y"]].to_numpy(), axis=1)
    out["yaw_error_deg"] = np.degrees(np.abs(wrap_angles(res.pose[:, 2] - queries["yaw"].to_numpy())))
    out["icp_fitness"] = res.fitness
    out["icp_accepted"] = np.isin(res.source, (MATCH, FOLLOWED)).astype(int)
    out["icp_held"] = (res.source == HELD).astype(int)
    out["icp_followed"] = (res.source == FOLLOWED).astype(int)
    return out


def tracking_summary(table: pd.DataFrame) -> dict[str, float]:
    """``first_fix_m`` of a tracked table (metres before a lasting fix within 5 m)."""
    return {"first_fix_m": round(first_fix_m(table["segment"].to_numpy(),
                                             table[["true_x", "true_y"]].to_numpy(),
                                             table["error_m"].to_numpy()), 6)}
