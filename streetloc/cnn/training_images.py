"""Training images held in memory or read from a scratch file a mini-batch at a time.

A city's map drive is thousands of 224×224×3 images (150 KB each as uint8; four times that
as the float32 tensor the CNN reads), so training reads them through an :class:`ImageStore`:
:class:`MemoryImages` (a uint8 array, as ``train.load_images`` returns) or
:class:`ScratchFileImages` (``train.stream_images``: the same bytes in a raw file, one
record per image, read with plain file reads, so the process's memory holds one
mini-batch, not the drive). Both give the same bytes, so training gives the same bits.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Protocol

import numpy as np

IMAGE_SHAPE = (224, 224, 3)
_RECORD = int(np.prod(IMAGE_SHAPE))
_ROW = IMAGE_SHAPE[1] * IMAGE_SHAPE[2]


class ImageStore(Protocol):
    def __len__(self) -> int: ...

    def take(self, indices: np.ndarray) -> np.ndarray:
        """(len(indices), 224, 224, 3) uint8: the images at ``indices``, in that order."""

    def rows(self, start: int, stop: int) -> np.ndarray:
        """(n, stop − start, 224, 3) uint8: image rows ``start:stop`` of every image."""


class MemoryImages:
    def __init__(self, images: np.ndarray) -> None:
        if images.dtype != np.uint8 or images.shape[1:] != IMAGE_SHAPE:
            raise ValueError(f"images must be (n, 224, 224, 3) uint8, got {images.shape} {images.dtype}")
        self.images = images

    def __len__(self) -> int:
        return len(self.images)

    def take(self, indices: np.ndarray) -> np.ndarray:
        return self.images[np.asarray(indices, np.int64)]

    def rows(self, start: int, stop: int) -> np.ndarray:
        return np.ascontiguousarray(self.images[:, start:stop])


class ScratchFileImages:
    """Images as consecutive uint8 records in a file (written once by :meth:`write`)."""

    def __init__(self, path: Path, count: int) -> None:
        size = path.stat().st_size
        if size != count * _RECORD:
            raise ValueError(f"{path}: {size} bytes, expected {count} images of {_RECORD}")
        self.path, self.count = path, count

    @classmethod
    def write(cls, path: Path, images: Iterable[np.ndarray]) -> ScratchFileImages:
        count = 0
        with open(path, "wb") as f:
            for img in images:
                if img.dtype != np.uint8 or img.shape != IMAGE_SHAPE:
                    raise ValueError(f"image {count}: must be 224×224×3 uint8, got {img.shape} {img.dtype}")
                f.write(np.ascontiguousarray(img).tobytes())
                count += 1
        return cls(path, count)

    def __len__(self) -> int:
        return self.count

    def take(self, indices: np.ndarray) -> np.ndarray:
        out = np.empty((len(indices), *IMAGE_SHAPE), np.uint8)
        with open(self.path, "rb") as f:
            for i, index in enumerate(np.asarray(indices, np.int64)):
                f.seek(int(index) * _RECORD)
                f.readinto(memoryview(out[i]).cast("B"))
        return out

    def rows(self, start: int, stop: int) -> np.ndarray:
        out = np.empty((self.count, stop - start, *IMAGE_SHAPE[1:]), np.uint8)
        with open(self.path, "rb") as f:
            for i in range(self.count):
                f.seek(i * _RECORD + start * _ROW)
                f.readinto(memoryview(out[i]).cast("B"))
        return out
