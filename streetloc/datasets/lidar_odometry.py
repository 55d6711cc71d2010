"""LiDAR odometry for recorded drives that have none (a KITTI sequence has scans and, at most,
ground-truth poses): KISS-ICP (Vizzo et al., RA-L 2023, ``kiss-icp`` on PyPI), scan to local
map, run here as its own pipeline does, one instance per continuous segment.

The ground-truth poses are never used: differenced, they would put the truth into the
estimate the tracking filter is scored against. KISS-ICP registers with one thread (its
result then does not depend on the thread count) and without deskewing (the simulator's
scans are taken at one instant; KITTI's own scans come deskewed).

A straight street between two rows of facades is the degenerate case of scan matching: the
facades fix the lateral offset and the heading, little fixes the motion along the street, so
the estimate there falls somewhat short along it (figures: docs/recorded_drives.md), within
what the tracking filter's motion model spans; scans much sparser than the default LiDAR's
(the smoke test's 8 × 120 rays, a frame every 2 m) do not register along a street at all.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def kiss_icp_odometry(scans: Sequence[np.ndarray], segments: np.ndarray, max_range_m: float,
                      min_range_m: float = 0.0, voxel_size_m: float = 1.0) -> np.ndarray:
    """(n, 4, 4): per scan the LiDAR's pose in the frame of its segment's first scan.

    ``scans``: per frame its points (m, 3) in the LiDAR's frame; ``segments``: per frame its
    continuous recording (the odometry restarts at the identity where it changes)."""
    from kiss_icp.config import KISSConfig
    from kiss_icp.config.config import DataConfig, MappingConfig, RegistrationConfig
    from kiss_icp.kiss_icp import KissICP

    config = KISSConfig(data=DataConfig(max_range=max_range_m, min_range=min_range_m, deskew=False),
                        registration=RegistrationConfig(max_num_threads=1),
                        mapping=MappingConfig(voxel_size=voxel_size_m))
    segments = np.asarray(segments)
    poses = np.empty((len(scans), 4, 4))
    odometry = None
    for i, scan in enumerate(scans):
        if odometry is None or segments[i] != segments[i - 1]:
            odometry = KissICP(config)
        points = np.asarray(scan, dtype=np.float64)
        if len(points):
            odometry.register_frame(points, np.empty(0))
        else:  # nothing to register: the constant-velocity prediction
            odometry.last_pose = odometry.last_pose @ odometry.last_delta
        poses[i] = odometry.last_pose
    return poses


def planar_odometry(t_seg_lidar: np.ndarray, t_base_lidar: np.ndarray) -> np.ndarray:
    """(n, 3) ``odom_x odom_y odom_yaw``: the robot base's planar pose in its segment's first base
    frame, from the LiDAR's (:func:`kiss_icp_odometry`) and the LiDAR's mount on the base."""
    t_seg_base = t_base_lidar @ t_seg_lidar @ np.linalg.inv(t_base_lidar)
    return np.column_stack([t_seg_base[:, 0, 3], t_seg_base[:, 1, 3],
                            np.arctan2(t_seg_base[:, 1, 0], t_seg_base[:, 0, 0])])
