"""The ``train`` stage's logic: one Table I CNN per image source and protocol.

Sources: ``lidar25d`` (the paper's training images; the ``paper`` and ``lidar``
modes), ``fusion`` (the ``rgbd`` mode) and ``lidar25d_fov`` (the LiDAR map cut
to the camera's view, for the camera-only ``depth25d`` mode). Each CNN is
trained on the protocol's database frames only: the whole map drive for
``drives``, the 70 % split for ``random70``.

The six CNNs are independent tasks of the executor (:mod:`streetloc.executor`), each
with ``train.threads`` torch threads (oneMKL's sums depend on the thread count) and
seeding torch itself, so a CNN does not depend on which process trains it or after
what. With local processes they run one after another in the stage's own process, as
they always did (in parallel processes each would need its own ``train.threads``
cores); on a Dask cluster, as many at once as its workers allow, with the same bits.
"""

from __future__ import annotations

import logging
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from streetloc.cnn import LocalizationCNN, TrainConfig, save_model, train_cnn
from streetloc.executor import open_executor
from streetloc.imagestore import ScratchFileImages
from streetloc.io import InputError, atomic_dir, atomic_write_text
from streetloc.params import ExecutorParams, TrainParams, params_to_dict
from streetloc.protocols import PROTOCOLS, labels_for, protocol_frames

log = logging.getLogger("streetloc.train")
SOURCES = ("lidar25d", "fusion", "lidar25d_fov")


def read_index(images_dir: Path, drive: str) -> pd.DataFrame:
    path = images_dir / drive / "index.csv"
    if not path.is_file():
        raise InputError(f"{path}: missing (run the images stage first)")
    return pd.read_csv(path)


def iter_images(drive_dir: Path, rows: pd.DataFrame, kind: str) -> Iterator[np.ndarray]:
    """The 224×224×3 uint8 RGB images of ``kind`` for the rows' frames, in row order, from a
    drive's image folder (``data/images/<drive>``), read one at a time."""
    for frame in rows["frame"].astype(int):
        path = drive_dir / kind / f"{frame:06d}.png"
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None or img.shape != (224, 224, 3):
            raise InputError(f"{path}: missing or not a 224×224 RGB image")
        yield cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def load_images(drive_dir: Path, rows: pd.DataFrame, kind: str) -> np.ndarray:
    """(n, 224, 224, 3) uint8: :func:`iter_images` as one array."""
    out = np.empty((len(rows), 224, 224, 3), np.uint8)
    for i, img in enumerate(iter_images(drive_dir, rows, kind)):
        out[i] = img
    return out


def train_source(p: TrainParams, drive_dir: Path, rows: pd.DataFrame, kind: str, labels: np.ndarray,
                 n_classes: int) -> tuple[LocalizationCNN, list[dict]]:
    """One CNN on the rows' images of ``kind``: held in memory, or with
    ``train.stream_images`` copied to a scratch file and read a mini-batch at a time."""
    cfg = TrainConfig(p.epochs, p.batch_size, p.learning_rate, p.momentum, p.seed, p.threads, p.micro_batch)
    if not p.stream_images:
        return train_cnn(load_images(drive_dir, rows, kind), labels, n_classes, cfg)
    with tempfile.TemporaryDirectory(prefix="streetloc_train_") as tmp:
        store = ScratchFileImages.write(Path(tmp) / "images.u8", iter_images(drive_dir, rows, kind))
        return train_cnn(store, labels, n_classes, cfg)


def model_path(models_dir: Path, protocol: str, source: str) -> Path:
    return models_dir / f"{protocol}_{source}.pt"


@dataclass(frozen=True)
class _TrainTask:
    """One CNN: everything it needs, paths included (it writes its model and curve itself)."""

    params: TrainParams
    protocol: str
    source: str
    drive_dir: Path
    db: pd.DataFrame
    y: np.ndarray
    classes: list
    models_dir: Path
    curves_dir: Path


def _train_task(task: _TrainTask) -> str:
    p = task.params
    model, curve = train_source(p, task.drive_dir, task.db, task.source, task.y, len(task.classes))
    meta = {"protocol": task.protocol, "source": task.source, "train": params_to_dict(p),
            "n_train": len(task.db), "final_loss": curve[-1]["loss"]}
    save_model(model_path(task.models_dir, task.protocol, task.source), model, task.classes, meta)
    atomic_write_text(task.curves_dir / f"{task.protocol}_{task.source}.csv",
                      pd.DataFrame(curve).to_csv(index=False))
    last = curve[-1]
    return (f"{task.protocol} / {task.source}: {len(task.db)} images, {len(task.classes)} classes, "
            f"{len(curve)} iterations, final loss {last['loss']:.4f}, accuracy {last['accuracy']:.3f}")


def run_train_stage(p: TrainParams, images_dir: Path, models_dir: Path, curves_dir: Path,
                    executor: ExecutorParams | None = None) -> None:
    """Every CNN, on ``executor`` (None: local processes, here one after another)."""
    with open_executor(executor) as ex:
        map_index, query_index = read_index(images_dir, "map"), read_index(images_dir, "query")
        with atomic_dir(models_dir) as tmp_models, atomic_dir(curves_dir) as tmp_curves:
            ex.check_shared(tmp_models)
            tasks = []
            for protocol in PROTOCOLS:
                db, db_drive, _, _ = protocol_frames(protocol, map_index, query_index, p.split_train_fraction,
                                                     p.split_seed)
                labels = labels_for(db, p.labels, p.place_m)
                classes = sorted(set(labels))
                y = np.searchsorted(classes, labels)
                tasks += [_TrainTask(p, protocol, source, images_dir / db_drive, db, y, classes, tmp_models,
                                     tmp_curves) for source in SOURCES]
            workers = 1 if ex.client is None else len(tasks)  # local: serial; a cluster: as it allows
            for line in ex.map(_train_task, tasks, workers, "train", unit="CNN"):
                log.info("%s", line)
