import math
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from streetloc.config.params import CameraParams, ControllerParams, LidarParams, RobotParams
from streetloc.sensor_models.beams import beam_directions
from streetloc.sim.controller import braitenberg_stimuli, drive_command, wheel_speeds
from streetloc.sim.robot import Robot
from streetloc.sim.sensors import Lidar
from tests.conftest import add_box

AZ = np.radians(np.arange(0, 360, 3.0))


def _ranges_with_obstacle(az_deg: float, dist: float, width_deg: float = 20.0) -> np.ndarray:
    r = np.full(AZ.shape, np.inf)
    diff = np.degrees(np.angle(np.exp(1j * (AZ - math.radians(az_deg)))))
    r[np.abs(diff) <= width_deg / 2] = dist
    return r


@pytest.mark.parametrize("side,sign", [(30.0, -1), (-30.0, 1)])
def test_turns_away_from_an_obstacle_on_either_side(side, sign):
    c = ControllerParams()
    cmd = drive_command(_ranges_with_obstacle(side, 0.6), AZ, 0.0, 0.0, 1.5, c)
    assert cmd.avoiding and np.sign(cmd.turn_rate) == sign
    left, right = wheel_speeds(cmd, 0.62, 0.15, 1.5)
    assert (left > right) == (sign < 0)


def test_returns_beyond_threshold_are_ignored():
    c = ControllerParams(threshold_m=1.0)
    left, right, front = braitenberg_stimuli(_ranges_with_obstacle(0.0, 1.01), AZ, c.threshold_m)
    assert left == right == front == 0.0
    cmd = drive_command(_ranges_with_obstacle(20.0, 1.2), AZ, 0.0, 0.0, 1.5, c)
    assert not cmd.avoiding and cmd.turn_rate == 0.0 and cmd.speed == 1.5


def test_closer_obstacles_stimulate_more_and_brake():
    c = ControllerParams()
    near = drive_command(_ranges_with_obstacle(10.0, 0.3), AZ, 0.0, 0.0, 1.5, c)
    far = drive_command(_ranges_with_obstacle(10.0, 0.8), AZ, 0.0, 0.0, 1.5, c)
    assert near.left > far.left > 0 and near.speed < far.speed < 1.5


def test_line_following_steers_back_to_the_line():
    c = ControllerParams()
    none = np.full(AZ.shape, np.inf)
    assert drive_command(none, AZ, 0.5, 0.0, 1.5, c).turn_rate < 0  # left of the line: turn right
    assert drive_command(none, AZ, -0.5, 0.0, 1.5, c).turn_rate > 0
    assert drive_command(none, AZ, 0.0, 0.2, 1.5, c).turn_rate < 0  # heading left: turn right


@pytest.mark.parametrize("obstacle_y,away", [(0.62, -1), (-0.62, 1)])
def test_robot_in_pybullet_steers_around_a_real_obstacle(client, obstacle_y, away):
    """The controller on the real robot, reading the real LiDAR, keeps clear of a box
    that stands 4 cm beside its path, on either side."""
    lp, cp, ctrl = LidarParams(), CameraParams(), ControllerParams()
    pb.setPhysicsEngineParameter(fixedTimeStep=1 / 120, numSolverIterations=10, physicsClientId=client)
    robot = Robot(client, RobotParams(), lp, cp, Path(tempfile.mkdtemp()))
    robot.place(0.0, 0.0, 0.0)
    add_box(client, (2.5, obstacle_y, 0.4), (0.2, 0.2, 0.4))
    lidar = Lidar(lp)
    az = np.radians(np.arange(ctrl.control_azimuth_steps) * 360.0 / ctrl.control_azimuth_steps)
    dirs = beam_directions(lidar.elevations[lidar.elevations <= 0], np.degrees(az))
    ys, contacts, activated = [], 0, False
    for step in range(600):
        if step % 12 == 0:
            origin, rot = robot.sensor_pose(robot.geometry.lidar_offset)
            scan = lidar.scan(client, origin, rot, max_range=ctrl.threshold_m + 0.05, directions=dirs)
            nearest = np.where(scan.valid, scan.ranges, np.inf).min(axis=0)
            pos, quat = robot.pose()
            cmd = drive_command(nearest, az, pos[1], pb.getEulerFromQuaternion(quat)[2], 1.0, ctrl)
            activated |= cmd.avoiding
            robot.set_wheel_speeds(*wheel_speeds(cmd, robot.geometry.track, robot.geometry.wheel_radius,
                                                 ctrl.track_slip_factor))
            ys.append(pos[1])
        pb.stepSimulation(physicsClientId=client)
        contacts += len([c for c in pb.getContactPoints(bodyA=robot.body, physicsClientId=client)
                         if c[2] != 0])
    assert activated
    assert away * (max(ys) if away > 0 else min(ys)) > 0.2  # swerved away from the box
    assert robot.pose()[0][0] > 4.0  # and drove past it
    assert contacts == 0


def test_rain_speckle_is_not_supported_but_a_real_obstacle_is(client):
    """On the real control scan of a box 0.7 m ahead, under heavy rain's drop returns,
    the control filter keeps the box's returns and removes the drop returns: they gather
    past the receiver's crossover, where neighbouring drops confirm each other (the support
    rule alone keeps many), but their echoes are far weaker than a surface's."""
    from streetloc.config.conditions import drive_condition
    from streetloc.sensor_models.intensity import detection_threshold, received_power
    from streetloc.sensor_models.lidar_condition import apply_lidar_condition
    from streetloc.sim.controller import obstacle_returns, supported_returns

    lp, ctrl = LidarParams(), ControllerParams()
    add_box(client, (1.2, 0.0, 0.4), (0.2, 0.3, 0.4))
    lidar = Lidar(lp)
    az = np.radians(np.arange(ctrl.control_azimuth_steps) * 360.0 / ctrl.control_azimuth_steps)
    dirs = beam_directions(lidar.elevations[lidar.elevations <= 0], np.degrees(az))
    origin = np.array([0.5, 0.0, 0.6])
    scan = lidar.scan(client, origin, np.eye(3), max_range=ctrl.threshold_m + 0.05, directions=dirs,
                      surfaces=True)
    assert scan.valid.sum() >= 10  # the box is hit by several rays
    box_kept = supported_returns(scan.ranges, scan.valid, ctrl.support_gap_m)
    assert np.array_equal(box_kept, scan.valid)
    rng = np.random.default_rng(0)
    rain_only, support_only, box_frac, drop_count = [], [], [], []
    for _ in range(50):
        power = received_power(np.full(scan.ranges.shape, 0.3), scan.cos_incidence, scan.ranges)
        out = apply_lidar_condition(scan.ranges, scan.valid, power, lp.min_range_m,
                                    ctrl.threshold_m + 0.05,
                                    detection_threshold(lp.min_reflectivity, lp.max_range_m),
                                    lp.intensity_saturation_m, drive_condition("rain", rain_mmh=50.0), rng)
        r, v = out.ranges, out.valid
        kept = obstacle_returns(r, v, out.intensity, lp.intensity_saturation_m, ctrl)
        drops = v & ~scan.valid
        drop_count.append(drops.sum())
        rain_only.append((kept & drops).sum() / max(drops.sum(), 1))
        support_only.append((supported_returns(r, v, ctrl.support_gap_m) & drops).sum() / max(drops.sum(), 1))
        box_frac.append((kept & scan.valid).sum() / scan.valid.sum())
    assert np.mean(drop_count) >= 5  # heavy rain does put drop returns into the control scan
    assert np.mean(support_only) > 0.1  # which neighbouring drops confirm: support alone fails
    assert np.mean(rain_only) < 0.05  # with the intensity check almost none is kept
    assert np.mean(box_frac) > 0.9
    isolated = np.full((4, 10), np.inf)
    isolated[1, 4] = 0.5
    assert not supported_returns(isolated, np.isfinite(isolated), 0.15).any()
