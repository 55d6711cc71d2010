"""The tracked ICP modes over a drive: registration tracking on the odometry, re-localized by the filter.

A kidnapped filter (:mod:`streetloc.tracking.bayes_filter`) can hold a wrong place for a few frames where
two places look alike (measured: the camera's first street, frames 3–8, ~62 m off, while the
frames before were registered right). A robot that has registered its scan once need not ask
the filter again: it carries its last kept pose on by the wheel odometry and registers the
next frame from there, against the map scan nearest the predicted pose — registration
tracking, as a LiDAR or depth odometry front end does on a map. The filter's estimate stays
the re-localizer. Per frame, causally:

1. **Follow**: with a kept pose earlier in the segment, at most ``hold_m`` metres of
   odometry back, register from its odometry prediction. The result is kept when the
   registration is plausible (``fitness`` at least the ICP check's) and moved the prediction
   by at most ``follow_step_m`` (odometry drifts centimetres per frame; a larger jump is ICP
   sliding along a lone facade).
2. **Re-localize**: while the followed pose lies more than ``max_correction_m`` (the ICP
   check's) from the filter's estimate, the metres driven are summed; past
   ``relocalize_m`` the filter's match is registered too, and takes over where the ICP check
   keeps it and it fits at least as well as the followed registration (a wrong early
   registration does not carry on for ever). Otherwise the followed pose stays: a filter
   that has not settled yet (a segment's first frames) must not replace a registered track
   by a place it cannot register, nor by one that fits worse.
3. **Match**: otherwise the registration at the filter's match (as a single frame's ICP
   mode), kept by the ICP check.
4. **Hold**: otherwise the prediction itself, when it lies within ``max_correction_m`` of the
   filter's estimate (a camera facing open space sees nothing to register); else the
   filter's estimate.

With ``follow_step_m`` 0 steps 1–2 are off and the result is the match's registration with
the hold, as before registration tracking.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from streetloc.exact import exactmath
from streetloc.sim.odometry import odometry_increment

# A frame's pose source (``FollowResult.source``).
OWN, MATCH, FOLLOWED, HELD = 0, 1, 2, 3

Registration = tuple[np.ndarray, float]  # (world pose x, y, yaw; fitness)
MatchRegistration = tuple[np.ndarray, float, bool]  # and whether the ICP check kept it


@dataclass(frozen=True)
class FollowSpec:
    hold_m: float = 10.0  # track.icp_hold_m
    follow_step_m: float = 0.5  # track.icp_follow_step_m (0: no registration tracking)
    relocalize_m: float = 5.0  # track.icp_relocalize_m
    max_correction_m: float = 2.0  # the ICP check's (streetloc.icp.registration.IcpSpec)
    min_fitness: float = 0.3  # the ICP check's


@dataclass(frozen=True)
class FollowResult:
    pose: np.ndarray  # (n, 3) x, y, yaw
    fitness: np.ndarray  # (n,) of the registration the pose came from (else of the match's; 0: none)
    source: np.ndarray  # (n,) OWN | MATCH | FOLLOWED | HELD


def carry_pose(pose: np.ndarray, odom_from: np.ndarray, odom_to: np.ndarray) -> tuple[np.ndarray, float]:
    """``pose`` moved by the odometry's motion from ``odom_from`` to ``odom_to`` (each x, y, yaw
    in the drive's odometry frame); and the distance moved."""
    fwd, left, turn = odometry_increment(*odom_from, *odom_to)
    x, y, yaw = pose
    c, s = float(exactmath.cos(np.array(yaw))), float(exactmath.sin(np.array(yaw)))
    heading = float(exactmath.wrap_angle(yaw + turn))
    moved = np.array([x + c * fwd - s * left, y + s * fwd + c * left, heading])
    return moved, math.hypot(fwd, left)


def follow_drive(segments: np.ndarray, odometry: np.ndarray, own_pose: np.ndarray,
                 register_at: Callable[[int, np.ndarray], Registration | None],
                 register_match: Callable[[int], MatchRegistration | None], spec: FollowSpec) -> FollowResult:
    """Poses of a tracked ICP mode (see the module docstring).

    ``segments`` (n,) recording segment per frame; ``odometry`` (n, 3) the frames'
    ``odom_x, odom_y, odom_yaw``; ``own_pose`` (n, 3) the filter's estimate per frame;
    ``register_at(t, predicted)`` the registration of frame ``t`` started from a predicted
    world pose, ``register_match(t)`` the one started from the filter's match, each (world
    pose, fitness; the match's also whether the ICP check kept it) or None when the frame has
    nothing to register. ``register_match`` is called for frames that are not followed, and
    for followed ones past ``relocalize_m`` of disagreement."""
    n = len(segments)
    pose = np.array(own_pose, dtype=float, copy=True)
    fitness = np.zeros(n)
    source = np.full(n, OWN, np.int64)
    last = -1  # the frame of the segment's last kept pose
    disagree_m = 0.0
    for t in range(n):
        if last >= 0 and segments[last] != segments[t]:
            last, disagree_m = -1, 0.0
        predicted = None
        if last >= 0 and spec.hold_m > 0:
            moved, dist = carry_pose(pose[last], odometry[last], odometry[t])
            if dist <= spec.hold_m:
                predicted = moved
        if predicted is not None and spec.follow_step_m > 0:
            reg = register_at(t, predicted)
            if reg is not None:
                fitness[t] = reg[1]
                step = math.hypot(reg[0][0] - predicted[0], reg[0][1] - predicted[1])
                if reg[1] >= spec.min_fitness and step <= spec.follow_step_m:
                    off = math.hypot(reg[0][0] - own_pose[t][0], reg[0][1] - own_pose[t][1])
                    driven = math.hypot(*(odometry[t, :2] - odometry[t - 1, :2])) if t > 0 else 0.0
                    disagree_m = disagree_m + driven if off > spec.max_correction_m else 0.0
                    if disagree_m > spec.relocalize_m:
                        # Re-localize: the filter has disagreed too long; its match takes over
                        # where it registers, kept by the ICP check, at least as well.
                        match = register_match(t)
                        if match is not None and match[2] and match[1] >= reg[1]:
                            pose[t], fitness[t], source[t] = match[0], match[1], MATCH
                            last, disagree_m = t, 0.0
                            continue
                    pose[t], source[t], last = reg[0], FOLLOWED, t
                    continue
        reg = register_match(t)
        if reg is not None:
            fitness[t] = reg[1]
            if reg[2]:
                pose[t], source[t], last = reg[0], MATCH, t
                continue
        if predicted is not None and math.hypot(predicted[0] - own_pose[t][0],
                                                predicted[1] - own_pose[t][1]) <= spec.max_correction_m:
            pose[t], source[t] = predicted, HELD
    return FollowResult(pose, fitness, source)
