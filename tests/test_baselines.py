import math

import numpy as np
import pytest

from streetloc.icp.registration import icp_relative_pose, icp_target, refine_pose, yaw_matrix
from streetloc.place.scancontext import (
    ScanContextIndex,
    ScanContextSpec,
    column_shift_distance,
    scan_context,
)
from tests.test_pca25d import synthetic_scan


def _rot_z(points: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return points @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T


def test_scan_context_of_a_scan_rotated_by_one_sector_matches_at_that_shift():
    spec = ScanContextSpec()
    pts = synthetic_scan()
    a = scan_context(pts, 0.55, spec)
    sector = 2 * math.pi / spec.sectors
    # Points turned by +1 sector: what a sensor yawed by −1 sector sees.
    b = scan_context(_rot_z(pts, sector), 0.55, spec)
    # The descriptor turns by one column (up to points on bin borders, which may fall either side).
    assert np.mean(np.isclose(np.roll(a, 1, axis=1), b, atol=1e-3)) > 0.97
    dist, shift = column_shift_distance(b, a[None])
    assert shift[0] == 1 and dist[0] < 0.05
    index = ScanContextIndex(np.stack([scan_context(synthetic_scan(seed=5)[::3], 0.55, spec), a]), spec)
    best, d, yaw = index.query(b)
    assert best == 1 and yaw == pytest.approx(-sector) and d < 0.05


def test_ring_key_is_invariant_to_yaw():
    from streetloc.place.scancontext import ring_key

    # The synthetic scan's azimuths lie on a 1° grid, on the 6° sector borders every sixth:
    # half a degree off puts every point inside a sector.
    pts = _rot_z(synthetic_scan(), math.radians(0.5))
    key = ring_key(scan_context(pts, 0.55))
    # Turned by a whole number of sectors the bins only roll: each ring's mean stays.
    turned = ring_key(scan_context(_rot_z(pts, 7 * 2 * math.pi / 60), 0.55))
    np.testing.assert_allclose(key, turned, atol=1e-9)


@pytest.mark.parametrize("turned", [False, True])
def test_icp_recovers_a_known_offset(turned):
    """A scan taken 0.8 m ahead, 0.6 m to the left and turned 4° (or 184°) from the map scan."""
    map_pts = synthetic_scan()
    dx, dy, dyaw = 0.8, 0.6, math.radians(4.0) + (math.pi if turned else 0.0)
    # Query sensor pose in the map sensor's frame: T = (R(dyaw), (dx, dy)); the query sees R^T (p − t).
    query_pts = _rot_z(map_pts - np.array([dx, dy, 0.0]), -dyaw)
    rel, fitness = icp_relative_pose(query_pts, icp_target(map_pts), yaw_matrix(math.pi if turned else 0.0))
    assert fitness > 0.9
    np.testing.assert_allclose(rel[:2, 3], [dx, dy], atol=0.05)
    err = (math.atan2(rel[1, 0], rel[0, 0]) - dyaw + math.pi) % (2 * math.pi) - math.pi
    assert abs(err) < math.radians(0.5)
    xy, yaw = refine_pose(np.array([10.0, 5.0]), math.pi / 2, rel)
    np.testing.assert_allclose(xy, [10.0 - dy, 5.0 + dx], atol=0.05)


def test_depth_icp_two_passes_recover_a_known_offset():
    """The camera's settings (DEPTH_ICP: a 1 m pass, then a 0.5 m one) on a scan 0.5 m ahead,
    0.4 m left and turned 3°, with range noise growing with the range squared as a depth
    camera's does: the narrow pass ends closer than the wide one alone."""
    import dataclasses

    from streetloc.icp.registration import DEPTH_ICP

    map_pts = synthetic_scan()
    dx, dy, dyaw = 0.5, 0.4, math.radians(3.0)
    query = _rot_z(map_pts - np.array([dx, dy, 0.0]), -dyaw)
    r = np.linalg.norm(query, axis=1, keepdims=True)
    query = query * (1.0 + np.random.default_rng(3).normal(0.0, 0.002, (len(query), 1)) * r)
    target = icp_target(map_pts, DEPTH_ICP)
    rel, fitness = icp_relative_pose(query, target, yaw_matrix(0.0), DEPTH_ICP)
    wide, wide_fitness = icp_relative_pose(query, target, yaw_matrix(0.0),
                                           dataclasses.replace(DEPTH_ICP, fine_correspondence_m=0.0))
    assert fitness == wide_fitness  # the plausibility check reads the wide pass's fitness
    np.testing.assert_allclose(rel[:2, 3], [dx, dy], atol=0.05)
    assert np.hypot(*(rel[:2, 3] - [dx, dy])) <= np.hypot(*(wide[:2, 3] - [dx, dy])) + 1e-9


def test_ring_key_is_the_mean_of_each_rings_bins():
    from streetloc.place.scancontext import ring_key

    desc = np.zeros((3, 4))
    desc[0] = [1.0, 0.0, 3.0, 0.0]  # two of four sectors occupied: mean 1.0, not 0.5
    desc[2] = [2.0, 2.0, 2.0, 6.0]
    np.testing.assert_array_equal(ring_key(desc), [1.0, 0.0, 3.0])


def test_a_column_empty_on_one_side_is_skipped_not_scored():
    query = np.array([[1.0, 0.0, 2.0], [1.0, 0.0, 0.0]])  # column 1 empty
    cand = np.array([[1.0, 5.0, 0.0], [1.0, 5.0, 0.0]])  # column 2 empty
    dist, shift = column_shift_distance(query, cand[None])
    # Shift 0: only column 0 is non-empty in both, cosine 1 → distance 0 (an empty column
    # scored as dissimilar would give 2/3, one counted as a match 1/3).
    assert shift[0] == 0 and dist[0] == pytest.approx(0.0, abs=1e-12)
    # Nothing in common at any shift: similarity 0, distance 1.
    lone = np.zeros((2, 3))
    lone[:, 1] = 1.0
    dist, _ = column_shift_distance(lone, np.zeros((1, 2, 3)))
    assert dist[0] == 1.0


@pytest.mark.parametrize("k", [0, 1, 7, 59])
def test_a_descriptor_rotated_by_k_sectors_matches_at_shift_k(k):
    rng = np.random.default_rng(k)
    desc = rng.uniform(0, 5, (20, 60)) * (rng.random((20, 60)) < 0.4)
    # Query column j + k holds database column j: the scan seen turned by k sectors.
    query = np.roll(desc, k, axis=1)
    dist, shift = column_shift_distance(query, np.stack([np.roll(desc, 13, axis=0), desc]))
    assert shift[1] == k and dist[1] == pytest.approx(0.0, abs=1e-12) and dist[0] > 0.05


def test_an_implausible_registration_is_rejected():
    import numpy as np

    from streetloc.icp.registration import IcpSpec, plausible_registration

    rel = np.eye(4)
    rel[:2, 3] = [1.2, 0.5]
    assert plausible_registration(rel, 0.8, IcpSpec())
    assert not plausible_registration(rel, 0.1, IcpSpec())  # too few correspondences
    rel[:2, 3] = [2.5, 0.0]  # slid along a facade, or converged elsewhere
    assert not plausible_registration(rel, 0.9, IcpSpec())


def test_icp_runs_on_one_open3d_thread():
    """Open3D's own thread pool reorders its sums (measured on the smoke config's depth clouds:
    8 different transforms from 12 identical calls); streetloc.icp.registration pins it to one thread
    before its first registration, and repeated registrations then give the same bits."""
    import hashlib

    import numpy as np
    import open3d as o3d

    from streetloc.icp.registration import icp_relative_pose, icp_target, yaw_matrix

    rng = np.random.default_rng(3)
    wall = np.column_stack([rng.uniform(0, 20, 400), np.full(400, 4.0), rng.uniform(0, 5, 400)])
    scene = np.concatenate([wall, rng.uniform([6, -2, 0], [8, 0, 2], (200, 3))])
    target = icp_target(scene)
    assert o3d.utility.get_max_threads() == 1
    runs = {hashlib.md5(icp_relative_pose(scene[::3] + [0.3, -0.2, 0.0], target, yaw_matrix(0.05))[0]
                        .tobytes()).hexdigest() for _ in range(10)}
    assert len(runs) == 1
