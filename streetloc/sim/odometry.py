"""Wheel odometry of the skid-steer robot: what its wheel encoders say it drove.

The encoders measure each wheel's angular speed; the robot's motion is dead-reckoned
from them with the skid-steer kinematic model (Mandow et al., "Experimental kinematics
for wheeled skid-steer mobile robots", IROS 2007): forward speed ``v = r (ω_l + ω_r) / 2``
and yaw rate ``ω = r (ω_r − ω_l) / (χ · b)``, where ``b`` is the track and ``χ ≥ 1`` the
slip factor (skid-steer wheels slide sideways while turning, so the effective track is
wider than the geometric one). The integration is the midpoint rule at the physics rate.

Seeded errors, as real encoders and tyres have them: per drive and side a scale error
(tyre radius and calibration, ``wheel_scale_sigma``) and per step a relative white noise
(``wheel_noise_sigma``). Nothing of the ground truth enters: only the wheels' joint speeds,
which a real robot's encoders read.

The pose is in the drive's own frame: (0, 0, 0) where the robot was placed, x along its
heading then. Float64 ``cos``/``sin`` and element-wise arithmetic only: the same bits on
every CPU (``streetloc.exact.exactmath``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class OdometryModel:
    wheel_radius_m: float
    track_m: float
    slip_factor: float
    wheel_noise_sigma: float = 0.0
    wheel_scale_sigma: float = 0.0


@dataclass
class WheelOdometry:
    """Dead reckoning from wheel speeds, with the model's seeded errors."""

    model: OdometryModel
    rng: np.random.Generator
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    _scale: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self._scale = 1.0 + self.model.wheel_scale_sigma * self.rng.standard_normal(2)

    def step(self, left_rad_s: float, right_rad_s: float, dt_s: float) -> None:
        """Integrate one time step of measured left and right wheel speeds."""
        m = self.model
        noise = 1.0 + m.wheel_noise_sigma * self.rng.standard_normal(2)
        left = left_rad_s * self._scale[0] * noise[0]
        right = right_rad_s * self._scale[1] * noise[1]
        v = m.wheel_radius_m * (left + right) / 2.0
        w = m.wheel_radius_m * (right - left) / (m.slip_factor * m.track_m)
        mid = self.yaw + w * dt_s / 2.0
        self.x += v * float(np.cos(mid)) * dt_s
        self.y += v * float(np.sin(mid)) * dt_s
        self.yaw = float((self.yaw + w * dt_s + np.pi) % (2 * np.pi) - np.pi)

    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw


def odometry_increment(x0: float, y0: float, yaw0: float, x1: float, y1: float, yaw1: float
                       ) -> tuple[float, float, float]:
    """The motion from pose 0 to pose 1 in pose 0's frame: (forward, left, turn)."""
    c, s = float(np.cos(yaw0)), float(np.sin(yaw0))
    dx, dy = x1 - x0, y1 - y0
    turn = float((yaw1 - yaw0 + np.pi) % (2 * np.pi) - np.pi)
    return c * dx + s * dy, -s * dx + c * dy, turn
