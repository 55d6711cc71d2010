"""Pose refinement by point-to-plane ICP (Open3D) of a query scan against its matched map scan."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np

from streetloc.exact import exactmath


@cache
def _open3d():
    """Open3D, imported when a cloud is first registered (it is 150 MB of a process's memory,
    which the stages that import this module but register nothing need not carry), with one
    worker thread, set before any registration runs: Open3D reduces over a thread pool of
    its own (one thread per core, whatever OMP_NUM_THREADS says), so the order of its sums,
    and the result's last bits, changed from call to call (measured on the smoke config's
    small depth clouds: the same ICP on the same clouds gave 8 different transforms in 12
    calls; with one thread, one)."""
    import open3d as o3d

    o3d.utility.set_max_threads(1)
    return o3d


@dataclass(frozen=True)
class IcpSpec:
    voxel_m: float = 0.2
    normal_radius_m: float = 1.0
    max_correspondence_m: float = 2.0
    iterations: int = 40
    # A registration is kept only when it is plausible: this share of the query's points found
    # a correspondence, and it moved the match's pose by at most this much. A right match lies
    # within a frame spacing and the drives' lateral offset of the query; a larger move is ICP
    # sliding along a lone facade (a camera's wedge often sees one) or converging elsewhere.
    min_fitness: float = 0.3
    max_correction_m: float = 2.0
    # A query scan is de-noised by DROR (streetloc/imaging/dror.py, Charron et al.'s defaults at the
    # LiDAR's azimuth step) before it is registered: rain drops' returns are isolated points.
    dror_query: bool = True
    # A second, narrower pass from the first one's result (0: none). The wide pass converges
    # from the match; the narrow one keeps far, noisy points (a depth camera's noise grows with
    # the range squared) from pulling the result. The plausibility check reads the wide pass's
    # fitness.
    fine_correspondence_m: float = 0.0
    # Query points lower than this above the ground under the sensor are dropped (None: all
    # kept). The map's rings reach the ground only a few metres out, so a camera's near ground
    # finds no correspondence, and ground fixes no horizontal position anyway.
    min_height_m: float | None = None


# The LiDAR scan against the map scan: one pass, every point (its ground rings match the map's).
LIDAR_ICP = IcpSpec()
# The camera's depth cloud (streetloc/icp/query_icp.py: query_cloud): the ground dropped, a 1 m pass
# then a 0.5 m one. Measured on the default run's tracked camera frames after the first fix
# (docs/localization.md): median error 0.22 → 0.11 m. Voxel and normal radius as LIDAR_ICP's:
# both modes register against the same saved map targets.
DEPTH_ICP = IcpSpec(max_correspondence_m=1.0, fine_correspondence_m=0.5, min_height_m=0.2)


def icp_spec(cloud: str) -> IcpSpec:
    """The registration settings of a query ``cloud`` (``lidar`` or ``depth``)."""
    return DEPTH_ICP if cloud == "depth" else LIDAR_ICP


def plausible_registration(rel: np.ndarray, fitness: float, spec: IcpSpec = IcpSpec()) -> bool:
    """Whether a relative pose from :func:`icp_relative_pose` passes ``spec``'s checks."""
    return fitness >= spec.min_fitness and float(np.hypot(rel[0, 3], rel[1, 3])) <= spec.max_correction_m


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def icp_target(map_points: np.ndarray, spec: IcpSpec = IcpSpec()) -> tuple[np.ndarray, np.ndarray]:
    """A map scan as ICP's target: its voxel-downsampled points and their normals, as float32
    (how they are stored: the map's targets are made once and read by every query drive)."""
    o3d = _open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(map_points, dtype=np.float64)))
    pcd = pcd.voxel_down_sample(spec.voxel_m)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=spec.normal_radius_m, max_nn=30))
    pcd.orient_normals_towards_camera_location(np.zeros(3))  # deterministic normal signs
    return np.asarray(pcd.points, np.float32), np.asarray(pcd.normals, np.float32)


def icp_source(query_points: np.ndarray, spec: IcpSpec = IcpSpec()) -> np.ndarray:
    """A query cloud as ICP's source: its points voxel-downsampled (float64), what
    :func:`icp_relative_pose` registers. Made once per query frame where several modes
    register the same frame (:class:`streetloc.icp.query_icp.QueryClouds`)."""
    o3d = _open3d()
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(query_points, dtype=np.float64)))
    return np.asarray(source.voxel_down_sample(spec.voxel_m).points)


def icp_relative_pose(query_points: np.ndarray, target: tuple[np.ndarray, np.ndarray], init: np.ndarray,
                      spec: IcpSpec = IcpSpec(), downsampled: bool = False) -> tuple[np.ndarray, float]:
    """The 4×4 pose of the query sensor in the map sensor's frame (query → map points), from
    ``init``, against the map scan's :func:`icp_target`; and the fitness (fraction of query
    points with a correspondence, in the first pass). Point-to-plane reads the target's
    normals only. ``downsampled``: ``query_points`` is already :func:`icp_source`'s result."""
    o3d = _open3d()
    points = query_points if downsampled else icp_source(query_points, spec)
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    target_pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target[0].astype(np.float64)))
    target_pcd.normals = o3d.utility.Vector3dVector(target[1].astype(np.float64))
    def register(distance: float, start: np.ndarray):
        return o3d.pipelines.registration.registration_icp(
            source, target_pcd, distance, start,
            o3d.pipelines.registration.TransformationEstimationPointToPlane(),
            o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=spec.iterations))

    result = register(spec.max_correspondence_m, init)
    fitness = float(result.fitness)
    if spec.fine_correspondence_m > 0:
        result = register(spec.fine_correspondence_m, np.asarray(result.transformation))
    return np.asarray(result.transformation), fitness


def refine_pose(map_xy: np.ndarray, map_yaw: float, rel: np.ndarray) -> tuple[np.ndarray, float]:
    """World (x, y) and yaw of the query from the map frame's pose and the relative pose.

    Both sensors sit at the same place on their robots, so the sensor-to-sensor
    transform is the robot-to-robot one (to within the robots' small tilt)."""
    c, s = np.cos(map_yaw), np.sin(map_yaw)
    xy = map_xy + exactmath.matmul(np.array([[c, -s], [s, c]]), rel[:2, 3])
    yaw = map_yaw + math.atan2(rel[1, 0], rel[0, 0])
    return xy, float((yaw + np.pi) % (2 * np.pi) - np.pi)
