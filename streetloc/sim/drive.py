"""One street driven end to end in its own pybullet client, recording frames.

The robot starts ``start_margin_m`` from the street's start (or end, when it
drives the street in reverse), on the drive's line (``lateral_offset_m`` from
the centreline, in the street's frame, so the offset is the same whichever
way it drives). Physics runs at ``sim.timestep_s``; the controller reads the
LiDAR at its rate, ``lidar.rate_hz``. A frame (full LiDAR scan, RGB, depth,
pose) is recorded each time the robot passes the next station of the
``spacing_m`` grid along the street, shifted by ``phase`` spacings.

A street is one deterministic unit of work: a fresh client, the world built
from params, a noise generator seeded from (drive seed, street), so streets
can run in any process in any order and give the same bytes.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from streetloc.config.conditions import Condition, drive_condition
from streetloc.config.params import DriveParams, SimulationParams
from streetloc.core.io import write_depth_png, write_pcd, write_rgb_png
from streetloc.exact import exactmath
from streetloc.sensor_models.beams import beam_directions
from streetloc.sensor_models.camera_condition import apply_camera_condition
from streetloc.sensor_models.intensity import REFLECTIVITY, detection_threshold, received_power
from streetloc.sensor_models.lidar_condition import LidarReturns, apply_lidar_condition
from streetloc.sim.controller import (
    AVOIDANCE_FIELD_RAD,
    drive_command,
    obstacle_returns,
    wheel_speeds,
    wrap_angle,
)
from streetloc.sim.odometry import OdometryModel, WheelOdometry
from streetloc.sim.robot import Robot
from streetloc.sim.sensors import Camera, Lidar, LidarScan, vertical_fov_deg
from streetloc.sim.world import Street, StreetCorridor, build_city, camera_reach_m, generate_city, parts_near


@dataclass
class SimContext:
    """A pybullet client holding the city (or a street's corridor, streamed) and the robot,
    with its sensors."""

    client: int
    params: SimulationParams
    streets: list[Street]
    bodies: dict[str, list[int]]  # built at creation: the ground, and the whole city if no street
    robot: Robot
    lidar: Lidar
    camera: Camera
    static_ids: frozenset[int]
    reflectivity: dict[int, float]  # body id → LiDAR reflectivity of the bodies in the client
    corridor: StreetCorridor | None = None  # the street's corridor, loaded as the robot moves

    @classmethod
    def create(cls, params: SimulationParams, workdir: Path, street_index: int | None = None) -> SimContext:
        """A fresh client with the ground and the robot and, without ``street_index``, the
        whole city.

        With ``street_index`` the city's parts within ``max(lidar range, camera far)`` of
        that street's centreline (its corridor) are not built here but streamed:
        ``corridor.advance(s)`` keeps loaded exactly the CELL_M segments of it that a
        sensor can reach from any pose whose arc length lies in the same CELL_M cell as
        ``s`` (reach: the LiDAR's range or the camera frustum's farthest corner, plus the
        part's own extent), so the bodies in the client, and a frame's cost, stay bounded
        however long the street and however big the city. Nothing of the corridor is
        loaded until the first ``advance``."""
        import pybullet as pb

        client = pb.connect(pb.DIRECT)
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        pb.setPhysicsEngineParameter(fixedTimeStep=params.sim.timestep_s, deterministicOverlappingPairs=1,
                                     numSolverIterations=params.sim.solver_iterations,
                                     physicsClientId=client)
        layout = generate_city(params.world)
        corridor_parts = None
        if street_index is not None:
            margin = max(params.lidar.max_range_m, params.camera.far_m)
            corridor_parts = parts_near(layout, layout.streets[street_index - 1], margin)
        reflectivity: dict[int, float] = {}
        bodies = build_city(client, layout, workdir / "textures", None if street_index is None else [],
                            reflectivity)
        robot = Robot(client, params.robot, params.lidar, params.camera, workdir)
        reflectivity[robot.body] = REFLECTIVITY["robot"]
        corridor = None
        if corridor_parts is not None:
            cam = params.camera
            reach = max(params.lidar.max_range_m,
                        camera_reach_m(cam.far_m, cam.hfov_deg, vertical_fov_deg(cam)))
            g = robot.geometry
            # A sensor is displaced along the street from the base by at most its offset.
            slack = max(exactmath.norm(g.lidar_offset), exactmath.norm(g.camera_offset))
            corridor = StreetCorridor(client, layout, layout.streets[street_index - 1], corridor_parts,
                                      workdir / "textures", reach, slack, reflectivity)
        return cls(client, params, layout.streets, bodies, robot, Lidar(params.lidar),
                   Camera(params.camera), frozenset(bodies["ground"]), reflectivity, corridor)

    def close(self) -> None:
        import pybullet as pb

        pb.disconnect(physicsClientId=self.client)


@dataclass
class StreetResult:
    drive: str
    street: int
    frames: list[dict] = field(default_factory=list)
    metres: float = 0.0
    s_covered: tuple[float, float] = (0.0, 0.0)
    duration_s: float = 0.0
    collisions: int = 0
    avoidance_activations: int = 0
    wall_s: float = 0.0  # logs and benchmarks only, never written to outputs
    peak_bodies: int = 0  # the most corridor bodies loaded at once (logs and benchmarks only)


def street_direction(drive: DriveParams, street_index: int) -> int:
    """+1 to drive in increasing s, -1 in reverse; 'alternate' reverses even streets."""
    if drive.direction == "reverse" or (drive.direction == "alternate" and street_index % 2 == 0):
        return -1
    return 1


def stations(length: float, margin: float, spacing: float, phase: float, sign: int) -> np.ndarray:
    """Arc lengths where frames are recorded, in driving order."""
    k0 = math.ceil(margin / spacing - phase)
    s = (np.arange(k0, math.floor((length - margin) / spacing - phase) + 1) + phase) * spacing
    s = s[(s >= margin) & (s <= length - margin)]
    return s if sign > 0 else s[::-1]


@dataclass(frozen=True)
class Capture:
    rgb: np.ndarray  # (h, w, 3) uint8
    depth_m: np.ndarray  # (h, w) metres, 0 = no reading
    points: np.ndarray  # (m, 3) LiDAR returns in the sensor frame
    intensity: np.ndarray  # (m,) uint8, their 8-bit intensities


def lidar_returns(ctx: SimContext, scan: LidarScan, cond: Condition, rng: np.random.Generator,
                  max_range: float | None = None) -> LidarReturns:
    """What the LiDAR records of a scan cast with ``surfaces=True`` under ``cond``: each hit's
    reflectivity from the body it hit, its received power, then the condition. ``max_range``:
    the range the scan was cast to (default the LiDAR's), also the weather's reach (no drop or
    fog echo is drawn beyond it)."""
    lp = ctx.params.lidar
    ids, inverse = np.unique(scan.body, return_inverse=True)
    rho = np.array([ctx.reflectivity.get(int(b), 0.0) for b in ids])[inverse].reshape(scan.body.shape)
    power = received_power(rho, scan.cos_incidence, np.maximum(scan.ranges, lp.min_range_m))
    reach = lp.max_range_m if max_range is None else max_range
    return apply_lidar_condition(scan.ranges, scan.valid, power, lp.min_range_m, reach,
                                 detection_threshold(lp.min_reflectivity, lp.max_range_m),
                                 lp.intensity_saturation_m, cond, rng)


def capture_frame(ctx: SimContext, cond: Condition, rng: np.random.Generator) -> Capture:
    """Scan and render at the robot's pose, as the sensors record them under ``cond`` (sensor
    faults are applied to the recorded frames afterwards: streetloc/sensor_models/faults.py)."""
    lidar_origin, rot = ctx.robot.sensor_pose(ctx.robot.geometry.lidar_offset)
    cam_eye, _ = ctx.robot.sensor_pose(ctx.robot.geometry.camera_offset)
    scan = ctx.lidar.scan(ctx.client, lidar_origin, rot, surfaces=True)
    frame = ctx.camera.render(ctx.client, cam_eye, rot, cond)
    ret = lidar_returns(ctx, scan, cond, rng)
    rgb, depth = apply_camera_condition(frame.rgb_linear, frame.depth_m, frame.hit, frame.sin_elevation,
                                        cond, rng)
    c = ctx.params.camera
    depth[(depth < c.depth_min_m) | (depth > c.depth_max_m)] = 0.0
    return Capture(rgb, depth, (scan.directions * ret.ranges[..., None])[ret.valid], ret.intensity[ret.valid])


def record_frame(ctx: SimContext, rng: np.random.Generator, cond: Condition, out: Path, index: int) -> None:
    """Capture one frame and write it."""
    cap = capture_frame(ctx, cond, rng)
    name = f"{index:05d}"
    write_rgb_png(out / "rgb" / f"{name}.png", cap.rgb)
    write_depth_png(out / "depth" / f"{name}.png", cap.depth_m)
    write_pcd(out / "lidar" / f"{name}.pcd", cap.points, cap.intensity)


def drive_street(params: SimulationParams, drive_name: str, street_index: int, out: Path) -> StreetResult:
    """Drive one street and write its frames under ``out`` (rgb/, depth/, lidar/)."""
    import pybullet as pb

    t_start = time.perf_counter()
    drive: DriveParams = getattr(params.drives, drive_name)
    for sub in ("rgb", "depth", "lidar"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="streetloc-sim-") as work:
        ctx = SimContext.create(params, Path(work), street_index)
        try:
            result = _run(ctx, drive, drive_name, street_index, out, pb)
            result.peak_bodies = ctx.corridor.peak_bodies if ctx.corridor is not None else 0
        finally:
            ctx.close()
    result.wall_s = time.perf_counter() - t_start
    return result


def _run(ctx: SimContext, drive: DriveParams, drive_name: str, street_index: int, out: Path,
         pb) -> StreetResult:
    p, c = ctx.params, ctx.params.controller
    street = ctx.streets[street_index - 1]
    sign = street_direction(drive, street_index)
    rng = np.random.default_rng([drive.seed, street_index, 7])
    cond = drive_condition(drive.condition, drive.fog_mor_m, drive.rain_mmh)
    targets = stations(street.length, drive.start_margin_m, drive.spacing_m, drive.phase, sign)
    s_start = drive.start_margin_m if sign > 0 else street.length - drive.start_margin_m
    s_end = street.length - drive.start_margin_m if sign > 0 else drive.start_margin_m
    travel_heading = street.heading + (0.0 if sign > 0 else math.pi)
    (x0, y0), = street.to_world([s_start], [drive.lateral_offset_m])
    ctx.robot.place(float(x0), float(y0), travel_heading)
    if ctx.corridor is not None:
        ctx.corridor.advance(s_start)

    elevations = ctx.lidar.elevations
    control_az = np.arange(c.control_azimuth_steps) * 2 * math.pi / c.control_azimuth_steps
    # Only returns the Braitenberg weights count are cast (within ±135° of ahead).
    control_az = control_az[np.abs(exactmath.wrap_angle(control_az)) <= AVOIDANCE_FIELD_RAD + 1e-9]
    control_dirs = beam_directions(elevations[elevations <= 0.0], np.degrees(control_az))
    steps_per_tick = max(1, round(1.0 / (p.lidar.rate_hz * p.sim.timestep_s)))
    speed = c.cruise_speed_mps * drive.speed_scale
    g = ctx.robot.geometry
    # The wheel encoders' own noise stream: the sensors' draws stay as they were.
    o = p.odometry
    odometry = WheelOdometry(OdometryModel(g.wheel_radius, g.track, o.slip_factor, o.wheel_noise_sigma,
                                           o.wheel_scale_sigma),
                             np.random.default_rng([drive.seed, street_index, 13]))

    res = StreetResult(drive_name, street_index)
    next_target, s_prev = 0, s_start
    s_lo = s_hi = s_start
    touching: set[int] = set()
    was_avoiding, last_progress_t, best_progress = False, 0.0, 0.0
    prev_xy = np.array([x0, y0])
    max_steps = int(p.sim.max_time_per_street_s / p.sim.timestep_s)
    for step in range(max_steps):
        if step % steps_per_tick == 0:
            origin, rot = ctx.robot.sensor_pose(g.lidar_offset)
            control_range = c.threshold_m + 0.05
            scan = ctx.lidar.scan(ctx.client, origin, rot, max_range=control_range,
                                  directions=control_dirs, surfaces=True)
            control = lidar_returns(ctx, scan, cond, rng, max_range=control_range)
            ranges = control.ranges
            valid = obstacle_returns(ranges, control.valid, control.intensity,
                                     p.lidar.intensity_saturation_m, c)
            nearest = np.where(valid, ranges, np.inf).min(axis=0)
            pos, quat = ctx.robot.pose()
            yaw = pb.getEulerFromQuaternion(quat)[2]
            _, e = street.to_street(pos[:2])
            cmd = drive_command(nearest, control_az, sign * (e - drive.lateral_offset_m),
                                wrap_angle(yaw - travel_heading), speed, c)
            ctx.robot.set_wheel_speeds(*wheel_speeds(cmd, g.track, g.wheel_radius, c.track_slip_factor))
            if cmd.avoiding and not was_avoiding:
                res.avoidance_activations += 1
            was_avoiding = cmd.avoiding
        pb.stepSimulation(physicsClientId=ctx.client)
        odometry.step(*ctx.robot.wheel_speeds(), p.sim.timestep_s)
        t = (step + 1) * p.sim.timestep_s
        pos, quat = ctx.robot.pose()
        s_now, e_now = street.to_street(pos[:2])
        if ctx.corridor is not None:
            # Before a frame or the next control scan looks from this pose.
            ctx.corridor.advance(float(s_now))
        res.metres += exactmath.norm(pos[:2] - prev_xy)
        prev_xy = pos[:2].copy()
        s_lo, s_hi = min(s_lo, s_now), max(s_hi, s_now)
        contacts = {cp[2] for cp in pb.getContactPoints(bodyA=ctx.robot.body, physicsClientId=ctx.client)}
        contacts -= ctx.static_ids
        res.collisions += len(contacts - touching)
        touching = contacts
        while next_target < len(targets) and sign * (s_now - targets[next_target]) >= 0.0 > sign * (
                s_prev - targets[next_target]):
            index = len(res.frames)
            record_frame(ctx, rng, cond, out, index)
            roll, pitch, yaw = pb.getEulerFromQuaternion(quat)
            res.frames.append({
                "local": index, "time_s": t, "x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2]),
                "roll": roll, "pitch": pitch, "yaw": yaw,
                "qx": float(quat[0]), "qy": float(quat[1]), "qz": float(quat[2]), "qw": float(quat[3]),
                "street": street_index, "street_name": street.name, "s_m": float(s_now),
                "lateral_m": float(e_now), "condition": drive.condition, "avoiding": int(was_avoiding),
                "odom_x": odometry.x, "odom_y": odometry.y, "odom_yaw": odometry.yaw,
            })
            next_target += 1
        progress = sign * (s_now - s_start)
        if progress > best_progress + 0.05:
            best_progress, last_progress_t = progress, t
        s_prev = s_now
        if sign * (s_now - s_end) >= 0.0 or t - last_progress_t > 15.0:
            break
    res.duration_s = t
    res.s_covered = (float(s_lo), float(s_hi))
    return res
