"""The ``localize`` stage: every mode under every protocol → per-query tables, the map's
indexes (read again by the robustness sweep) and each mode's nearest views (read by ``track``)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from streetloc.cnn.network import (
    set_deterministic,
)
from streetloc.config.params import LocalizeParams, TrainParams
from streetloc.core.io import (
    InputError,
    atomic_dir,
    atomic_write_text,
)
from streetloc.core.protocols import PROTOCOLS, DriveFrames, protocol_frames
from streetloc.imaging.image_files import read_index
from streetloc.place.localizer import localize_all, write_neighbours

log = logging.getLogger(__name__)


def run_localize_stage(p: LocalizeParams, tp: TrainParams, raw_dir: Path, images_dir: Path,
                       models_dir: Path, queries_dir: Path, index_dir: Path, neighbours_dir: Path) -> None:
    """Per-query tables of every mode and protocol; the ``drives`` protocol's map indexes
    under ``index_dir`` (read again by the robustness stages) and its modes' nearest views
    under ``neighbours_dir`` (read by the track stage)."""
    set_deterministic(tp.seed, tp.threads)
    map_index, query_index = read_index(images_dir, "map"), read_index(images_dir, "query")
    for drive in ("map", "query"):
        path = raw_dir / drive / "poses.csv"
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate stage first)")
    if not (raw_dir / "map" / "sensors.json").is_file():
        raise InputError(f"{raw_dir / 'map' / 'sensors.json'}: missing (run the simulate stage first)")
    sensors = json.loads((raw_dir / "map" / "sensors.json").read_text())
    with atomic_dir(queries_dir) as tmp_q, atomic_dir(index_dir) as tmp_i, \
            atomic_dir(neighbours_dir) as tmp_n:
        for protocol in PROTOCOLS:
            db, db_drive, queries, q_drive = protocol_frames(protocol, map_index, query_index,
                                                             tp.split_train_fraction, tp.split_seed)
            near: dict = {}
            tables = localize_all(DriveFrames(db, raw_dir / db_drive, images_dir / db_drive),
                                  DriveFrames(queries, raw_dir / q_drive, images_dir / q_drive),
                                  models_dir, protocol, p, sensors, tmp_i if protocol == "drives" else None,
                                  neighbours=near if protocol == "drives" else None)
            for name, table in tables.items():
                atomic_write_text(tmp_q / f"{protocol}_{name}.csv",
                                  table.to_csv(index=False, float_format="%.6f"))
                acc = (table["pred_street"] == table["true_street"]).mean()
                log.info("%s / %s: %d queries, street accuracy %.3f, mean error %.2f m", protocol, name,
                         len(table), acc, table["error_m"].mean())
            for name, arrays in near.items():
                write_neighbours(tmp_n / f"{protocol}_{name}.npz", queries["frame"].to_numpy(),
                                 db["frame"].to_numpy(), arrays)
