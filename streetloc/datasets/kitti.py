"""The KITTI odometry layout, read and written.

A KITTI odometry sequence (``sequences/<NN>/`` of the benchmark, as KISS-ICP, evo and most
place-recognition code read it):

* ``velodyne/<frame:06d>.bin``: the scan, float32 ``x y z reflectance`` per point, in the
  LiDAR's frame (x forward, y left, z up), reflectance in 0..1;
* ``calib.txt``: ``P0:`` … ``P3:`` (3 × 4 camera projections) and ``Tr:`` (3 × 4, the
  velodyne → left camera transform), 12 numbers a line;
* ``poses.txt`` (or the benchmark's ``poses/<NN>.txt`` beside ``sequences/``): per frame the
  left camera's pose, 3 × 4 row-major, in the frame of the first frame's left camera (the
  first line is the identity);
* ``times.txt``: per frame its time in seconds;
* ``image_2/<frame:06d>.png`` where a colour camera was recorded.

Our drives (``data/raw/<drive>/``: ``poses.csv`` the robot base's pose in the city's frame,
``sensors.json`` the mounts) map onto it with one camera: ``P0`` = ``P2`` = the RGB-D camera's
intrinsics (no stereo baseline), ``Tr`` from the LiDAR's and the camera's mounts on the base.
KITTI's poses start at the identity, so the city-frame pose of the first camera is written
beside them in ``origin.txt`` (12 numbers, not part of KITTI and ignored by its tools): a map
and a query drive exported apart can then be put back in one frame. A drive recorded in
several continuous segments (one per street) writes each frame's segment in
``segments.txt`` (one integer a line, not part of KITTI either): odometry restarts there.

The file formats are simple enough that no library adds anything: the readers here check
every file against the others (one error naming the file) as the pipeline's inputs are.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.core.io import InputError

# The camera's axes in the robot base's (x forward, y left, z up): optical axis = base x,
# image right = -base y, image down = -base z (sensors.json: camera.axes).
CAMERA_AXES_IN_BASE = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
_CALIB_KEYS = ("P0", "P1", "P2", "P3", "Tr")


def transform(rotation: np.ndarray, translation) -> np.ndarray:
    """The 4 × 4 homogeneous transform of a rotation and a translation."""
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = np.asarray(translation, float)
    return t


def base_to_camera(sensors: dict) -> np.ndarray:
    """T_base_cam: the camera's pose on the robot base (``sensors.json``)."""
    return transform(CAMERA_AXES_IN_BASE, sensors["camera"]["mount_xyz_base"])


def base_to_lidar(sensors: dict) -> np.ndarray:
    """T_base_velo: the LiDAR's pose on the robot base (axes those of the base)."""
    return transform(np.eye(3), sensors["lidar"]["mount_xyz_base"])


def velodyne_to_camera(sensors: dict) -> np.ndarray:
    """KITTI's ``Tr``: a point in the LiDAR's frame to the camera's, p_cam = Tr · p_velo."""
    return np.linalg.inv(base_to_camera(sensors)) @ base_to_lidar(sensors)


def base_poses(poses: pd.DataFrame) -> np.ndarray:
    """(n, 4, 4) T_world_base of ``poses.csv`` rows (``x y z`` and the unit quaternion
    ``qx qy qz qw``)."""
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_quat(poses[["qx", "qy", "qz", "qw"]].to_numpy(float)).as_matrix()
    out = np.tile(np.eye(4), (len(poses), 1, 1))
    out[:, :3, :3] = rot
    out[:, :3, 3] = poses[["x", "y", "z"]].to_numpy(float)
    return out


def intrinsics_projection(sensors: dict) -> np.ndarray:
    """A 3 × 4 KITTI projection ``[K | 0]`` of the camera's intrinsics."""
    k = sensors["camera"]["intrinsics"]
    return np.array([[k["fx"], 0.0, k["cx"], 0.0], [0.0, k["fy"], k["cy"], 0.0], [0.0, 0.0, 1.0, 0.0]])


def _row12(m: np.ndarray) -> str:
    return " ".join(f"{v:.12e}" for v in np.asarray(m)[:3, :4].reshape(-1))


def calib_text(sensors: dict) -> str:
    p = intrinsics_projection(sensors)
    lines = [f"{key}: {_row12(p)}" for key in ("P0", "P1", "P2", "P3")]
    return "\n".join(lines + [f"Tr: {_row12(velodyne_to_camera(sensors))}"]) + "\n"


def poses_text(camera_poses: np.ndarray) -> str:
    """``poses.txt``: one 3 × 4 row-major pose a line."""
    return "".join(_row12(t) + "\n" for t in camera_poses)


def velodyne_bytes(points: np.ndarray, intensity: np.ndarray | None) -> bytes:
    """A scan as KITTI's ``.bin``: float32 x y z reflectance, the 8-bit intensity counts / 255."""
    if intensity is None:
        refl = np.zeros(len(points), np.float32)
    else:
        refl = np.asarray(intensity, np.float32) / np.float32(255.0)
    return np.column_stack([np.asarray(points, np.float32), refl.astype(np.float32)]).astype("<f4").tobytes()


def read_velodyne_bin(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(points (n, 3) float32, reflectance (n,) float32) of a ``.bin`` scan."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: scan file is missing")
    raw = path.read_bytes()
    if len(raw) % 16:
        raise InputError(f"{path}: truncated scan ({len(raw)} bytes, not a whole number of 16-byte "
                         "x y z reflectance points)")
    pts = np.frombuffer(raw, "<f4").reshape(-1, 4)
    if not np.isfinite(pts).all():
        raise InputError(f"{path}: corrupt scan (a non-finite value)")
    return pts[:, :3].copy(), pts[:, 3].copy()


def _matrix_lines(path: Path, what: str) -> np.ndarray:
    """(n, 4, 4) of a file of 12 numbers a line."""
    if not path.is_file():
        raise InputError(f"{path}: missing ({what})")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            raise InputError(f"{path}: line {number}: not numbers ({what})") from None
        if len(values) != 12 or not np.isfinite(values).all():
            raise InputError(f"{path}: line {number}: {len(values)} numbers, expected 12 finite ({what})")
        rows.append(np.vstack([np.reshape(values, (3, 4)), [0.0, 0.0, 0.0, 1.0]]))
    if not rows:
        raise InputError(f"{path}: empty ({what})")
    return np.array(rows)


def read_calib(path: Path) -> dict[str, np.ndarray]:
    """``calib.txt``: its ``P0`` … ``P3`` (3 × 4) and ``Tr`` (4 × 4; KITTI's raw-data name
    ``Tr_velo_to_cam`` too)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: missing (the sequence's calibration, with Tr: velodyne → camera)")
    calib: dict[str, np.ndarray] = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        key, sep, rest = line.partition(":")
        if not sep:
            continue
        try:
            values = np.array([float(v) for v in rest.split()])
        except ValueError:
            raise InputError(f"{path}: line {number}: {key.strip()} is not numbers") from None
        key = "Tr" if key.strip() == "Tr_velo_to_cam" else key.strip()
        if key in _CALIB_KEYS:
            if len(values) != 12:
                raise InputError(f"{path}: line {number}: {key} has {len(values)} numbers, expected 12")
            calib[key] = values.reshape(3, 4)
    if "Tr" not in calib:
        raise InputError(f"{path}: no Tr: line (the velodyne → camera transform)")
    calib["Tr"] = np.vstack([calib["Tr"], [0.0, 0.0, 0.0, 1.0]])
    return calib


@dataclass(frozen=True)
class KittiSequence:
    """A KITTI odometry sequence read and checked: its frames' times, scans and poses."""

    root: Path
    times: np.ndarray           # (n,) s
    scans: list[Path]           # velodyne/<frame>.bin, in frame order
    camera_poses: np.ndarray | None  # (n, 4, 4) left camera, in the first camera's frame (None: no poses)
    calib: dict[str, np.ndarray]
    origin: np.ndarray | None   # (4, 4) the first camera's pose in a frame of the recorder's (origin.txt)
    images: list[Path] | None   # image_2/<frame>.png where recorded
    segments: np.ndarray | None = None  # (n,) the continuous recording of each frame (segments.txt)

    def lidar_poses(self) -> np.ndarray:
        """(n, 4, 4) the LiDAR's pose per frame, in the origin's frame where the sequence has
        one, else in the first LiDAR's (x forward, y left, z up, as the pipeline's ground plane
        needs; the first camera's frame has y down): origin · T_cam · Tr."""
        if self.camera_poses is None:
            raise InputError(f"{self.root}: no poses.txt (a sequence without ground truth)")
        origin = np.linalg.inv(self.calib["Tr"]) if self.origin is None else self.origin
        return origin @ self.camera_poses @ self.calib["Tr"]


def poses_file(root: Path) -> Path | None:
    """The sequence's poses: ``<root>/poses.txt``, else the benchmark's ``poses/<NN>.txt``."""
    inside = root / "poses.txt"
    beside = root.parent.parent / "poses" / f"{root.name}.txt"
    return inside if inside.is_file() else beside if beside.is_file() else None


def read_kitti_sequence(root: Path) -> KittiSequence:
    """A KITTI odometry sequence directory, every file checked against the others (a missing,
    malformed or disagreeing file: an InputError naming it)."""
    root = Path(root)
    velodyne = root / "velodyne"
    if not velodyne.is_dir():
        raise InputError(f"{velodyne}: missing (a KITTI sequence keeps its scans there)")
    scans = sorted(velodyne.glob("*.bin"))
    if not scans:
        raise InputError(f"{velodyne}: no .bin scans")
    expected = [f"{i:06d}.bin" for i in range(len(scans))]
    wrong = [p.name for p, e in zip(scans, expected) if p.name != e]
    if wrong:
        raise InputError(f"{velodyne / wrong[0]}: scans must be numbered 000000.bin, 000001.bin, … "
                         "without gaps")
    calib = read_calib(root / "calib.txt")
    times_path = root / "times.txt"
    if not times_path.is_file():
        raise InputError(f"{times_path}: missing (a time in seconds per scan)")
    try:
        times = np.array([float(v) for v in times_path.read_text().split()])
    except ValueError:
        raise InputError(f"{times_path}: not numbers (a time in seconds per scan)") from None
    if len(times) != len(scans):
        raise InputError(f"{times_path}: {len(times)} times for {len(scans)} scans in {velodyne}")
    if not np.isfinite(times).all() or (np.diff(times) < 0).any():
        raise InputError(f"{times_path}: times must be finite and not decreasing")
    path = poses_file(root)
    poses = None
    if path is not None:
        poses = _matrix_lines(path, "a 3 × 4 camera pose per scan")
        if len(poses) != len(scans):
            raise InputError(f"{path}: {len(poses)} poses for {len(scans)} scans in {velodyne}")
    origin = None
    if (root / "origin.txt").is_file():
        origin = _matrix_lines(root / "origin.txt", "the first camera's pose")[0]
    images = None
    if (root / "image_2").is_dir():
        images = [root / "image_2" / f"{i:06d}.png" for i in range(len(scans))]
        missing = [p for p in images if not p.is_file()]
        if missing:
            raise InputError(f"{missing[0]}: missing (image_2 holds one image per scan)")
    return KittiSequence(root, times, scans, poses, calib, origin, images, read_segments(root, len(scans)))


def read_segments(root: Path, n_scans: int) -> np.ndarray | None:
    """``segments.txt`` (one non-decreasing integer a line, one line per scan), or None."""
    path = Path(root) / "segments.txt"
    if not path.is_file():
        return None
    try:
        segments = np.array([int(v) for v in path.read_text().split()], dtype=np.int64)
    except ValueError:
        raise InputError(f"{path}: not integers (a continuous recording's number per scan)") from None
    if len(segments) != n_scans:
        raise InputError(f"{path}: {len(segments)} segments for {n_scans} scans")
    if (np.diff(segments) < 0).any():
        raise InputError(f"{path}: segments must not decrease")
    return segments


def convert_or_exit(convert: Callable[..., int], *args, out: Path) -> None:
    """The KITTI converters' command lines: run ``convert`` (it returns the frames written) and
    say so; a missing, malformed or disagreeing input file is one line naming it and exit code 2."""
    try:
        n = convert(*args, out)
    except InputError as exc:
        print(f"input error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"{n} frames written to {out}")
