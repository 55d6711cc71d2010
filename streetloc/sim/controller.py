"""Braitenberg 3b obstacle avoidance blended with street-line following (paper II-H, Fig. 3).

Avoidance: LiDAR returns farther than ``threshold_m`` are ignored; each
remaining return gives the stimulus ``a = 1 − r/threshold``. Stimuli within
±135° of straight ahead are weighted by ``(1 + cos(azimuth))/2`` (straight
ahead counts most, alongside half, so that the robot keeps clear while it
passes an obstacle and its rear does not swing into it) and summed, as an integral over azimuth in radians,
for the left side (azimuth > 0) and the right side (azimuth < 0). The turn
rate is ``−avoid_gain·(L − R)``: away from the stronger side; the speed drops
with the nearest stimulus straight ahead.

Line following: a heading reference ``−atan(k_e·e)`` towards the drive's line
(``e`` the lateral error, left of travel positive), tracked with gain
``k_h``. While avoidance is active, line following is faded out in proportion
to the stimulus so that it cannot push the robot back into the obstacle.

Return support: a solid obstacle within the threshold is hit by neighbouring
rays (adjacent azimuths or beams) at nearly the same range, a raindrop or a
speckle by one ray alone. ``supported_returns`` keeps a return only when one
of its eight neighbours on the beam × azimuth grid lies within
``support_gap_m`` of its range, so that rain does not make the robot weave.
Rain drops in heavy rain are dense enough, just past the receiver's crossover
(0.9–1.0 m, streetloc/sensor_models/weather.py), for neighbouring rays' drops to confirm one
another; but a drop's echo is ~two orders of magnitude weaker than a surface's at
the same range. ``obstacle_returns`` therefore first keeps only the returns whose
intensity, range-compensated, stands for a surface of at least
``min_obstacle_reflectivity`` (a saturated return always counts), then applies the
support rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from streetloc.config.params import ControllerParams
from streetloc.exact import exactmath
from streetloc.sensor_models.intensity import apparent_reflectivity

AVOIDANCE_FIELD_RAD = math.radians(135.0)  # returns farther round than this are not weighted


@dataclass(frozen=True)
class Command:
    speed: float  # m/s
    turn_rate: float  # rad/s, counter-clockwise positive
    left: float  # summed stimulus, left side
    right: float  # summed stimulus, right side

    @property
    def avoiding(self) -> bool:
        return self.left + self.right > 0.0


def braitenberg_stimuli(ranges: np.ndarray, azimuth_rad: np.ndarray, threshold: float,
                        azimuth_step_rad: float | None = None) -> tuple[float, float, float]:
    """(left, right, front) stimuli from per-azimuth nearest ranges (inf = no return).

    ``azimuth_step_rad`` defaults to a full circle over ``len(azimuth_rad)``; pass it
    when only a sector of the scan is given.
    """
    a = np.clip(1.0 - ranges / threshold, 0.0, 1.0)
    az = exactmath.wrap_angle(azimuth_rad)
    w = np.where(np.abs(az) <= AVOIDANCE_FIELD_RAD, 0.5 * (1.0 + np.cos(az)), 0.0)
    d_az = 2 * math.pi / len(azimuth_rad) if azimuth_step_rad is None else azimuth_step_rad
    left = float(np.sum((w * a)[az > 0]) * d_az)
    right = float(np.sum((w * a)[az < 0]) * d_az)
    front = float(np.max(a[np.abs(az) < math.radians(30)], initial=0.0))
    return left, right, front


def supported_returns(ranges: np.ndarray, valid: np.ndarray, max_gap_m: float) -> np.ndarray:
    """The returns (``valid`` on a beams × azimuths grid) that a neighbouring ray confirms:
    one of the eight adjacent cells holds a return within ``max_gap_m`` of the same range."""
    r = np.pad(np.where(valid, ranges, np.nan), 1, constant_values=np.nan)
    h, w = ranges.shape
    support = np.zeros(ranges.shape, dtype=bool)
    centre = r[1:-1, 1:-1]
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                support |= np.abs(r[1 + di:1 + di + h, 1 + dj:1 + dj + w] - centre) <= max_gap_m
    return valid & support


def obstacle_returns(ranges: np.ndarray, valid: np.ndarray, intensity: np.ndarray,
                     saturation_m: float, c: ControllerParams) -> np.ndarray:
    """The control scan's returns (beams × azimuths) the avoidance counts: bright enough for
    a surface (``c.min_obstacle_reflectivity``), then confirmed by a neighbour
    (``c.support_gap_m``); either check is off at 0."""
    keep = valid
    if c.min_obstacle_reflectivity > 0:
        bright = (intensity == 255) | (apparent_reflectivity(intensity, ranges, saturation_m)
                                       >= c.min_obstacle_reflectivity)
        keep = keep & bright
    if c.support_gap_m > 0:
        keep = supported_returns(ranges, keep, c.support_gap_m)
    return keep


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def drive_command(ranges: np.ndarray, azimuth_rad: np.ndarray, lateral_error: float,
                  heading_error: float, speed: float, c: ControllerParams) -> Command:
    """The wheel command for one control tick.

    ``lateral_error``: distance left of the drive line (travel frame);
    ``heading_error``: robot yaw minus the travel heading.
    """
    left, right, front = braitenberg_stimuli(ranges, azimuth_rad, c.threshold_m,
                                             2 * math.pi / c.control_azimuth_steps)
    avoid = -c.avoid_gain * (left - right)
    heading_ref = -math.atan(c.line_gain_lateral * lateral_error)
    follow = -c.line_gain_heading * wrap_angle(heading_error - heading_ref)
    fade = min(1.0, c.fade_gain * (left + right))
    turn = float(np.clip(avoid + (1.0 - fade) * follow, -c.max_turn_rate_rps, c.max_turn_rate_rps))
    v = speed * (1.0 - c.brake_gain * front)
    return Command(v, turn, left, right)


def wheel_speeds(cmd: Command, track: float, wheel_radius: float, slip_factor: float
                 ) -> tuple[float, float]:
    """Skid-steer (v, ω) → left and right wheel angular speeds (rad/s)."""
    half = track * slip_factor / 2
    left = (cmd.speed - cmd.turn_rate * half) / wheel_radius
    return left, (cmd.speed + cmd.turn_rate * half) / wheel_radius
