"""The ``train_retrieval`` stage: the place descriptor of :mod:`streetloc.cnn.retrieval`, one per
protocol, trained on the protocol's database frames of the map drive only (the whole map drive
for ``drives``, the 70 % split for ``random70``): no query frame enters training."""

from __future__ import annotations

import logging
from pathlib import Path

import pandas as pd

from streetloc.cnn.retrieval import DriveViews, RetrievalConfig, save_descriptor, train_place_descriptor
from streetloc.cnn.training import RETRIEVAL_DIR, retrieval_model_path
from streetloc.config.params import RetrievalParams, TrainParams, params_to_dict
from streetloc.core.io import atomic_dir, atomic_write_text
from streetloc.core.protocols import PROTOCOLS, protocol_frames
from streetloc.imaging.image_files import load_images, read_index

log = logging.getLogger(__name__)

# The retrieval descriptors, by the images they describe (``Mode.source`` of the retrieval modes):
# LiDAR 2.5D against the map's LiDAR 2.5D.
RETRIEVAL_SOURCES = ("lidar25d",)


def training_views(drive_dir: Path, rows: pd.DataFrame, source: str) -> DriveViews:
    """The map drive's views a descriptor trains on. ``lidar25d``: the scans' images, and the
    same turned by 180° (the database's views)."""
    if source == "lidar25d":
        return DriveViews.lidar_scans(load_images(drive_dir, rows, "lidar25d"))
    raise ValueError(f"no retrieval descriptor for {source!r}; allowed: {', '.join(RETRIEVAL_SOURCES)}")


def retrieval_config(p: RetrievalParams, threads: int) -> RetrievalConfig:
    return RetrievalConfig(**p.model_dump(), threads=threads)


def run_train_retrieval_stage(p: RetrievalParams, tp: TrainParams, images_dir: Path, models_dir: Path,
                              curves_dir: Path) -> None:
    """Every protocol's descriptor under ``models_dir / retrieval``, its training curve under
    ``curves_dir``."""
    map_index, query_index = read_index(images_dir, "map"), read_index(images_dir, "query")
    cfg = retrieval_config(p, tp.threads)
    with atomic_dir(models_dir / RETRIEVAL_DIR) as tmp_models, atomic_dir(curves_dir) as tmp_curves:
        for protocol in PROTOCOLS:
            db, db_drive, _, _ = protocol_frames(protocol, map_index, query_index, tp.split_train_fraction,
                                                 tp.split_seed)
            if db_drive != "map":
                raise ValueError(f"protocol {protocol}: its database is not the map drive")
            for source in RETRIEVAL_SOURCES:
                views = training_views(images_dir / db_drive, db, source)
                model, curve = train_place_descriptor(views, db[["x", "y"]].to_numpy(), cfg,
                                                      progress=f"{protocol} / {source}")
                meta = {"protocol": protocol, "source": source, "drive": db_drive,
                        "retrieval": params_to_dict(p), "n_train": len(db),
                        "train_frames": db["frame"].astype(int).tolist(), "final_loss": curve[-1]["loss"]}
                path = retrieval_model_path(models_dir, protocol, source)
                save_descriptor(tmp_models / path.name, model, cfg, meta)
                atomic_write_text(tmp_curves / f"{protocol}_{source}.csv",
                                  pd.DataFrame(curve).to_csv(index=False))
                log.info("%s / %s: %d map frames, %d iterations, final loss %.4f", protocol, source, len(db),
                         len(curve), curve[-1]["loss"])
