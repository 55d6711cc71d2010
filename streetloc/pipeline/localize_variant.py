"""The ``localize_variant@<variant>`` stages: one robustness variant's recording localized in
every mode against the unchanged clear map, and tracked.

The map's indexes are the ``localize`` stage's (``data/features``), the models those of the
``drives`` protocol, the filter the ``track`` stage's on the variant drive's own odometry. A
mode whose query recording is byte-identical to the clear drive's would answer exactly as it
did there, so its per-query table is the ``localize`` (or ``track``) stage's one: only the
modes the variant's modes file names under ``run`` are localized again. The metrics have the keys of
``metrics.json``, the tracked modes as ``<mode>@tracked``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd

from streetloc.cnn.network import set_deterministic
from streetloc.config.params import Params
from streetloc.core.io import InputError, atomic_write_text, to_json
from streetloc.core.protocols import DriveFrames
from streetloc.core.stage_times import log_variant_done
from streetloc.core.variant_files import VariantRecording
from streetloc.evaluation.tables import table_metrics
from streetloc.icp.query_icp import QueryClouds
from streetloc.imaging.image_files import read_index
from streetloc.place.localizer import localize_all
from streetloc.place.modes import ICP_TARGETS, MODES, TRACKED_MODES
from streetloc.tracking.bayes_filter import TrackSpec
from streetloc.tracking.drive_tracking import track_all


def _saved_table(path: Path, stage: str) -> pd.DataFrame:
    if not path.is_file():
        raise InputError(f"{path}: missing (run the {stage} stage first)")
    return pd.read_csv(path)


def run_localize_variant_stage(params: Params, name: str, raw_dir: Path, images_dir: Path, models_dir: Path,
                               index_dir: Path, queries_dir: Path, tracked_dir: Path, variant_dir: Path,
                               modes_file: Path, out_json: Path) -> None:
    """``out_json`` (``reports/robustness/<name>.json``): every mode's metrics on the variant."""
    start = time.perf_counter()
    set_deterministic(params.train.seed, params.train.threads)
    recording = VariantRecording(variant_dir, modes_file)
    rerun = tuple(recording.read_modes()["run"])
    clear_raw = raw_dir / "query"
    for path in [raw_dir / "map" / "sensors.json", clear_raw / "poses.csv", recording.images / "index.csv"]:
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate and record_variant stages first)")
    sensors = json.loads((raw_dir / "map" / "sensors.json").read_text())
    database = DriveFrames(read_index(images_dir, "map"), raw_dir / "map", images_dir / "map")
    query = DriveFrames(pd.read_csv(recording.images / "index.csv"), recording.raw, recording.images)
    near: dict = {}
    clouds = QueryClouds()  # the variant drive's ICP sources, for single-frame and tracked ICP alike
    tables = localize_all(database, query, models_dir, "drives", params.localize, sensors, index_dir,
                          reuse_indexes=True, modes=rerun, neighbours=near, clouds=clouds)
    poses_path = (recording.raw if (recording.raw / "poses.csv").is_file() else clear_raw) / "poses.csv"
    targets = index_dir / f"drives_{ICP_TARGETS}.npz"
    tracked = track_all(database, query, pd.read_csv(poses_path), near,
                        TrackSpec(**params.track.model_dump()), sensors, targets, True, poses_path, clouds)
    for mode in MODES:
        if mode not in tables:
            tables[mode] = _saved_table(queries_dir / f"drives_{mode}.csv", "localize")
    for mode in TRACKED_MODES:
        if mode not in tracked:
            tracked[mode] = _saved_table(tracked_dir / f"{mode}.csv", "track")
    metrics = {mode: table_metrics(tables[mode]) for mode in MODES}
    metrics.update({f"{mode}@tracked": table_metrics(tracked[mode]) for mode in TRACKED_MODES})
    atomic_write_text(out_json, to_json(metrics))
    log_variant_done("localize_variant", name, time.perf_counter() - start, params.robustness.variants)
