"""Read a KITTI odometry sequence as a recorded drive (the layout ``simulate`` writes).

    python -m streetloc.datasets.import_kitti SEQUENCE_DIR OUT_DIR --sensors data/raw/map/sensors.json \
        [--odometry kiss-icp]

``OUT_DIR`` gets ``lidar/<frame:06d>.pcd`` (x y z intensity, the reflectance × 255),
``rgb/<frame:06d>.png`` where the sequence has ``image_2/``, ``poses.csv`` (``frame``,
``time_s`` and, where the sequence has poses, the robot base's pose ``x y z roll pitch yaw
qx qy qz qw``: the LiDAR's pose less its mount in ``--sensors``; with ``--odometry kiss-icp`` the
LiDAR odometry ``odom_x odom_y odom_yaw`` of :mod:`streetloc.datasets.lidar_odometry` and each
frame's ``segment``, so that the drive can be tracked) and ``sensors.json``; then
``python -m streetloc.datasets.recorded OUT_DIR --out …`` localizes it against the pipeline's
map. The poses are put in ``origin.txt``'s frame where the sequence has one (our exported
drives), else in its first camera's. A missing, malformed or disagreeing file: one line
naming it, exit code 2, nothing written.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from streetloc.core.io import InputError, atomic_dir, atomic_write_text, write_pcd
from streetloc.datasets.kitti import base_to_lidar, convert_or_exit, read_kitti_sequence, read_velodyne_bin
from streetloc.datasets.lidar_odometry import kiss_icp_odometry, planar_odometry

ODOMETRY_SOURCES = ("none", "kiss-icp")


def base_pose_rows(t_world_base: np.ndarray) -> pd.DataFrame:
    """``x y z roll pitch yaw qx qy qz qw`` of (n, 4, 4) poses."""
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_matrix(t_world_base[:, :3, :3])
    rpy = rot.as_euler("xyz")
    q = rot.as_quat()
    q[q[:, 3] < 0] *= -1.0  # the one of q and -q with qw >= 0
    xyz = t_world_base[:, :3, 3]
    return pd.DataFrame({"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "roll": rpy[:, 0],
                         "pitch": rpy[:, 1], "yaw": rpy[:, 2], "qx": q[:, 0], "qy": q[:, 1],
                         "qz": q[:, 2], "qw": q[:, 3]})


def import_kitti(sequence_dir: Path, out_dir: Path, sensors_path: Path, odometry: str = "none",
                 voxel_size_m: float = 1.0) -> int:
    """The sequence as a recorded drive in ``out_dir`` (replaced atomically as a whole); the
    number of frames. ``odometry``: ``kiss-icp`` adds the LiDAR odometry of its scans (at that
    voxel size) for the tracking, ``none`` leaves the drive without odometry."""
    if odometry not in ODOMETRY_SOURCES:
        raise ValueError(f"odometry: got {odometry!r}, allowed: {', '.join(ODOMETRY_SOURCES)}")
    seq = read_kitti_sequence(sequence_dir)
    sensors_path = Path(sensors_path)
    if not sensors_path.is_file():
        raise InputError(f"{sensors_path}: missing (the sensor description: LiDAR and camera mounts)")
    try:
        sensors = json.loads(sensors_path.read_text())
        t_base_velo = base_to_lidar(sensors)
    except (ValueError, KeyError) as exc:
        raise InputError(f"{sensors_path}: not a sensor description ({exc})") from None
    scans = [read_velodyne_bin(p) for p in tqdm(seq.scans, desc="read scans", unit="scan", leave=False,
                                                   disable=None)]
    rows = pd.DataFrame({"frame": np.arange(len(seq.scans)), "time_s": seq.times})
    if seq.camera_poses is not None:
        rows = pd.concat([rows, base_pose_rows(seq.lidar_poses() @ np.linalg.inv(t_base_velo))], axis=1)
    if odometry == "kiss-icp":
        segments = seq.segments if seq.segments is not None else np.zeros(len(scans), np.int64)
        lidar = sensors.get("lidar", {})
        t_seg_lidar = kiss_icp_odometry([points for points, _ in scans], segments,
                                        float(lidar.get("max_range_m", 100.0)),
                                        float(lidar.get("min_range_m", 0.0)), voxel_size_m)
        odom = planar_odometry(t_seg_lidar, t_base_velo)
        rows["segment"] = segments
        rows["odom_x"], rows["odom_y"], rows["odom_yaw"] = odom[:, 0], odom[:, 1], odom[:, 2]
    with atomic_dir(out_dir) as tmp:
        (tmp / "lidar").mkdir()
        for i, (points, reflectance) in enumerate(scans):
            write_pcd(tmp / "lidar" / f"{i:06d}.pcd", points, np.round(reflectance * 255.0))
        if seq.images is not None:
            (tmp / "rgb").mkdir()
            for i, src in enumerate(seq.images):
                shutil.copyfile(src, tmp / "rgb" / f"{i:06d}.png")
        atomic_write_text(tmp / "poses.csv", rows.to_csv(index=False, float_format="%.6f"))
        atomic_write_text(tmp / "sensors.json", sensors_path.read_text())
    return len(seq.scans)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m streetloc.datasets.import_kitti", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sequence", type=Path, help="a KITTI odometry sequence, e.g. dataset/sequences/00")
    ap.add_argument("out", type=Path, help="the recorded drive directory to write")
    ap.add_argument("--sensors", type=Path, default=Path("data/raw/map/sensors.json"),
                    help="the sensor description (mounts; default: the pipeline map's)")
    ap.add_argument("--odometry", choices=ODOMETRY_SOURCES, default="none",
                    help="LiDAR odometry for the tracking (default: none, nothing tracked)")
    ap.add_argument("--voxel-size", type=float, default=1.0,
                    help="KISS-ICP's voxel size in m (default 1.0: the best measured on our streets)")
    args = ap.parse_args(argv)
    if not args.voxel_size > 0:
        ap.error(f"--voxel-size: got {args.voxel_size}, expected a positive number of metres")
    convert_or_exit(lambda seq, out: import_kitti(seq, out, args.sensors, args.odometry, args.voxel_size),
                    args.sequence, out=args.out)


if __name__ == "__main__":
    main()
