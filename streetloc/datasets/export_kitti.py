"""Write a recorded drive (``data/raw/<drive>/``) as a KITTI odometry sequence.

    python -m streetloc.datasets.export_kitti data/raw/query OUT_DIR
    python -m streetloc.datasets.export_kitti data/raw/map data/raw/query OUT_DIR   # one sequence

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


def _read_drive(drive_dir: Path) -> tuple[pd.DataFrame, dict]:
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
        base_to_camera(sensors)
        calib_text(sensors)
    except (ValueError, KeyError) as exc:
        raise InputError(f"{drive_dir / 'sensors.json'}: not a sensor description ({exc})") from None
    return poses, sensors


# Between two drives written as one sequence: the second starts this long after the first ends.
DRIVE_GAP_S = 1.0


def export_kitti(drive_dir: Path | list[Path], out_dir: Path) -> int:
    """A recorded drive (poses.csv, sensors.json, lidar/, rgb/), or several one after another
    (each its own segments; times running on), as a KITTI sequence in ``out_dir`` (replaced
    atomically as a whole); the number of frames written."""
    drive_dirs = [Path(d) for d in (drive_dir if isinstance(drive_dir, list) else [drive_dir])]
    drives = [_read_drive(d) for d in drive_dirs]
    sensors = drives[0][1]
    for d, (_, other) in zip(drive_dirs[1:], drives[1:]):
        if other != sensors:
            raise InputError(f"{d / 'sensors.json'}: not the sensors of {drive_dirs[0] / 'sensors.json'} "
                             "(one sequence has one sensor rig)")
    frames, times, segments = [], [], []
    end_s, next_segment = None, 0
    for d, (poses, _) in zip(drive_dirs, drives):
        t = poses["time_s"].to_numpy(float)
        shift = 0.0 if end_s is None else end_s + DRIVE_GAP_S - t[0]
        times.append(t + shift)
        end_s = float(times[-1][-1])
        seg = poses["segment"].to_numpy(int) if "segment" in poses.columns else np.zeros(len(poses), int)
        segments.append(seg - seg.min() + next_segment)
        next_segment = int(segments[-1].max()) + 1
        frames += [(d, int(f)) for f in poses["frame"]]
    cameras = np.concatenate([base_poses(poses) for poses, _ in drives]) @ base_to_camera(sensors)
    origin = cameras[0].copy()
    relative = np.linalg.inv(origin) @ cameras
    relative[0] = np.eye(4)  # KITTI's first pose, exactly
    with atomic_dir(out_dir) as tmp:
        (tmp / "velodyne").mkdir()
        has_rgb = all((d / "rgb").is_dir() for d in drive_dirs)
        if has_rgb:
            (tmp / "image_2").mkdir()
        for i, (d, frame) in enumerate(tqdm(frames, desc="export", unit="frame", leave=False, disable=None)):
            points, intensity = read_pcd_with_intensity(d / "lidar" / f"{frame:06d}.pcd")
            (tmp / "velodyne" / f"{i:06d}.bin").write_bytes(velodyne_bytes(points, intensity))
            if has_rgb:
                src = d / "rgb" / f"{frame:06d}.png"
                if not src.is_file():
                    raise InputError(f"{src}: missing (rgb/ holds one image per frame)")
                shutil.copyfile(src, tmp / "image_2" / f"{i:06d}.png")
        atomic_write_text(tmp / "calib.txt", calib_text(sensors))
        atomic_write_text(tmp / "poses.txt", poses_text(relative))
        atomic_write_text(tmp / "origin.txt", poses_text(origin[None]))
        atomic_write_text(tmp / "times.txt", "".join(f"{t:.6f}\n" for t in np.concatenate(times)))
        if len(drives) > 1 or "segment" in drives[0][0].columns:
            atomic_write_text(tmp / "segments.txt", "".join(f"{int(s)}\n" for s in np.concatenate(segments)))
    return len(frames)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m streetloc.datasets.export_kitti", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("drive", type=Path, nargs="+",
                    help="a recorded drive, e.g. data/raw/query; several: one sequence, one after another "
                         "(data/raw/map data/raw/query: the one-sequence revisit protocol)")
    ap.add_argument("out", type=Path, help="the KITTI sequence directory to write")
    args = ap.parse_args(argv)
    convert_or_exit(export_kitti, list(args.drive), out=args.out)


if __name__ == "__main__":
    main()
