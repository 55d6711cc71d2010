"""The ``train`` stage's logic: one Table I CNN per image source and protocol.

Sources: ``lidar25d`` (the paper's training images; the ``paper`` and ``lidar``
modes), ``fusion`` (the ``rgbd`` mode) and ``lidar25d_fov`` (the LiDAR map cut
to the camera's view, for the camera-only ``depth25d`` mode). Each CNN is
trained on the protocol's database frames only: the whole map drive for
``drives``, the 70 % split for ``random70``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from streetloc.cnn import TrainConfig, save_model, train_cnn
from streetloc.io import InputError, atomic_dir, atomic_write_text
from streetloc.params import TrainParams, params_to_dict
from streetloc.protocols import PROTOCOLS, labels_for, protocol_frames

log = logging.getLogger("streetloc.train")
SOURCES = ("lidar25d", "fusion", "lidar25d_fov")


def read_index(images_dir: Path, drive: str) -> pd.DataFrame:
    path = images_dir / drive / "index.csv"
    if not path.is_file():
        raise InputError(f"{path}: missing (run the images stage first)")
    return pd.read_csv(path)


def load_images(drive_dir: Path, rows: pd.DataFrame, kind: str) -> np.ndarray:
    """(n, 224, 224, 3) uint8 images of ``kind`` for the rows' frames, in row order, from a
    drive's image folder (``data/images/<drive>``)."""
    out = np.empty((len(rows), 224, 224, 3), np.uint8)
    for i, frame in enumerate(rows["frame"].astype(int)):
        path = drive_dir / kind / f"{frame:06d}.png"
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None or img.shape != (224, 224, 3):
            raise InputError(f"{path}: missing or not a 224×224 RGB image")
        out[i] = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return out


def model_path(models_dir: Path, protocol: str, source: str) -> Path:
    return models_dir / f"{protocol}_{source}.pt"


def run_train_stage(p: TrainParams, images_dir: Path, models_dir: Path, curves_dir: Path) -> None:
    cfg = TrainConfig(p.epochs, p.batch_size, p.learning_rate, p.momentum, p.seed, p.threads)
    map_index, query_index = read_index(images_dir, "map"), read_index(images_dir, "query")
    with atomic_dir(models_dir) as tmp_models, atomic_dir(curves_dir) as tmp_curves:
        for protocol in PROTOCOLS:
            db, db_drive, _, _ = protocol_frames(protocol, map_index, query_index, p.split_train_fraction,
                                                 p.split_seed)
            labels = labels_for(db, p.labels, p.place_m)
            classes = sorted(set(labels))
            y = np.searchsorted(classes, labels)
            for source in SOURCES:
                images = load_images(images_dir / db_drive, db, source)
                model, curve = train_cnn(images, y, len(classes), cfg)
                meta = {"protocol": protocol, "source": source, "train": params_to_dict(p),
                        "n_train": len(db), "final_loss": curve[-1]["loss"]}
                save_model(model_path(tmp_models, protocol, source), model, classes, meta)
                atomic_write_text(tmp_curves / f"{protocol}_{source}.csv",
                                  pd.DataFrame(curve).to_csv(index=False))
                log.info("%s / %s: %d images, %d classes, %d iterations, final loss %.4f, accuracy %.3f",
                         protocol, source, len(db), len(classes), len(curve), curve[-1]["loss"],
                         curve[-1]["accuracy"])
