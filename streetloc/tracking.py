"""The ``track`` stage's logic: every distance mode filtered over the query drive.

For each mode that saves its nearest views (``localize``: ``data/neighbours``), the Bayes
filter of :mod:`streetloc.track` runs along each recording segment of the query drive on
the query's wheel odometry; its estimate per frame becomes a per-query table in the same
format as ``localize`` writes (``pred_*`` from the estimate's view, ``vote_street_*`` the
posterior's mass per street, ``top1_*`` the estimate's view). The ICP modes refine the
tracked estimate: ``lidar_icp`` from ``lidar``'s, ``depth25d_icp`` (the camera alone) from
``depth25d``'s, each frame registered from the odometry's prediction of the last kept pose
when it can be (registration tracking, ``icp_followed`` 1), else at the filter's match, else
held on the prediction (``icp_held`` 1): :mod:`streetloc.icptrack`. Trajectories of every
mode, single frame and tracked, go to TUM files.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from streetloc.icptrack import FOLLOWED, HELD, MATCH, FollowResult, FollowSpec, follow_drive
from streetloc.io import InputError, atomic_dir, atomic_write_text, read_npz
from streetloc.localize import (
    DISTANCE_MODES,
    ICP_TARGETS,
    MODES,
    QueryRegistration,
    contiguous_blocks,
    map_icp_targets,
    result_table,
    run_in_threads,
    trajectory_tum,
    wrap_angles,
)
from streetloc.odometry import odometry_increment
from streetloc.refine import icp_spec, plausible_registration, yaw_matrix
from streetloc.track import (
    MapViews,
    TrackSpec,
    first_fix_m,
    forward_increments,
    track_drive,
)
from streetloc.train import read_index

log = logging.getLogger("streetloc.tracking")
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


def query_odometry(query_poses: pd.DataFrame, frames: np.ndarray, path: Path | str = "poses.csv"
                   ) -> pd.DataFrame:
    """The query frames' segment and odometry columns, in ``frames`` order."""
    missing = [c for c in ODOMETRY_COLUMNS if c not in query_poses.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (the wheel odometry)")
    return query_poses.set_index("frame").loc[frames, list(ODOMETRY_COLUMNS)].reset_index()


def tracked_table(views: MapViews, queries: pd.DataFrame, odometry: pd.DataFrame,
                  near: tuple[np.ndarray, np.ndarray], spec: TrackSpec) -> pd.DataFrame:
    """One mode's filtered estimates as a per-query table (``localize.result_table``'s format)."""
    segments = odometry["segment"].to_numpy()
    res = track_drive(views, segments, forward_increments(odometry), near[0], near[1], spec)
    pred_street = views.view_street(res.view)
    top_xy = views.view_xy(res.view)
    table = result_table(queries, res.streets, pred_street, res.xy, views.view_yaw(res.view),
                         res.street_mass, views.frames[res.view % views.n], res.view >= views.n, top_xy,
                         [str(f) for f in views.frames[res.view % views.n]], ["" for _ in res.view])
    table.insert(1, "segment", segments)
    return table


def track_all(db: pd.DataFrame, queries: pd.DataFrame, query_poses: pd.DataFrame,
              neighbours: dict[str, tuple[np.ndarray, np.ndarray]], spec: TrackSpec, db_raw: Path,
              q_raw: Path, sensors: dict, targets_file: Path | None, reuse_targets: bool = True,
              poses_path: Path | str = "poses.csv") -> dict[str, pd.DataFrame]:
    """Tracked tables of every mode in ``neighbours`` and of the ICP modes refining them."""
    views = MapViews.from_poses(db)
    odometry = query_odometry(query_poses, queries["frame"].to_numpy(), poses_path)
    tables = {name: tracked_table(views, queries, odometry, near, spec)
              for name, near in neighbours.items()}
    for name, mode in MODES.items():
        if mode.kind == "icp" and mode.refines in tables:
            tables[name] = tracked_icp_table(tables[mode.refines], db, db_raw, queries, q_raw, odometry,
                                             mode.cloud, sensors, targets_file, reuse_targets, spec)
    return tables


def tracked_icp_table(own: pd.DataFrame, db: pd.DataFrame, db_raw: Path, queries: pd.DataFrame, q_raw: Path,
                      odometry: pd.DataFrame, cloud: str, sensors: dict, targets_file: Path | None,
                      reuse_targets: bool, spec: TrackSpec) -> pd.DataFrame:
    """A tracked ICP mode's table: the query's ``cloud`` registered along the drive
    (:func:`streetloc.icptrack.follow_drive`) from the tracked table ``own``'s estimates.
    A segment (a street's drive) starts afresh, so the segments are followed
    ``spec.icp_threads`` groups at a time, with the same result as one after another."""
    icp = icp_spec(cloud)
    targets = map_icp_targets(db, db_raw, db["frame"].to_numpy(), icp, targets_file, reuse_targets)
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
        registration = QueryRegistration(db, q_raw, icp, targets, cloud, sensors)  # one per thread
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


def run_track_stage(spec: TrackSpec, raw_dir: Path, images_dir: Path, queries_dir: Path,
                    neighbours_dir: Path, features_dir: Path, tracked_dir: Path,
                    trajectories_dir: Path) -> None:
    """The ``drives`` protocol tracked per mode (``tracked_dir/<mode>.csv``) and the TUM
    trajectories of every single-frame (``<mode>.tum``) and tracked (``tracked_<mode>.tum``) mode."""
    db, queries = read_index(images_dir, "map"), read_index(images_dir, "query")
    poses = {}
    for drive in ("map", "query"):
        path = raw_dir / drive / "poses.csv"
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate stage first)")
        poses[drive] = pd.read_csv(path)
    sensors_path = raw_dir / "map" / "sensors.json"
    if not sensors_path.is_file():
        raise InputError(f"{sensors_path}: missing (run the simulate stage first)")
    sensors = json.loads(sensors_path.read_text())
    neighbours = {name: read_neighbours(neighbours_dir / f"drives_{name}.npz", queries["frame"].to_numpy(),
                                        db["frame"].to_numpy()) for name in DISTANCE_MODES}
    targets = features_dir / f"drives_{ICP_TARGETS}.npz"
    if not targets.is_file():
        raise InputError(f"{targets}: missing (run the localize stage first)")
    tables = track_all(db, queries, poses["query"], neighbours, spec, raw_dir / "map", raw_dir / "query",
                       sensors, targets, True, raw_dir / "query" / "poses.csv")
    with atomic_dir(tracked_dir) as tmp_k, atomic_dir(trajectories_dir) as tmp_t:
        for name, table in tables.items():
            atomic_write_text(tmp_k / f"{name}.csv", table.to_csv(index=False, float_format="%.6f"))
            atomic_write_text(tmp_t / f"tracked_{name}.tum",
                              trajectory_tum(table, poses["query"], poses["map"]))
            acc = (table["pred_street"] == table["true_street"]).mean()
            log.info("tracked %s: street accuracy %.3f, mean error %.2f m, first fix %.1f m", name, acc,
                     table["error_m"].mean(), tracking_summary(table)["first_fix_m"])
        for name in MODES:
            path = queries_dir / f"drives_{name}.csv"
            if not path.is_file():
                raise InputError(f"{path}: missing (run the localize stage first)")
            atomic_write_text(tmp_t / f"{name}.tum",
                              trajectory_tum(pd.read_csv(path), poses["query"], poses["map"]))
