"""The camera-view wedges turned by a yaw (``images.fov_yaw_offsets_deg``), on a real pybullet
scene, and the camera-only database that holds them.

The LiDAR scans a wall and a box twice from the same place: at the robot's heading and turned
by exactly five azimuth steps. The wedge cut from the first scan and turned by that yaw must be
the wedge the turned scan gives (the same rays hit the same surfaces), and differ from the
unturned one.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pybullet as pb
import pytest
from scipy.spatial import cKDTree

from streetloc.config.params import Params
from streetloc.imaging.frames import frame_images, image_specs, turn_about_z
from streetloc.imaging.kinds import FOV_KINDS, drive_kinds, split_turned_view, turned_view_kind
from streetloc.place.localizer import Block, _turned_database, database_blocks
from streetloc.place.modes import MODES
from streetloc.sim.recording import sensors_description
from streetloc.sim.sensors import Lidar

YAW = 0.25  # the robot's heading, radians
TURN_DEG = 5.0  # five of the LiDAR's 1° azimuth steps: the turned scan's rays are the first's


def _box(client: int, center: tuple[float, float, float], half: tuple[float, float, float]) -> None:
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    pb.createMultiBody(0, col, -1, center, physicsClientId=client)


def _yaw_rotation(yaw: float) -> np.ndarray:
    return np.array(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler([0, 0, yaw]))).reshape(3, 3)


@pytest.fixture(scope="module")
def scans() -> dict[float, np.ndarray]:
    """The scan's points (sensor frame) at headings YAW, YAW + 5°, YAW + π and YAW + π + 5°."""
    params = Params()
    sensors = sensors_description(params.simulation)
    lidar = Lidar(params.lidar)
    origin = np.array([0.0, 0.0, sensors["base_height_m"] + sensors["lidar"]["mount_xyz_base"][2]])
    client = pb.connect(pb.DIRECT)
    try:
        _box(client, (0.0, 0.0, -0.05), (30.0, 30.0, 0.05))  # the ground
        for sign in (1.0, -1.0):  # a wall ahead and one behind, posts and boxes before each
            _box(client, (sign * 12.0, 0.0, 4.0), (0.2, 15.0, 4.0))
            for k, along in enumerate(np.arange(2.0, 11.0, 1.5)):
                side = (-1.0) ** k * (0.8 + 0.4 * k)
                _box(client, (sign * along, side, 0.6 + 0.2 * k), (0.25, 0.25, 0.6 + 0.2 * k))
        out = {}
        for turn in (0.0, TURN_DEG, 180.0, 180.0 + TURN_DEG):
            out[turn] = lidar.scan(client, origin, _yaw_rotation(YAW + math.radians(turn))).points()
    finally:
        pb.disconnect(physicsClientId=client)
    return out


@pytest.fixture(scope="module")
def specs():
    params = Params()
    return image_specs(params.images, sensors_description(params.simulation))


def _wedges(points: np.ndarray, specs, kinds: tuple[str, ...]) -> dict[str, np.ndarray]:
    return frame_images(points, None, None, specs, kinds)


@pytest.mark.parametrize("wedge, turned_heading", [("lidar25d_fov", TURN_DEG),
                                                   ("lidar25d_fov_back", 180.0 + TURN_DEG)])
def test_a_turned_wedge_is_what_the_turned_sensor_sees(scans, specs, wedge, turned_heading):
    kind = turned_view_kind(wedge, TURN_DEG)
    turned = _wedges(scans[0.0], specs, (wedge, kind))
    # The front wedge of the scan taken at the turned heading (for the back wedge: turned round too).
    seen = _wedges(scans[turned_heading], specs, ("lidar25d_fov",))["lidar25d_fov"]
    occupied = seen.any(axis=2)
    assert occupied.sum() > 40  # a top view: walls and posts are lines and dots
    differs = (turned[kind] != seen).any(axis=2)
    assert differs.sum() <= 0.02 * occupied.sum(), f"{differs.sum()} of {occupied.sum()} pixels differ"
    # The unturned wedge is another image: the comparison above can fail.
    assert (turned[wedge] != seen).any(axis=2).sum() > 0.2 * occupied.sum()


def test_turning_about_z_is_the_sensor_frame_turned(scans):
    # The returns of ray k + 5 of the first scan, turned by 5°, are those of ray k of the second.
    a, b = scans[0.0], scans[TURN_DEG]
    turned = turn_about_z(a, TURN_DEG)
    dist, _ = cKDTree(b).query(turned)  # nearly every turned point has its twin within a micron
    assert np.median(dist) < 1e-6 and (dist < 1e-3).mean() > 0.99
    np.testing.assert_allclose(np.linalg.norm(turned, axis=1), np.linalg.norm(a, axis=1), rtol=1e-12)


def test_turned_view_kinds_round_trip_and_only_the_map_has_them():
    p = Params().images
    for wedge in FOV_KINDS:
        for yaw in (-5.0, -2.5, 2.5, 5.0, 12.0, 1e-5, -30.0):
            assert split_turned_view(turned_view_kind(wedge, yaw)) == (wedge, yaw)
    assert split_turned_view("lidar25d_fov_yaw+5_pixels") == ("lidar25d_fov_yaw+5_pixels", 0.0)
    with pytest.raises(ValueError, match="camera-view wedges"):
        turned_view_kind("lidar25d", 5.0)
    turned = [k for k in drive_kinds("map", p) if split_turned_view(k)[1]]
    assert len(turned) == 2 * len(p.fov_yaw_offsets_deg)
    assert not any(split_turned_view(k)[1] for k in drive_kinds("query", p))


def test_the_camera_only_database_holds_every_turned_wedge():
    p = Params()
    kinds = drive_kinds("map", p.images)
    blocks = database_blocks(MODES["depth25d"], p.localize, kinds)
    assert blocks[:2] == [Block("lidar25d_fov", False), Block("lidar25d_fov_back", True)]
    offsets = p.images.fov_yaw_offsets_deg
    assert blocks[2:] == ([Block(turned_view_kind("lidar25d_fov", d), False, d) for d in offsets]
                          + [Block(turned_view_kind("lidar25d_fov_back", d), True, d) for d in offsets])
    # The 360° modes' databases are as before.
    assert database_blocks(MODES["lidar"], p.localize, kinds) == database_blocks(MODES["lidar"], p.localize)
    assert len(database_blocks(MODES["depth25d"], p.localize)) == 2
    db = pd.DataFrame({"x": [1.0, 2.0], "y": [0.0, 0.5], "yaw": [0.1, 3.0], "street": [0, 0],
                       "frame": [7, 8]})
    _, yaw, _, frame, turned = _turned_database(db, blocks)
    assert frame.tolist() == [7, 8] * len(blocks) and turned.sum() == 2 * (1 + len(offsets))
    expect = np.concatenate([db["yaw"].to_numpy() + math.pi * b.turned + math.radians(b.yaw_deg)
                             for b in blocks])
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - expect))), 0.0, atol=1e-12)
    np.testing.assert_array_equal(yaw[:2], db["yaw"].to_numpy())  # the unturned block's own yaw, bit for bit

