"""The ``track`` stage: every distance mode filtered over the query drive
(:mod:`streetloc.tracking.drive_tracking`), the tracked tables and the TUM trajectories."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pandas as pd

from streetloc.core.io import InputError, atomic_dir, atomic_write_text
from streetloc.core.protocols import DriveFrames
from streetloc.imaging.image_files import read_index
from streetloc.place.localizer import trajectory_tum
from streetloc.place.modes import DISTANCE_MODES, ICP_TARGETS, modes_for_sensors
from streetloc.tracking.bayes_filter import TrackSpec
from streetloc.tracking.drive_tracking import has_odometry, read_neighbours, track_all, tracking_summary

log = logging.getLogger(__name__)


def run_track_stage(spec: TrackSpec, raw_dir: Path, images_dir: Path, queries_dir: Path,
                    neighbours_dir: Path, features_dir: Path, tracked_dir: Path,
                    trajectories_dir: Path, recorded: tuple[str, ...] = ("lidar", "camera")) -> None:
    """For the modes the drives' ``recorded`` sensors allow, the ``drives`` protocol tracked per
    mode (``tracked_dir/<mode>.csv``; none where the query drive has no odometry at all, a
    recorded drive read without) and the TUM trajectories of every single-frame
    (``<mode>.tum``) and tracked (``tracked_<mode>.tum``) mode."""
    db, queries = read_index(images_dir, "map"), read_index(images_dir, "query")
    modes = modes_for_sensors(recorded)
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
                                        db["frame"].to_numpy())
                  for name in DISTANCE_MODES if name in modes}
    targets = features_dir / f"drives_{ICP_TARGETS}.npz"
    if not targets.is_file():
        raise InputError(f"{targets}: missing (run the localize stage first)")
    tables: dict = {}
    if has_odometry(poses["query"]):
        tables = track_all(DriveFrames(db, raw_dir / "map"), DriveFrames(queries, raw_dir / "query"),
                           poses["query"],
                           neighbours, spec, sensors, targets, True, raw_dir / "query" / "poses.csv")
    else:
        log.info("the query drive has no odometry (%s): nothing tracked", raw_dir / "query" / "poses.csv")
    with atomic_dir(tracked_dir) as tmp_k, atomic_dir(trajectories_dir) as tmp_t:
        for name, table in tables.items():
            atomic_write_text(tmp_k / f"{name}.csv", table.to_csv(index=False, float_format="%.6f"))
            atomic_write_text(tmp_t / f"tracked_{name}.tum",
                              trajectory_tum(table, poses["query"], poses["map"]))
            acc = (table["pred_street"] == table["true_street"]).mean()
            log.info("tracked %s: street accuracy %.3f, mean error %.2f m, first fix %.1f m", name, acc,
                     table["error_m"].mean(), tracking_summary(table)["first_fix_m"])
        for name in modes:
            path = queries_dir / f"drives_{name}.csv"
            if not path.is_file():
                raise InputError(f"{path}: missing (run the localize stage first)")
            atomic_write_text(tmp_t / f"{name}.tum",
                              trajectory_tum(pd.read_csv(path), poses["query"], poses["map"]))
