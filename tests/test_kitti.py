"""The KITTI odometry layout: our drives written as KITTI sequences and read back, a hand-made
calibration and pose that round-trip, and malformed sequences named by file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from streetloc.core.io import read_pcd_with_intensity, write_pcd
from streetloc.datasets.export_kitti import export_kitti
from streetloc.datasets.import_kitti import import_kitti
from streetloc.datasets.kitti import read_kitti_sequence, read_velodyne_bin
from tests.conftest import ROOT

SENSORS = {"camera": {"intrinsics": {"width": 224, "height": 224, "fx": 200.0, "fy": 201.0, "cx": 112.0,
                                     "cy": 111.0}, "mount_xyz_base": [0.43, 0.0, 0.25]},
           "lidar": {"mount_xyz_base": [0.1, 0.0, 0.4]}}


def _yaw_quaternion(yaw: float) -> list[float]:
    return [0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2))]


@pytest.fixture()
def drive(tmp_path: Path) -> Path:
    """A hand-made drive: three frames, the base turning, each scan a few known points."""
    d = tmp_path / "drive"
    (d / "lidar").mkdir(parents=True)
    yaws = [0.0, np.pi / 2, np.pi]
    rows = [{"frame": i, "time_s": 0.1 * i + 0.05, "x": 10.0 + i, "y": -5.0 + 2 * i, "z": 0.15,
             **dict(zip(["qx", "qy", "qz", "qw"], _yaw_quaternion(yaw)))} for i, yaw in enumerate(yaws)]
    pd.DataFrame(rows).to_csv(d / "poses.csv", index=False)
    (d / "sensors.json").write_text(json.dumps(SENSORS))
    rng = np.random.default_rng(0)
    for i in range(3):
        write_pcd(d / "lidar" / f"{i:06d}.pcd", rng.uniform(-20, 20, (50, 3)), rng.integers(0, 256, 50))
    return d


def test_a_known_mount_and_pose_round_trip(drive: Path, tmp_path: Path):
    export_kitti(drive, tmp_path / "seq")
    seq = read_kitti_sequence(tmp_path / "seq")
    # Tr: the LiDAR 0.33 m behind and 0.15 m above the camera; camera x right, y down, z forward.
    expected_tr = np.array([[0, -1, 0, 0], [0, 0, -1, -0.15], [1, 0, 0, -0.33], [0, 0, 0, 1]], float)
    np.testing.assert_allclose(seq.calib["Tr"], expected_tr, atol=1e-12)
    np.testing.assert_array_equal(seq.camera_poses[0], np.eye(4))
    # A point of frame 2's scan, put in the city's frame through KITTI's poses and Tr, is where
    # the base's pose (yaw pi at (12, -1)) and the LiDAR's mount put it.
    points, _ = read_pcd_with_intensity(drive / "lidar" / "000002.pcd")
    p = np.append(points[0], 1.0)
    world = seq.lidar_poses()[2] @ p
    base = np.array([12.0 - (points[0][0] + 0.1), -1.0 - points[0][1], 0.15 + 0.4 + points[0][2]])
    np.testing.assert_allclose(world[:3], base, atol=1e-9)
    np.testing.assert_allclose(seq.times, [0.05, 0.15, 0.25])

    import_kitti(tmp_path / "seq", tmp_path / "back", drive / "sensors.json")
    a, b = pd.read_csv(drive / "poses.csv"), pd.read_csv(tmp_path / "back" / "poses.csv")
    np.testing.assert_allclose(b[["x", "y", "z"]], a[["x", "y", "z"]], atol=1e-6)
    np.testing.assert_allclose(b["yaw"], [0.0, np.pi / 2, np.pi], atol=1e-6)
    for i in range(3):
        p0, i0 = read_pcd_with_intensity(drive / "lidar" / f"{i:06d}.pcd")
        p1, i1 = read_pcd_with_intensity(tmp_path / "back" / "lidar" / f"{i:06d}.pcd")
        np.testing.assert_array_equal(p1, p0)  # float32 both ways: exactly the recorded points
        np.testing.assert_array_equal(i1, i0)


def _exported(drive: Path, tmp_path: Path) -> Path:
    export_kitti(drive, tmp_path / "seq")
    return tmp_path / "seq"


def _truncate_bin(seq: Path) -> Path:
    path = seq / "velodyne" / "000001.bin"
    path.write_bytes(path.read_bytes()[:-5])
    return path


def _bad_poses(seq: Path) -> Path:
    path = seq / "poses.txt"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:1] + ["1 0 0 0 0 1 0 0 0 0 1"] + lines[2:]) + "\n")
    return path


def _no_calib(seq: Path) -> Path:
    (seq / "calib.txt").unlink()
    return seq / "calib.txt"


def _short_times(seq: Path) -> Path:
    path = seq / "times.txt"
    path.write_text("\n".join(path.read_text().splitlines()[:2]) + "\n")
    return path


@pytest.mark.parametrize("spoil", [_truncate_bin, _bad_poses, _no_calib, _short_times])
def test_a_malformed_sequence_is_named_and_nothing_is_written(drive: Path, tmp_path: Path, spoil):
    seq = _exported(drive, tmp_path)
    bad = spoil(seq)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "streetloc.datasets.import_kitti", str(seq), str(out),
                           "--sensors", str(drive / "sensors.json")], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("input error: ") and str(bad) in lines[0], lines
    assert not out.exists() and not list(tmp_path.glob(".out.tmp-*"))


def test_a_velodyne_scan_reads_as_kitti_writes_it(tmp_path: Path):
    pts = np.array([[1.5, -2.0, 0.25, 0.5], [3.0, 4.0, -1.0, 1.0]], np.float32)
    (tmp_path / "000000.bin").write_bytes(pts.tobytes())
    xyz, refl = read_velodyne_bin(tmp_path / "000000.bin")
    np.testing.assert_array_equal(xyz, pts[:, :3])
    np.testing.assert_array_equal(refl, pts[:, 3])


def test_a_missing_drive_file_is_named_by_the_exporter(tmp_path: Path, drive: Path):
    (drive / "sensors.json").unlink()
    proc = subprocess.run([sys.executable, "-m", "streetloc.datasets.export_kitti", str(drive),
                           str(tmp_path / "seq")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2 and str(drive / "sensors.json") in proc.stderr
    assert not (tmp_path / "seq").exists()


def _bad_segments(seq: Path) -> Path:
    path = seq / "segments.txt"
    path.write_text("0\n0\n")  # three scans
    return path


def test_a_segments_file_of_another_length_is_named(drive: Path, tmp_path: Path):
    test_a_malformed_sequence_is_named_and_nothing_is_written(drive, tmp_path, _bad_segments)


def _scene(rng: np.random.Generator) -> np.ndarray:
    """Points on a ground plane, two facades and boxes at scattered places: a scene that
    constrains every planar motion (a bare street between facades would not)."""
    ground = np.column_stack([rng.uniform(-40, 40, 6000), rng.uniform(-40, 40, 6000), np.full(6000, -0.4)])
    walls = [np.column_stack([rng.uniform(-40, 40, 3000), np.full(3000, side), rng.uniform(-0.4, 8, 3000)])
             for side in (-8.0, 8.0)]
    boxes = []
    for cx, cy in rng.uniform(-30, 30, (12, 2)):
        face = rng.integers(0, 2, 400)
        u, h = rng.uniform(-1, 1, 400), rng.uniform(-0.4, 2.5, 400)
        boxes.append(np.column_stack([cx + np.where(face, u, 1.0), cy + np.where(face, 1.0, u), h]))
    return np.concatenate([ground, *walls, *boxes])


def test_lidar_odometry_follows_a_known_motion_and_restarts_per_segment():
    """KISS-ICP on scans of a made scene seen from a sensor that drives 0.5 m and turns 1° per
    frame: the poses come back within centimetres; a new segment starts again at the identity;
    the base's planar odometry is the LiDAR's less its mount."""
    from scipy.spatial.transform import Rotation

    from streetloc.datasets.lidar_odometry import kiss_icp_odometry, planar_odometry

    scene = _scene(np.random.default_rng(3))
    truth, scans = [], []
    for i in range(12):
        yaw, pose = np.radians(i), np.eye(4)
        pose[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
        pose[:2, 3] = [0.5 * i * np.cos(yaw / 2), 0.5 * i * np.sin(yaw / 2)]
        local = (scene - pose[:3, 3]) @ pose[:3, :3]
        scans.append(local[np.linalg.norm(local, axis=1) < 30.0])
        truth.append(pose)
    segments = np.array([0] * 8 + [1] * 4)
    poses = kiss_icp_odometry(scans, segments, max_range_m=30.0, voxel_size_m=0.5)
    truth = np.array(truth)
    expected = np.concatenate([truth[:8], np.linalg.inv(truth[8]) @ truth[8:]])
    np.testing.assert_allclose(poses[:, :3, 3], expected[:, :3, 3], atol=0.05)
    np.testing.assert_array_equal(poses[8], np.eye(4))
    mount = np.eye(4)
    mount[:3, 3] = [0.2, 0.0, 0.4]
    planar = planar_odometry(poses, mount)
    np.testing.assert_allclose(planar[:8, 2], np.radians(np.arange(8)), atol=0.005)
    # The base 0.2 m behind the LiDAR: as the robot turns, the two trace different paths.
    base = mount @ expected @ np.linalg.inv(mount)
    np.testing.assert_allclose(planar[:, :2], base[:, :2, 3], atol=0.05)
