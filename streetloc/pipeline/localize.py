"""The ``localize`` stage: every mode under every protocol → its matches (the nearest database
views searched, Scan Context's answers, the ICP registrations at the top-1 matches: all that
the vote's K does not change; the ``vote`` stage makes the per-query tables), the map's
indexes (read again by the robustness sweep) and each mode's nearest views (read by ``track``)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from streetloc.cnn.network import (
    set_deterministic,
)
from streetloc.config.params import LocalizeParams, TrainParams
from streetloc.core.io import InputError, atomic_dir
from streetloc.core.protocols import PROTOCOLS, DriveFrames, protocol_frames
from streetloc.imaging.image_files import read_index
from streetloc.place.localizer import match_all, write_neighbours
from streetloc.place.matches import write_matches
from streetloc.place.modes import modes_for_sensors

log = logging.getLogger(__name__)


def run_localize_stage(p: LocalizeParams, tp: TrainParams, raw_dir: Path, images_dir: Path,
                       models_dir: Path, matches_dir: Path, index_dir: Path, neighbours_dir: Path,
                       recorded: tuple[str, ...] = ("lidar", "camera")) -> None:
    """Every mode the drives' ``recorded`` sensors allow (:func:`modes_for_sensors`): its
    matches under every protocol (``matches_dir/<protocol>_<mode>.npz``); the
    ``drives`` protocol's map indexes under ``index_dir`` (read again by the robustness stages)
    and its modes' nearest views under ``neighbours_dir`` (read by the track stage)."""
    set_deterministic(tp.seed, tp.threads)
    map_index, query_index = read_index(images_dir, "map"), read_index(images_dir, "query")
    for drive in ("map", "query"):
        path = raw_dir / drive / "poses.csv"
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate stage first)")
    if not (raw_dir / "map" / "sensors.json").is_file():
        raise InputError(f"{raw_dir / 'map' / 'sensors.json'}: missing (run the simulate stage first)")
    sensors = json.loads((raw_dir / "map" / "sensors.json").read_text())
    with atomic_dir(matches_dir) as tmp_m, atomic_dir(index_dir) as tmp_i, \
            atomic_dir(neighbours_dir) as tmp_n:
        for protocol in PROTOCOLS:
            db, db_drive, queries, q_drive = protocol_frames(protocol, map_index, query_index,
                                                             tp.split_train_fraction, tp.split_seed)
            near: dict = {}
            matches = match_all(DriveFrames(db, raw_dir / db_drive, images_dir / db_drive),
                                DriveFrames(queries, raw_dir / q_drive, images_dir / q_drive),
                                models_dir, protocol, p, sensors, tmp_i if protocol == "drives" else None,
                                neighbours=near if protocol == "drives" else None,
                                modes=modes_for_sensors(recorded))
            write_matches(tmp_m, f"{protocol}_", matches)
            log.info("%s: %d queries matched in %d modes", protocol, len(queries), len(matches))
            for name, arrays in near.items():
                write_neighbours(tmp_n / f"{protocol}_{name}.npz", queries["frame"].to_numpy(),
                                 db["frame"].to_numpy(), arrays)
