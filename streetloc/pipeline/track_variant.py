"""The ``track_variant@<variant>`` stages: one robustness variant's drive tracked, in every mode
its ``localize_variant`` stage ran again, on the variant drive's own odometry.

The filter is the ``track`` stage's; the nearest views are the ones ``localize_variant@<variant>``
wrote, the ICP targets the ``localize`` stage's. The tracked modes not run again answer as
on the clear drive (the ``track`` stage's tables). The metrics have the keys of
``metrics.json``, the tracked modes as ``<mode>@tracked``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.config.params import Params
from streetloc.core.io import InputError, atomic_write_text, to_json
from streetloc.core.protocols import DriveFrames
from streetloc.core.stage_times import log_variant_done
from streetloc.core.variant_files import NEIGHBOURS_MODES, VariantRecording, saved_table
from streetloc.evaluation.tables import table_metrics
from streetloc.imaging.image_files import read_index
from streetloc.place.modes import ICP_TARGETS, TRACKED_MODES, read_mode_listing
from streetloc.tracking.bayes_filter import TrackSpec
from streetloc.tracking.drive_tracking import read_neighbours, track_all


def read_variant_neighbours(neighbours_dir: Path, query_frames: np.ndarray, map_frames: np.ndarray
                            ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The nearest views ``localize_variant`` saved, by mode, in the order it ran them."""
    modes = read_mode_listing(neighbours_dir / NEIGHBOURS_MODES, "localize_variant")
    return {m: read_neighbours(neighbours_dir / f"{m}.npz", query_frames, map_frames) for m in modes}


def run_track_variant_stage(params: Params, name: str, raw_dir: Path, images_dir: Path, index_dir: Path,
                            tracked_dir: Path, variant_dir: Path, modes_file: Path, neighbours_dir: Path,
                            out_json: Path) -> None:
    """``out_json`` (``reports/robustness_tracked/<name>.json``): every tracked mode's metrics on
    the variant, as ``<mode>@tracked``."""
    start = time.perf_counter()
    recording = VariantRecording(variant_dir, modes_file)
    recording.read_modes()  # checked: the recording is whole
    clear_raw = raw_dir / "query"
    for path in [raw_dir / "map" / "sensors.json", clear_raw / "poses.csv", recording.images / "index.csv"]:
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate and record_variant stages first)")
    sensors = json.loads((raw_dir / "map" / "sensors.json").read_text())
    database = DriveFrames(read_index(images_dir, "map"), raw_dir / "map", images_dir / "map")
    query = DriveFrames(pd.read_csv(recording.images / "index.csv"), recording.raw, recording.images)
    near = read_variant_neighbours(neighbours_dir, query.rows["frame"].to_numpy(),
                                   database.rows["frame"].to_numpy())
    poses_path = (recording.raw if (recording.raw / "poses.csv").is_file() else clear_raw) / "poses.csv"
    targets = index_dir / f"drives_{ICP_TARGETS}.npz"
    if not targets.is_file():
        raise InputError(f"{targets}: missing (run the localize stage first)")
    tracked = track_all(database, query, pd.read_csv(poses_path), near,
                        TrackSpec(**params.track.model_dump()), sensors, targets, True, poses_path)
    for mode in TRACKED_MODES:
        if mode not in tracked:
            tracked[mode] = saved_table(tracked_dir / f"{mode}.csv", "track")
    atomic_write_text(out_json, to_json({f"{mode}@tracked": table_metrics(tracked[mode])
                                         for mode in TRACKED_MODES}))
    log_variant_done("track_variant", name, time.perf_counter() - start, params.robustness.variants)
