"""A recorded KITTI odometry dataset as the pipeline's ``map`` and ``query`` drives
(``data.source: kitti``): what the ``simulate`` stage writes, read from recorded scans.

Two protocols (``data.kitti``):

* ``map`` and ``query`` two sequences: every frame of the one is the database, every frame of
  the other a query;
* one sequence (``query`` = ``map``), split as BEVPlace++ splits KITTI 00: its first
  ``map_frames`` frames are the database, and a later frame is a query where it comes at least
  ``revisit_gap_s`` after the database's last frame and revisits it (a database frame within
  ``revisit_m`` of it in the ground truth: the queries that have a right answer).

The database keeps one frame per ``map_spacing_m`` metres driven, as place-recognition
benchmarks space their databases. The data has no streets: every frame's ``street`` is
:data:`streetloc.core.protocols.NO_STREET`, ``s_m`` the distance driven along its drive, and the
evaluation reports no street accuracy. The queries get the LiDAR odometry of their own scans
(``odometry: kiss-icp``, :mod:`streetloc.datasets.lidar_odometry`; never the ground truth
differenced) for the ``track`` stage. The LiDAR's beam pattern, mount and range come from the
params (``sensors.json``), as the images stage and the ICP read them.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from streetloc.config.params import KittiParams
from streetloc.core.io import InputError, atomic_dir, atomic_write_text, to_json, write_pcd
from streetloc.core.protocols import NO_STREET
from streetloc.datasets.import_kitti import base_pose_rows
from streetloc.datasets.kitti import base_to_lidar, read_kitti_sequence, read_velodyne_bin
from streetloc.datasets.lidar_odometry import kiss_icp_odometry, planar_odometry

log = logging.getLogger(__name__)

DRIVES = ("map", "query")


def kitti_sensors(k: KittiParams) -> dict:
    """The drives' ``sensors.json``: the LiDAR of ``data.kitti`` on a base at the ground under it."""
    lo, hi = k.elevation_deg
    elevations = np.linspace(lo, hi, k.beams) if k.beams > 1 else np.array([lo])
    return {"lidar": {"mount_xyz_base": [0.0, 0.0, k.mount_height_m],
                      "elevation_deg": [round(float(e), 6) for e in elevations],
                      "azimuth_steps": k.azimuth_steps, "min_range_m": k.min_range_m,
                      "max_range_m": k.max_range_m, "frame": "x forward, y left, z up (KITTI velodyne)"},
            "base_height_m": 0.0}


def spaced_rows(xy: np.ndarray, spacing_m: float) -> np.ndarray:
    """Positions of the rows kept one per ``spacing_m`` metres driven: the first row, then each
    row at least that far from the last kept one (0: every row)."""
    if spacing_m <= 0 or len(xy) == 0:
        return np.arange(len(xy))
    kept, last = [0], xy[0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - last)) >= spacing_m:
            kept.append(i)
            last = xy[i]
    return np.array(kept)


def revisit_queries(xy: np.ndarray, times: np.ndarray, map_rows: np.ndarray, first: int,
                    gap_s: float, revisit_m: float) -> np.ndarray:
    """Positions of the one-sequence protocol's queries: frames from ``first`` on, at least
    ``gap_s`` after the frame before ``first`` (the map's end), with a database frame (``map_rows``)
    within ``revisit_m``."""
    from scipy.spatial import cKDTree

    later = np.arange(first, len(xy))
    later = later[times[later] >= times[first - 1] + gap_s]
    if not len(later):
        return later
    dist, _ = cKDTree(xy[map_rows]).query(xy[later])
    return later[dist <= revisit_m]


def _distance_driven(xy: np.ndarray) -> np.ndarray:
    steps = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(steps)])


def _drive_rows(poses: pd.DataFrame, rows: np.ndarray, times: np.ndarray, segments: np.ndarray
                ) -> pd.DataFrame:
    """The drive's ``poses.csv`` rows (renumbered frames) of the sequence positions ``rows``."""
    out = pd.DataFrame({"frame": np.arange(len(rows)), "time_s": times[rows]})
    out = pd.concat([out, poses.iloc[rows].reset_index(drop=True)], axis=1)
    out["street"] = NO_STREET
    out["street_name"] = "none"
    out["s_m"] = _distance_driven(out[["x", "y"]].to_numpy())
    out["condition"] = "recorded"
    out["segment"] = segments[rows]
    out["source_frame"] = rows
    return out


def _odometry(scans: list[Path], segments: np.ndarray, k: KittiParams, t_base_velo: np.ndarray) -> np.ndarray:
    points = [read_velodyne_bin(p)[0] for p in tqdm(scans, desc="odometry scans", unit="scan", leave=False,
                                                     disable=None)]
    t_seg = kiss_icp_odometry(points, segments, k.max_range_m, k.min_range_m, k.voxel_size_m)
    return planar_odometry(t_seg, t_base_velo)


def read_kitti_drives(k: KittiParams, raw_dir: Path) -> dict[str, pd.DataFrame]:
    """``raw_dir/map`` and ``raw_dir/query`` (replaced atomically as a whole) from the sequences
    under ``k.root/sequences``; returns the two drives' rows. A missing, malformed or
    disagreeing file: an InputError naming it."""
    sequences = Path(k.root) / "sequences"
    if not sequences.is_dir():
        raise InputError(f"{sequences}: missing (data.kitti.root holds sequences/<NN>/, as KITTI's "
                         "odometry benchmark)")
    sensors = kitti_sensors(k)
    t_base_velo = base_to_lidar(sensors)
    read: dict[str, tuple] = {}  # per sequence (one for both drives in the revisit split)
    for name in dict.fromkeys((k.map, k.query)):
        seq = read_kitti_sequence(sequences / name)
        if seq.camera_poses is None:
            raise InputError(f"{seq.root / 'poses.txt'}: missing (the ground truth the evaluation "
                             "scores against)")
        poses = base_pose_rows(seq.lidar_poses() @ np.linalg.inv(t_base_velo))
        segments = seq.segments if seq.segments is not None else np.zeros(len(seq.scans), np.int64)
        read[name] = (seq, poses, segments)
    picked = {"map": read[k.map], "query": read[k.query]}
    one = k.map == k.query
    seq, poses, segments = picked["map"]
    xy = poses[["x", "y"]].to_numpy()
    n_map = (k.map_frames or len(seq.scans) // 2) if one else len(seq.scans)
    if one and not 0 < n_map < len(seq.scans):
        raise InputError(f"{seq.root}: {len(seq.scans)} frames, data.kitti.map_frames {k.map_frames} leaves "
                         "no queries")
    map_rows = spaced_rows(xy[:n_map], k.map_spacing_m)
    if one:
        query_rows = revisit_queries(xy, seq.times, map_rows, n_map, k.revisit_gap_s, k.revisit_m)
        if not len(query_rows):
            raise InputError(f"{seq.root}: no frame after the map's {n_map} revisits it (data.kitti."
                             f"revisit_gap_s {k.revisit_gap_s} s, revisit_m {k.revisit_m} m)")
    else:
        query_rows = np.arange(len(picked["query"][0].scans))
    rows = {"map": map_rows, "query": query_rows}
    tables: dict[str, pd.DataFrame] = {}
    with atomic_dir(raw_dir) as tmp:
        for drive in DRIVES:
            seq, poses, segments = picked[drive]
            table = _drive_rows(poses, rows[drive], seq.times, segments)
            if drive == "query" and k.odometry == "kiss-icp":
                first = int(rows[drive][0])
                odom = _odometry(seq.scans[first:], segments[first:], k, t_base_velo)[rows[drive] - first]
                table["odom_x"], table["odom_y"], table["odom_yaw"] = odom[:, 0], odom[:, 1], odom[:, 2]
            out = tmp / drive
            (out / "lidar").mkdir(parents=True)
            for frame, src in enumerate(tqdm(rows[drive], desc=f"scans {drive}", unit="scan", disable=None)):
                points, reflectance = read_velodyne_bin(seq.scans[int(src)])
                write_pcd(out / "lidar" / f"{frame:06d}.pcd", points, np.round(reflectance * 255.0))
            atomic_write_text(out / "poses.csv", table.to_csv(index=False, float_format="%.6f"))
            atomic_write_text(out / "sensors.json", to_json(sensors))
            atomic_write_text(out / "summary.json", to_json({
                "drive": drive, "source": "kitti", "sequence": seq.root.name, "frames": len(table),
                "first_source_frame": int(rows[drive][0]), "last_source_frame": int(rows[drive][-1]),
                "metres_driven": round(float(table["s_m"].iloc[-1]), 3)}))
            tables[drive] = table
            log.info("%s: %d frames of sequence %s (%.0f m)", drive, len(table), seq.root.name,
                     table["s_m"].iloc[-1])
    return tables


def kitti_reports(tables: dict[str, pd.DataFrame], reports_dir: Path) -> dict:
    """The drives' figure (both paths over the ground plane) and the stage's metrics."""
    from streetloc.core.figures import plt, save_figure

    fig, ax = plt.subplots(figsize=(7, 7))
    for drive, style in (("map", {"color": "0.6", "lw": 3, "label": "map (database)"}),
                         ("query", {"color": "tab:red", "lw": 1, "label": "query"})):
        ax.plot(tables[drive]["x"], tables[drive]["y"], **style)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend()
    ax.set_title("Recorded drives (ground truth)")
    save_figure(fig, reports_dir / "drives.png")
    return {d: {"frames": len(t), "metres_driven": round(float(t["s_m"].iloc[-1]), 3)}
            for d, t in tables.items()}
