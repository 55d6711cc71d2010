"""The ``train`` stage: one Table I CNN per image source and protocol (:mod:`streetloc.cnn.training`).

The six CNNs are independent tasks of the executor, each with ``train.threads`` torch threads
and seeding torch itself, so a CNN does not depend on which process trains it or after what."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.cnn.network import save_model
from streetloc.cnn.training import SOURCES, TABLE1_DIR, model_path, train_source
from streetloc.config.params import ExecutorParams, ImagesParams, TrainParams, params_to_dict
from streetloc.core.executor import open_executor
from streetloc.core.io import atomic_dir, atomic_write_text
from streetloc.core.protocols import PROTOCOLS, labels_for, protocol_frames
from streetloc.imaging.image_files import read_index
from streetloc.imaging.kinds import drive_kinds

log = logging.getLogger(__name__)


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
    path = task.models_dir / model_path(Path(), task.protocol, task.source).name
    save_model(path, model, task.classes, meta)
    atomic_write_text(task.curves_dir / f"{task.protocol}_{task.source}.csv",
                      pd.DataFrame(curve).to_csv(index=False))
    last = curve[-1]
    return (f"{task.protocol} / {task.source}: {len(task.db)} images, {len(task.classes)} classes, "
            f"{len(curve)} iterations, final loss {last['loss']:.4f}, accuracy {last['accuracy']:.3f}")


def run_train_stage(p: TrainParams, images_dir: Path, models_dir: Path, curves_dir: Path,
                    executor: ExecutorParams | None = None,
                    sensors: tuple[str, ...] = ("lidar", "camera")) -> None:
    """Every CNN of an image source that drives recorded with ``sensors`` have, under
    ``models_dir / table1``, on ``executor`` (None: local processes, here one after another)."""
    sources = tuple(s for s in SOURCES if s in drive_kinds("map", ImagesParams(), sensors))
    with open_executor(executor) as ex:
        map_index, query_index = read_index(images_dir, "map"), read_index(images_dir, "query")
        with atomic_dir(models_dir / TABLE1_DIR) as tmp_models, atomic_dir(curves_dir) as tmp_curves:
            ex.check_shared(tmp_models)
            tasks = []
            for protocol in PROTOCOLS:
                db, db_drive, _, _ = protocol_frames(protocol, map_index, query_index, p.split_train_fraction,
                                                     p.split_seed)
                labels = labels_for(db, p.labels, p.place_m)
                classes = sorted(set(labels))
                y = np.searchsorted(classes, labels)
                tasks += [_TrainTask(p, protocol, source, images_dir / db_drive, db, y, classes, tmp_models,
                                     tmp_curves) for source in sources]
            workers = 1 if ex.client is None else len(tasks)  # local: serial; a cluster: as it allows
            for line in ex.map(_train_task, tasks, workers, "train", unit="CNN"):
                log.info("%s", line)
