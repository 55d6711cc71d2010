"""Localize a drive recorded elsewhere against the pipeline's map, models and indexes.

A recorded drive is a directory in the format ``simulate`` writes:

* ``poses.csv`` with at least ``frame`` and ``time_s``; optional ground truth ``x``, ``y``,
  ``yaw`` (world frame of the map, m and rad) and ``street`` (all four, or none; positions
  without a street are read as no ground truth); optional
  odometry ``odom_x``, ``odom_y``, ``odom_yaw`` (the drive's own frame) with ``segment``
  (a continuous recording; absent: one segment);
* per frame ``lidar/<frame:06d>.pcd`` (x y z in the LiDAR frame) and/or ``rgb/<frame:06d>.png``
  and ``depth/<frame:06d>.png`` (16-bit, millimetres), as the modes asked for need them;
* ``sensors.json`` (camera intrinsics and mounts, LiDAR pattern); absent: the map's, i.e. the
  same sensor rig as the map robot's.

The drive's frames become the images its modes read (as the ``images`` stage makes them),
are matched against the ``localize`` stage's saved map indexes (``data/features``), and,
where the drive has odometry, tracked over the drive (``streetloc.tracking.drive_tracking``). Written under
the output directory: ``queries/<mode>.csv`` and ``tracked/<mode>.csv`` (the per-query
tables of the pipeline), ``trajectories/<mode>.tum`` and ``tracked_<mode>.tum``, and, where
the drive has ground truth, ``metrics.json`` (the keys of ``reports/metrics.json``).

    python -m streetloc.datasets.recorded DRIVE_DIR --out OUT_DIR [--modes lidar,depth25d,...]

run in the project's directory after ``dvc repro track``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from streetloc.config.params import Params, load_params_or_exit
from streetloc.core.io import (
    InputError,
    atomic_dir,
    atomic_write_text,
    read_depth_png,
    read_pcd,
    read_rgb_png,
    to_json,
    write_rgb_png,
)
from streetloc.core.protocols import DriveFrames
from streetloc.evaluation.tables import table_metrics
from streetloc.imaging.frames import frame_images, image_specs
from streetloc.imaging.image_files import read_index
from streetloc.imaging.kinds import kind_sensor
from streetloc.place.localizer import localize_all, trajectory_tum
from streetloc.place.modes import DISTANCE_MODES, ICP_TARGETS, MODES, base_modes
from streetloc.tracking.bayes_filter import TrackSpec
from streetloc.tracking.drive_tracking import track_all

REQUIRED = ("frame", "time_s")
GROUND_TRUTH = ("x", "y", "yaw", "street")
ODOMETRY = ("odom_x", "odom_y", "odom_yaw")
DEFAULT_MODES = ("lidar", "lidar_icp", "depth25d", "depth25d_icp", "scancontext")


def read_recorded_poses(drive_dir: Path) -> tuple[pd.DataFrame, bool, bool]:
    """The drive's ``poses.csv`` (checked), and whether it has ground truth and odometry."""
    path = drive_dir / "poses.csv"
    if not path.is_file():
        raise InputError(f"{path}: missing (a recorded drive needs poses.csv with {', '.join(REQUIRED)})")
    try:
        poses = pd.read_csv(path)
    except (ValueError, pd.errors.ParserError) as exc:
        raise InputError(f"{path}: not a readable CSV ({exc})") from None
    missing = [c for c in REQUIRED if c not in poses.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
    has = {c: c in poses.columns for c in GROUND_TRUTH + ODOMETRY}
    truth, odometry = all(has[c] for c in GROUND_TRUTH), all(has[c] for c in ODOMETRY)
    # Positions with no street (a KITTI sequence read by streetloc.datasets.import_kitti): no
    # street to score against, so localized as a drive without ground truth.
    positions_only = all(has[c] for c in GROUND_TRUTH if c != "street") and not has["street"]
    if any(has[c] for c in GROUND_TRUTH) and not truth and not positions_only:
        raise InputError(f"{path}: ground truth needs all of {', '.join(GROUND_TRUTH)}; missing "
                         f"{', '.join(c for c in GROUND_TRUTH if not has[c])}")
    if any(has[c] for c in ODOMETRY) and not odometry:
        raise InputError(f"{path}: odometry needs all of {', '.join(ODOMETRY)}; missing "
                         f"{', '.join(c for c in ODOMETRY if not has[c])}")
    needed = list(REQUIRED) + (list(GROUND_TRUTH) if truth else []) + (list(ODOMETRY) if odometry else [])
    if poses[needed].isna().any().any():
        bad = int(poses.index[poses[needed].isna().any(axis=1)][0])
        raise InputError(f"{path}: empty values in row {bad}")
    if not poses["frame"].is_unique:
        raise InputError(f"{path}: frame numbers repeat")
    if odometry and "segment" not in poses.columns:
        poses["segment"] = 0
    return poses, truth, odometry


def _queries(poses: pd.DataFrame, truth: bool) -> pd.DataFrame:
    """The per-query rows localize reads; NaN truth where the drive has none."""
    q = pd.DataFrame({"frame": poses["frame"].astype(int), "time_s": poses["time_s"]})
    for c in ("x", "y", "yaw", "street"):
        q[c] = poses[c].to_numpy() if truth else np.nan
    q["s_m"] = poses["s_m"].to_numpy() if "s_m" in poses.columns else np.nan
    return q


def read_checked_pcd(path: Path) -> np.ndarray:
    """A PCD from elsewhere, checked against its own header and holding at least one point."""
    pts = read_pcd(path)
    if not len(pts):
        raise InputError(f"{path}: corrupt point cloud (no points)")
    return pts


def _frame(drive_dir: Path, frame: int, sensors: set[str]):
    name = f"{frame:06d}"
    points = rgb = depth = None
    if "lidar" in sensors:
        points = read_checked_pcd(drive_dir / "lidar" / f"{name}.pcd")
    if "camera" in sensors:
        rgb = read_rgb_png(drive_dir / "rgb" / f"{name}.png")
        depth = read_depth_png(drive_dir / "depth" / f"{name}.png")
    return points, rgb, depth


def localize_recorded_drive(drive_dir: Path, out_dir: Path, params: Params, modes: tuple[str, ...],
                            project: Path = Path(".")) -> dict:
    """Everything the module docstring lists, written atomically under ``out_dir``; returns the
    metrics (empty without ground truth)."""
    unknown = [m for m in modes if m not in MODES or m == "oracle"]
    if unknown:
        raise ValueError(f"unknown mode(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(m for m in MODES if m != 'oracle')}")
    modes = tuple(dict.fromkeys([b for m in modes for b in base_modes(m)] + list(modes)))
    poses, truth, odometry = read_recorded_poses(drive_dir)
    data = project / "data"
    raw, images, features = data / "raw", data / "images", data / "features"
    own = drive_dir / "sensors.json"
    sensors_path = own if own.is_file() else raw / "map" / "sensors.json"
    if not sensors_path.is_file():
        raise InputError(f"{sensors_path}: missing (run the pipeline first, or give the drive its "
                         "sensors.json)")
    sensors = json.loads(sensors_path.read_text())
    db = read_index(images, "map")
    map_poses = pd.read_csv(raw / "map" / "poses.csv")
    kinds = tuple(dict.fromkeys(MODES[m].query for m in modes if MODES[m].query))
    needed = {kind_sensor(k) for k in kinds} | {"lidar" for m in modes if MODES[m].kind == "scancontext"}
    needed |= {("camera" if MODES[m].cloud == "depth" else "lidar") for m in modes if MODES[m].kind == "icp"}
    specs = image_specs(params.images, sensors)
    queries = _queries(poses, truth)
    with atomic_dir(out_dir) as tmp:
        for kind in kinds:
            (tmp / "images" / kind).mkdir(parents=True)
        for frame in tqdm(queries["frame"], desc=f"images {drive_dir.name}", unit="frame", disable=None):
            points, rgb, depth = _frame(drive_dir, int(frame), needed)
            for kind, img in frame_images(points, rgb, depth, specs, kinds).items():
                write_rgb_png(tmp / "images" / kind / f"{int(frame):06d}.png", img)
        near: dict = {}
        database = DriveFrames(db, raw / "map", images / "map")
        query = DriveFrames(queries, drive_dir, tmp / "images")
        tables = localize_all(database, query, project / "models", "drives", params.localize, sensors,
                              features,
                              reuse_indexes=True, modes=modes, neighbours=near)
        tracked = {}
        if odometry:
            near = {m: v for m, v in near.items() if m in DISTANCE_MODES}
            tracked = track_all(database, query, poses, near, TrackSpec(**params.track.model_dump()),
                                sensors, features / f"drives_{ICP_TARGETS}.npz", True,
                                drive_dir / "poses.csv")
        metrics: dict = {}
        for folder, group, prefix in (("queries", tables, ""), ("tracked", tracked, "tracked_")):
            if group:
                (tmp / folder).mkdir()
            for name, table in group.items():
                if not truth:  # no truth: no error columns that would read as figures
                    table = table.drop(columns=["true_street", "true_x", "true_y", "error_m", "yaw_error_deg",
                                                "top1_true_distance_m"])
                atomic_write_text(tmp / folder / f"{name}.csv",
                                  table.to_csv(index=False, float_format="%.6f"))
                (tmp / "trajectories").mkdir(exist_ok=True)
                atomic_write_text(tmp / "trajectories" / f"{prefix}{name}.tum",
                                  trajectory_tum(group[name], poses, map_poses))
                if truth:  # from the table as written, as the evaluate stage reads it
                    key = "drives" if folder == "queries" else "drives_tracked"
                    written = pd.read_csv(tmp / folder / f"{name}.csv")
                    metrics.setdefault(key, {})[name] = table_metrics(written)
        if truth:
            atomic_write_text(tmp / "metrics.json", to_json(metrics))
    return metrics


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m streetloc.datasets.recorded", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("drive_dir", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--modes", default=",".join(DEFAULT_MODES))
    ap.add_argument("--params", default="params.yaml")
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    try:
        metrics = localize_recorded_drive(args.drive_dir, args.out, params, tuple(args.modes.split(",")))
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    for key, group in metrics.items():
        for name, m in group.items():
            print(f"{key} / {name}: street accuracy {m['street_accuracy']:.3f}, MED {m['med_m']:.2f} m")


if __name__ == "__main__":
    main()
