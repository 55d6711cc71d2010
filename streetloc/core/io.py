"""Atomic outputs and the file formats other tools open.

Everything a stage writes goes to a temporary sibling first and is renamed
into place when complete, so an interrupted stage never leaves a
half-written artifact that looks valid.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np


class InputError(Exception):
    """A stage input that is missing, empty or corrupt; the message names the file."""


def remove_stale_temporaries(path: Path) -> None:
    """Remove what a killed writer of ``path`` left beside it (its temporary or its
    replaced copy): nothing but one stage writes an output, and DVC runs one at a time."""
    for pattern in (f".{path.name}.tmp-*", f".{path.name}.old-*"):
        for stale in sorted(path.parent.glob(pattern)):
            if stale.is_dir():
                shutil.rmtree(stale, ignore_errors=True)
            else:
                stale.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Yield a temporary directory that replaces ``path`` on success only."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
    try:
        yield tmp
        if path.exists():
            old = path.with_name(f".{path.name}.old-{os.getpid()}")
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old)
        else:
            os.replace(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_write_npz(path: str | Path, **arrays: np.ndarray) -> None:
    """Arrays as an (uncompressed) ``.npz``, written atomically."""
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def read_npz(path: str | Path, what: str) -> dict[str, np.ndarray]:
    """Every array of an ``.npz``; ``InputError`` names a missing or corrupt file (``what`` it
    should hold)."""
    import zipfile

    try:
        with np.load(path) as z:
            return {key: z[key] for key in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: missing or corrupt {what} ({exc})") from None


def to_json(data: Any) -> str:
    return json.dumps(data, indent=2, sort_keys=False) + "\n"


def write_rgb_png(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: cannot write PNG")


def write_depth_png(path: Path, depth_m: np.ndarray) -> None:
    """16-bit PNG in millimetres, 0 = no reading (the TUM RGB-D convention)."""
    mm = np.clip(np.rint(depth_m * 1000.0), 0, 65535).astype(np.uint16)
    if not cv2.imwrite(str(path), mm):
        raise OSError(f"{path}: cannot write PNG")


def read_rgb_png(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{path}: missing or not a readable image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_depth_png(path: Path) -> np.ndarray:
    mm = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if mm is None or mm.dtype != np.uint16 or mm.ndim != 2:
        raise InputError(f"{path}: missing or not a 16-bit single-channel depth PNG")
    return mm.astype(np.float64) / 1000.0


def write_pcd(path: Path, points: np.ndarray, intensity: np.ndarray | None = None) -> None:
    """Binary PCD through Open3D: fields ``x y z`` and, where given, ``intensity`` (the 8-bit
    counts), all float32 as PCL's ``PointXYZI``. The positions are rounded to float32 here,
    where a scan is recorded, so every later stage works on what the file holds; float32 is
    also what every reader expects (Open3D's legacy ``read_point_cloud`` reads float64
    positions of a binary PCD as zeros)."""
    import open3d as o3d

    if len(points) == 0:  # Open3D writes no file for an empty cloud; the header alone is one
        fields = "x y z intensity" if intensity is not None else "x y z"
        n = len(fields.split())
        sizes, types = " ".join(["4"] * n), " ".join(["F"] * n)
        counts = " ".join(["1"] * n)
        Path(path).write_text(f"VERSION 0.7\nFIELDS {fields}\nSIZE {sizes}\nTYPE {types}\nCOUNT {counts}\n"
                              "WIDTH 0\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA binary\n")
        return
    cloud = o3d.t.geometry.PointCloud()
    cloud.point.positions = o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3))
    if intensity is not None:
        cloud.point.intensity = o3d.core.Tensor(np.asarray(intensity, np.float32).reshape(-1, 1))
    if not o3d.t.io.write_point_cloud(str(path), cloud, write_ascii=False, compressed=False):
        raise OSError(f"{path}: cannot write PCD")


def _pcd_header(path: Path) -> dict[str, list[str]]:
    header: dict[str, list[str]] = {}
    with path.open("rb") as f:
        for _ in range(12):
            words = f.readline().decode("ascii", "replace").split()
            if words and not words[0].startswith("#"):
                header[words[0].upper()] = words[1:]
            if words and words[0].upper() == "DATA":
                break
    return header


def read_pcd_with_intensity(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(points (n, 3) as float64, intensity (n,) float32 or None where the file has none),
    checked against the file's own header: Open3D reads a file with a broken header or body
    as some points, a different number from call to call (measured), so the header must say
    x y z and a point count, and the cloud read must hold that many."""
    import open3d as o3d

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: point cloud file is missing")
    header = _pcd_header(path)
    fields, points = header.get("FIELDS", []), header.get("POINTS", [""])[0]
    if fields[:3] != ["x", "y", "z"] or not points.isdigit() or "DATA" not in header:
        raise InputError(f"{path}: not a PCD file with x y z fields (corrupt header)")
    if int(points) == 0:
        return np.empty((0, 3)), (np.empty(0, np.float32) if "intensity" in fields else None)
    cloud = o3d.t.io.read_point_cloud(str(path))
    pts = cloud.point.positions.numpy().astype(np.float64) if "positions" in cloud.point else np.empty((0, 3))
    if len(pts) != int(points) or pts.ndim != 2 or pts.shape[1] != 3 or not np.isfinite(pts).all():
        raise InputError(f"{path}: corrupt point cloud ({len(pts)} points read, {points} in its header)")
    intensity = None
    if "intensity" in fields:
        intensity = cloud.point.intensity.numpy().reshape(-1).astype(np.float32)
    return pts, intensity


def read_pcd(path: Path) -> np.ndarray:
    """The points (n, 3) of a PCD file (header-checked: :func:`read_pcd_with_intensity`)."""
    return read_pcd_with_intensity(path)[0]


def tum_lines(times: np.ndarray, xyz: np.ndarray, quat_xyzw: np.ndarray) -> str:
    """TUM trajectory text: ``timestamp tx ty tz qx qy qz qw`` per line."""
    rows = np.column_stack([times, xyz, quat_xyzw])
    return "".join(" ".join(f"{v:.6f}" for v in row) + "\n" for row in rows)
