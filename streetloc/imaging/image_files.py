"""The images stage's outputs read back: a drive's ``index.csv`` and its image files."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from streetloc.core.io import InputError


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
