"""LiDAR intensity: reflectivity, incidence and range (streetloc/sensor_models/intensity.py), on a
real scene."""

import math

import numpy as np
import pybullet as pb
import pytest

from streetloc.config.params import LidarParams
from streetloc.sensor_models.intensity import (
    REFLECTIVITY,
    detection_threshold,
    facade_reflectivity,
    intensity_8bit,
    received_power,
)
from streetloc.sim.sensors import Lidar
from tests.conftest import add_box


def test_power_follows_the_lidar_equation():
    assert received_power(0.35, 1.0, 10.0) == pytest.approx(0.35 / math.pi / 100.0)
    # half the cosine, half the power; twice the range, a quarter
    assert received_power(0.35, 0.5, 10.0) == pytest.approx(received_power(0.35, 1.0, 10.0) / 2)
    assert received_power(0.35, 1.0, 20.0) == pytest.approx(received_power(0.35, 1.0, 10.0) / 4)
    # the threshold: a 5 % target at 30 m is just seen, a 4 % one not
    threshold = detection_threshold(0.05, 30.0)
    assert received_power(0.05, 1.0, 30.0) >= threshold > received_power(0.04, 1.0, 30.0)


def test_intensity_is_8_bit_and_saturates_at_the_stated_range():
    sat = 5.0
    assert intensity_8bit(received_power(1.0, 1.0, sat), sat) == 255
    assert intensity_8bit(received_power(1.0, 1.0, 2.0), sat) == 255  # nearer: capped
    assert intensity_8bit(received_power(1.0, 1.0, 10.0), sat) == round(255 / 4)
    assert intensity_8bit(np.array([0.0]), sat).dtype == np.uint8


def test_materials_are_ordered_as_documented():
    assert REFLECTIVITY["marking"] > REFLECTIVITY["sidewalk"] > REFLECTIVITY["ground"]
    assert REFLECTIVITY["tree_crown"] > REFLECTIVITY["tree_trunk"]  # foliage is bright at 905 nm
    assert facade_reflectivity(0.0) == REFLECTIVITY["building"]
    assert facade_reflectivity(0.0) > facade_reflectivity(0.4) > facade_reflectivity(1.0)


def test_intensity_falls_with_range_and_incidence_on_a_real_scene(client):
    """A wall ahead and a wall turned 60° off the rays: the scan's incidence cosines match the
    geometry, and the intensity falls with range and with incidence."""
    near = add_box(client, (4.5, -3.0, 2.0), (0.5, 2.0, 2.0))  # face at x = 4, y in [-5, -1]
    far = add_box(client, (12.5, 3.0, 2.0), (0.5, 2.0, 2.0))  # face at x = 12, y in [1, 5]
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05, 3.0, 2.0], physicsClientId=client)
    turn = pb.getQuaternionFromEuler([0, 0, math.radians(60)])  # behind, its normal 60° off the x axis
    slanted = pb.createMultiBody(0, col, -1, [-6.0, 0.0, 2.0], turn, physicsClientId=client)
    lidar = Lidar(LidarParams(beams=16, azimuth_steps=360))
    scan = lidar.scan(client, np.array([0.0, 0.0, 1.0]), np.eye(3), surfaces=True)
    flat = lidar.elevations.tolist().index(min(lidar.elevations, key=abs))  # the beam nearest 0°
    az = np.radians(lidar.azimuths)

    cos_el = math.cos(math.radians(lidar.elevations[flat]))
    hit_x = scan.ranges[flat] * cos_el * np.cos(az)

    def on(body, face_x=None):
        """The flat beam's hits on ``body`` (on its face at x = face_x, not its sides)."""
        hit = scan.valid[flat] & (scan.body[flat] == body)
        return hit if face_x is None else hit & (np.abs(hit_x - face_x) < 1e-3)

    for body, face_x in ((near, 4.0), (far, 12.0)):
        hit = on(body, face_x)
        assert hit.sum() > 5
        # a plane x = face: cos θ = |cos(azimuth)| · cos(elevation), range = face / that
        expected = np.abs(np.cos(az[hit])) * cos_el
        np.testing.assert_allclose(scan.cos_incidence[flat, hit], expected, atol=1e-6)
        np.testing.assert_allclose(scan.ranges[flat, hit], face_x / expected, rtol=1e-4)
    behind = on(slanted)
    straight = np.abs(az[behind] - math.pi).argmin()  # the ray straight back meets it 60° off
    assert scan.cos_incidence[flat, behind][straight] == pytest.approx(math.cos(math.radians(60)), abs=0.02)

    rho = np.full(scan.ranges.shape, REFLECTIVITY["building"])
    intensity = intensity_8bit(received_power(rho, scan.cos_incidence, scan.ranges), 5.0)[flat]
    ahead_near = on(near, 4.0) & (np.abs(np.cos(az)) > 0.95)
    ahead_far = on(far, 12.0) & (np.abs(np.cos(az)) > 0.95)
    assert intensity[ahead_near].min() > intensity[ahead_far].max()  # range
    # incidence: on the near wall, the rays closer to its normal return more
    hit = on(near, 4.0)
    order = np.argsort(-scan.cos_incidence[flat, hit] / scan.ranges[flat, hit] ** 2)
    assert (np.diff(intensity[hit].astype(int)[order]) <= 0).all()


def test_apparent_reflectivity_inverts_the_8bit_intensity_below_saturation():
    from streetloc.sensor_models.intensity import apparent_reflectivity
    rho = np.array([0.05, 0.1, 0.3, 0.5])
    r = np.array([9.0, 12.0, 20.0, 29.0])
    i = intensity_8bit(received_power(rho, np.ones(4), r), 5.0)
    assert (i < 255).all()
    est = apparent_reflectivity(i, r, 5.0)
    # 8-bit quantization: within half a step of the intensity, scaled by (R/s)²
    assert np.all(np.abs(est - rho) <= 0.5 / 255 * (r / 5.0) ** 2 + 1e-12)
    near = intensity_8bit(received_power(np.array([0.3]), np.ones(1), np.array([1.0])), 5.0)
    assert near[0] == 255 and apparent_reflectivity(near, np.array([1.0]), 5.0)[0] <= 0.3
