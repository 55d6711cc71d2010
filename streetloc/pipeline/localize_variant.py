"""The ``localize_variant@<variant>`` stages: one robustness variant's recording matched one
frame at a time in every mode against the unchanged clear map.

The map's indexes are the ``localize`` stage's (``data/features``), the models those of the
``drives`` protocol. A mode whose query recording is byte-identical to the clear drive's
would answer exactly as it did there: only the modes the variant's modes file names under
``run`` are matched again. Their matches (all of their answers that the vote's K does not
change, as the ``localize`` stage writes them) go to ``robustness_summary``, which votes;
their nearest views to the ``track_variant@<variant>`` stage, which tracks them. Neither
reads ``localize.k``, so an experiment over K runs none of these stages.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd

from streetloc.cnn.network import set_deterministic
from streetloc.config.params import Params
from streetloc.core.io import InputError, atomic_dir, atomic_write_text, to_json
from streetloc.core.protocols import DriveFrames
from streetloc.core.stage_times import log_variant_done
from streetloc.core.variant_files import NEIGHBOURS_MODES, VariantRecording
from streetloc.icp.query_icp import QueryClouds
from streetloc.imaging.image_files import read_index
from streetloc.place.localizer import match_all, write_neighbours
from streetloc.place.matches import write_matches


def run_localize_variant_stage(params: Params, name: str, raw_dir: Path, images_dir: Path, models_dir: Path,
                               index_dir: Path, variant_dir: Path, modes_file: Path, neighbours_dir: Path,
                               matches_dir: Path) -> None:
    """``matches_dir``: the matches of the modes run again (``<mode>.npz`` and ``modes.json``, as
    the ``localize`` stage writes them); ``neighbours_dir``: the nearest views of the distance
    modes among them (``<mode>.npz``) and their names, in order."""
    start = time.perf_counter()
    set_deterministic(params.train.seed, params.train.threads)
    recording = VariantRecording(variant_dir, modes_file)
    rerun = tuple(recording.read_modes()["run"])
    for path in [raw_dir / "map" / "sensors.json", recording.images / "index.csv"]:
        if not path.is_file():
            raise InputError(f"{path}: missing (run the simulate and record_variant stages first)")
    sensors = json.loads((raw_dir / "map" / "sensors.json").read_text())
    database = DriveFrames(read_index(images_dir, "map"), raw_dir / "map", images_dir / "map")
    query = DriveFrames(pd.read_csv(recording.images / "index.csv"), recording.raw, recording.images)
    near: dict = {}
    clouds = QueryClouds()  # the variant drive's ICP sources, shared by its ICP modes
    matches = match_all(database, query, models_dir, "drives", params.localize, sensors, index_dir,
                        reuse_indexes=True, modes=rerun, neighbours=near, clouds=clouds)
    with atomic_dir(matches_dir) as tmp_m, atomic_dir(neighbours_dir) as tmp_n:
        write_matches(tmp_m, "", matches)
        for mode, arrays in near.items():
            write_neighbours(tmp_n / f"{mode}.npz", query.rows["frame"].to_numpy(),
                             database.rows["frame"].to_numpy(), arrays)
        atomic_write_text(tmp_n / NEIGHBOURS_MODES, to_json(list(near)))
    log_variant_done("localize_variant", name, time.perf_counter() - start, params.robustness.variants)
