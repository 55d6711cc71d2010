"""Write a recorded drive (``data/raw/<drive>/``) as a KITTI odometry sequence.

    python -m streetloc.datasets.export_kitti data/raw/query OUT_DIR

``OUT_DIR`` gets ``velodyne/``, ``image_2/`` (the RGB frames), ``calib.txt``, ``poses.txt``,
``times.txt``, ``origin.txt`` and ``segments.txt`` (:mod:`streetloc.datasets.kitti`), written
as a whole or not at all, so that KISS-ICP, evo (``evo_traj kitti OUT_DIR/poses.txt``) and other
place-recognition code read our drives. A missing or corrupt input: one line naming the
file, exit code 2, nothing written.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from streetloc.core.io import InputError, atomic_dir, atomic_write_text, read_pcd_with_intensity
from streetloc.datasets.kitti import (
    base_poses,
    base_to_camera,
    calib_text,
    convert_or_exit,
    poses_text,
    velodyne_bytes,
)


def export_kitti(drive_dir: Path, out_dir: Path) -> int:
    """``drive_dir`` (poses.csv, sensors.json, lidar/, rgb/) as a KITTI sequence in ``out_dir``
    (replaced atomically as a whole); the number of frames written."""
    drive_dir = Path(drive_dir)
    for name in ("poses.csv", "sensors.json"):
        if not (drive_dir / name).is_file():
            raise InputError(f"{drive_dir / name}: missing (a recorded drive, as the simulate stage writes)")
    poses = pd.read_csv(drive_dir / "poses.csv")
    needed = ["frame", "time_s", "x", "y", "z", "qx", "qy", "qz", "qw"]
    missing = [c for c in needed if c not in poses.columns]
    if missing:
        raise InputError(f"{drive_dir / 'poses.csv'}: no column {', '.join(missing)}")
    try:
        sensors = json.loads((drive_dir / "sensors.json").read_text())
        t_base_cam = base_to_camera(sensors)
        calib = calib_text(sensors)
    except (ValueError, KeyError) as exc:
        raise InputError(f"{drive_dir / 'sensors.json'}: not a sensor description ({exc})") from None
    cameras = base_poses(poses) @ t_base_cam
    origin = cameras[0].copy()
    relative = np.linalg.inv(origin) @ cameras
    relative[0] = np.eye(4)  # KITTI's first pose, exactly
    with atomic_dir(out_dir) as tmp:
        (tmp / "velodyne").mkdir()
        has_rgb = (drive_dir / "rgb").is_dir()
        if has_rgb:
            (tmp / "image_2").mkdir()
        for i, frame in enumerate(tqdm(poses["frame"].astype(int), desc="export", unit="frame",
                                       leave=False, disable=None)):
            points, intensity = read_pcd_with_intensity(drive_dir / "lidar" / f"{frame:06d}.pcd")
            (tmp / "velodyne" / f"{i:06d}.bin").write_bytes(velodyne_bytes(points, intensity))
            if has_rgb:
                src = drive_dir / "rgb" / f"{frame:06d}.png"
                if not src.is_file():
                    raise InputError(f"{src}: missing (rgb/ holds one image per frame)")
                shutil.copyfile(src, tmp / "image_2" / f"{i:06d}.png")
        atomic_write_text(tmp / "calib.txt", calib)
        atomic_write_text(tmp / "poses.txt", poses_text(relative))
        atomic_write_text(tmp / "origin.txt", poses_text(origin[None]))
        atomic_write_text(tmp / "times.txt", "".join(f"{t:.6f}\n" for t in poses["time_s"].to_numpy(float)))
        if "segment" in poses.columns:
            atomic_write_text(tmp / "segments.txt", "".join(f"{int(s)}\n" for s in poses["segment"]))
    return len(poses)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m streetloc.datasets.export_kitti", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("drive", type=Path, help="a recorded drive, e.g. data/raw/query")
    ap.add_argument("out", type=Path, help="the KITTI sequence directory to write")
    args = ap.parse_args(argv)
    convert_or_exit(export_kitti, args.drive, out=args.out)


if __name__ == "__main__":
    main()
