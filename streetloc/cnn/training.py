"""One Table I CNN per image source and protocol: its training images and its model file.

Sources: ``lidar25d`` (the paper's training images; the ``paper`` and ``lidar``
modes), ``fusion`` (the ``rgbd`` mode) and ``lidar25d_fov`` (the LiDAR map cut
to the camera's view, for the camera-only ``depth25d`` mode). Each CNN is
trained on the protocol's database frames only: the whole map drive for
``drives``, the 70 % split for ``random70``.

The six CNNs are independent tasks of the executor (:mod:`streetloc.core.executor`), each
with ``train.threads`` torch threads (oneMKL's sums depend on the thread count) and
seeding torch itself, so a CNN does not depend on which process trains it or after
what. With local processes they run one after another in the stage's own process, as
they always did (in parallel processes each would need its own ``train.threads``
cores); on a Dask cluster, as many at once as its workers allow, with the same bits.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.cnn.network import LocalizationCNN, TrainConfig, train_cnn
from streetloc.cnn.training_images import ScratchFileImages
from streetloc.config.params import TrainParams
from streetloc.imaging.image_files import iter_images, load_images

SOURCES = ("lidar25d", "fusion", "lidar25d_fov")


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


TABLE1_DIR = "table1"  # under ``models/``: the Table I CNNs (the ``train`` stage's output)
RETRIEVAL_DIR = "retrieval"  # ... the retrieval descriptors (the ``train_retrieval`` stage's)


def model_path(models_dir: Path, protocol: str, source: str) -> Path:
    """The Table I CNN of a protocol and an image source, under ``models_dir`` (``models/``)."""
    return models_dir / TABLE1_DIR / f"{protocol}_{source}.pt"


def retrieval_model_path(models_dir: Path, protocol: str, source: str) -> Path:
    """The retrieval descriptor of a protocol and an image source, under ``models_dir``."""
    return models_dir / RETRIEVAL_DIR / f"{protocol}_{source}.pt"
