"""The 4-wheel skid-steer robot (paper II-G, Fig. 2) as a URDF of our own.

A box body, four cylindrical wheels on continuous joints (each driven by its
own velocity-controlled motor), a LiDAR on a mast on top and a Kinect-like
camera at the front. The mast and the sensor housings are visual only, so the
LiDAR's rays never hit the robot itself.

Frames: the base frame is the body's centre, x forward, y left, z up; the
wheel axles lie in the base's z = 0 plane, so the base centre rides
``wheel_radius_m`` above the ground.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from streetloc.config.params import CameraParams, LidarParams, RobotParams
from streetloc.exact import exactmath

WHEEL_NAMES = ("front_left", "front_right", "rear_left", "rear_right")


@dataclass(frozen=True)
class RobotGeometry:
    """Where the sensors sit, in the base frame (metres)."""

    base_height: float  # base centre above flat ground
    lidar_offset: tuple[float, float, float]
    camera_offset: tuple[float, float, float]
    track: float  # distance between left and right wheel centres
    wheel_radius: float
    half_length: float
    half_width: float  # including the wheels


def robot_geometry(r: RobotParams, lidar: LidarParams, cam: CameraParams) -> RobotGeometry:
    top = r.body_height_m / 2
    track = r.body_width_m + r.wheel_width_m + 0.02
    return RobotGeometry(
        base_height=r.wheel_radius_m,
        lidar_offset=(0.0, 0.0, top + lidar.mount_height_m),
        camera_offset=(r.body_length_m / 2 + 0.03, 0.0, top + cam.mount_height_m),
        track=track,
        wheel_radius=r.wheel_radius_m,
        half_length=r.body_length_m / 2,
        half_width=track / 2 + r.wheel_width_m / 2,
    )


def _inertia_box(m: float, x: float, y: float, z: float) -> str:
    return (f'<inertia ixx="{m * (y * y + z * z) / 12:.6f}" iyy="{m * (x * x + z * z) / 12:.6f}" '
            f'izz="{m * (x * x + y * y) / 12:.6f}" ixy="0" ixz="0" iyz="0"/>')


def robot_urdf(r: RobotParams, lidar: LidarParams, cam: CameraParams) -> str:
    """The robot's URDF text."""
    g = robot_geometry(r, lidar, cam)
    L, W, H = r.body_length_m, r.body_width_m, r.body_height_m
    rad, ww, mw = r.wheel_radius_m, r.wheel_width_m, r.wheel_mass_kg
    iw_axis, iw_side = mw * rad * rad / 2, mw * (3 * rad * rad + ww * ww) / 12
    lx, ly, lz = g.lidar_offset
    cx, cy, cz = g.camera_offset
    top = H / 2
    parts = [f"""<?xml version="1.0"?>
<robot name="streetloc_skid_steer">
  <material name="body"><color rgba="0.85 0.55 0.1 1"/></material>
  <material name="dark"><color rgba="0.08 0.08 0.08 1"/></material>
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="{r.body_mass_kg}"/>{_inertia_box(r.body_mass_kg, L, W, H)}</inertial>
    <visual><geometry><box size="{L} {W} {H}"/></geometry><material name="body"/></visual>
    <visual><origin xyz="{lx} {ly} {(top + lz) / 2}"/><geometry><cylinder radius="0.02" length="{lz - top}"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="{lx} {ly} {lz}"/><geometry><cylinder radius="0.05" length="0.07"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="{cx - 0.03} {cy} {cz}"/><geometry><box size="0.06 0.25 0.05"/></geometry><material name="dark"/></visual>
    <collision><geometry><box size="{L} {W} {H}"/></geometry></collision>
  </link>"""]
    for name in WHEEL_NAMES:
        x = (L / 2 - rad * 0.9) * (1 if name.startswith("front") else -1)
        y = g.track / 2 * (1 if name.endswith("left") else -1)
        parts.append(f"""
  <link name="{name}_wheel">
    <inertial><mass value="{mw}"/><inertia ixx="{iw_side:.6f}" iyy="{iw_side:.6f}" izz="{iw_axis:.6f}" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="{rad}" length="{ww}"/></geometry><material name="dark"/></visual>
    <collision><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="{rad}" length="{ww}"/></geometry></collision>
  </link>
  <joint name="{name}_joint" type="continuous">
    <parent link="base_link"/><child link="{name}_wheel"/>
    <origin xyz="{x} {y} 0"/><axis xyz="0 1 0"/>
  </joint>""")
    parts.append("\n</robot>\n")
    return "".join(parts)


class Robot:
    """The robot in a pybullet client: spawn, place, drive its four motors, read its pose."""

    def __init__(self, client: int, r: RobotParams, lidar: LidarParams, cam: CameraParams,
                 urdf_dir: Path) -> None:
        import pybullet as pb

        self._pb, self.client, self.params = pb, client, r
        self.geometry = robot_geometry(r, lidar, cam)
        urdf = urdf_dir / "robot.urdf"
        urdf.write_text(robot_urdf(r, lidar, cam))
        self.body = pb.loadURDF(str(urdf), [0, 0, self.geometry.base_height + 0.01],
                                physicsClientId=client)
        self.wheels = list(range(pb.getNumJoints(self.body, physicsClientId=client)))
        for j in self.wheels:
            # Rolling needs grip; skid-steer turning needs the sideways slip.
            pb.changeDynamics(self.body, j, lateralFriction=r.wheel_friction, rollingFriction=0.0,
                              spinningFriction=0.0, physicsClientId=client)
        self.set_wheel_speeds(0.0, 0.0)

    def place(self, x: float, y: float, yaw: float) -> None:
        pb = self._pb
        pb.resetBasePositionAndOrientation(self.body, [x, y, self.geometry.base_height + 0.005],
                                           pb.getQuaternionFromEuler([0, 0, yaw]),
                                           physicsClientId=self.client)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        for j in self.wheels:
            pb.resetJointState(self.body, j, 0.0, 0.0, physicsClientId=self.client)

    def set_wheel_speeds(self, left_rad_s: float, right_rad_s: float) -> None:
        """Velocity targets of the four motors (left pair, right pair)."""
        targets = [left_rad_s if WHEEL_NAMES[j].endswith("left") else right_rad_s for j in self.wheels]
        self._pb.setJointMotorControlArray(self.body, self.wheels, self._pb.VELOCITY_CONTROL,
                                           targetVelocities=targets,
                                           forces=[self.params.motor_force_nm] * len(self.wheels),
                                           physicsClientId=self.client)

    def wheel_speeds(self) -> tuple[float, float]:
        """Measured angular speeds (rad/s) of the left and right wheel pairs (each pair's mean),
        as the wheel encoders read them."""
        states = self._pb.getJointStates(self.body, self.wheels, physicsClientId=self.client)
        left = [s[1] for j, s in zip(self.wheels, states) if WHEEL_NAMES[j].endswith("left")]
        right = [s[1] for j, s in zip(self.wheels, states) if not WHEEL_NAMES[j].endswith("left")]
        return sum(left) / len(left), sum(right) / len(right)

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Base position (3,) and orientation quaternion (x, y, z, w)."""
        pos, quat = self._pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return np.asarray(pos), np.asarray(quat)

    def sensor_pose(self, offset: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """World position of a base-frame offset, and the base's rotation matrix."""
        pos, quat = self.pose()
        rot = np.asarray(self._pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
        return pos + exactmath.matmul(rot, np.asarray(offset, dtype=np.float64)), rot
