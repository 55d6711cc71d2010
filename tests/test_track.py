"""The drive filter (streetloc/tracking/bayes_filter.py) and the wheel odometry
(streetloc/sim/odometry.py)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from streetloc.sim.odometry import OdometryModel, WheelOdometry, odometry_increment
from streetloc.tracking.bayes_filter import (
    MapViews,
    TrackSpec,
    first_fix_m,
    motion_update,
    observation_likelihood,
    track_drive,
)

SPACING = 0.5


def corridor_map(streets: int = 2, frames_per_street: int = 120) -> MapViews:
    """Straight streets side by side, frames every SPACING m, driven in +x."""
    rows = []
    for street in range(1, streets + 1):
        for i in range(frames_per_street):
            rows.append({"frame": len(rows), "x": i * SPACING, "y": 50.0 * street, "yaw": 0.0,
                         "street": street, "s_m": i * SPACING})
    return MapViews.from_poses(pd.DataFrame(rows))


def synthetic_observations(views: MapViews, true_views: np.ndarray, rng: np.random.Generator, k: int = 20,
                           outliers: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, k views: the true one among distractors (with probability ``outliers`` the
    true view is ranked anywhere in the k, or missing), distances ascending."""
    q = len(true_views)
    out_v = np.zeros((q, k), np.int64)
    for t, v in enumerate(true_views):
        others = rng.choice(np.setdiff1d(np.arange(2 * views.n), [v]), size=k, replace=False)
        if rng.random() < outliers:
            out_v[t] = others
        else:
            out_v[t, 0], out_v[t, 1:] = v, others[:k - 1]
    dists = np.sort(rng.uniform(1.0, 2.0, (q, k)), axis=1).astype(np.float32)
    return out_v, dists


def test_filter_converges_on_a_corridor_with_noisy_matches():
    views = corridor_map()
    rng = np.random.default_rng(0)
    true = np.arange(10, 110)  # street 1, facing the map's way, one frame per step
    near = synthetic_observations(views, true, rng)
    res = track_drive(views, np.zeros(len(true), int), np.full(len(true), SPACING), *near, TrackSpec())
    # A single frame is right 70 % of the time; after 20 frames the filter always is.
    assert (res.view[20:] == true[20:]).mean() >= 0.95
    assert (views.view_street(res.view[20:]) == 1).all()
    assert np.allclose(res.street_mass.sum(axis=1), 1.0)


def test_filter_recovers_after_a_kidnap():
    views = corridor_map()
    rng = np.random.default_rng(1)
    # 60 frames on street 1, then carried (without a new segment) to street 2, driven turned round.
    true = np.concatenate([np.arange(10, 70), views.n + 120 + np.arange(100, 40, -1)])
    near = synthetic_observations(views, true, rng, outliers=0.2)
    res = track_drive(views, np.zeros(len(true), int), np.full(len(true), SPACING), *near, TrackSpec())
    after = res.view[60 + 30:]
    assert (after == true[60 + 30:]).mean() >= 0.9


def test_filter_is_causal():
    views = corridor_map()
    rng = np.random.default_rng(2)
    true = np.arange(5, 105)
    v, d = synthetic_observations(views, true, rng)
    forward = np.full(len(true), SPACING)
    segments = np.zeros(len(true), int)
    full = track_drive(views, segments, forward, v, d, TrackSpec())
    v2, d2 = v.copy(), d.copy()
    v2[50:] = rng.permutation(v2[50:].ravel()).reshape(v2[50:].shape)
    d2[50:] = d2[50:][::-1]
    forward2 = forward.copy()
    forward2[50:] = 3.0
    changed = track_drive(views, segments, forward2, v2, d2, TrackSpec())
    assert np.array_equal(full.view[:50], changed.view[:50])
    assert np.array_equal(full.street_mass[:50], changed.street_mass[:50])
    assert not np.array_equal(full.view[50:], changed.view[50:])


def test_a_new_segment_starts_from_no_prior():
    views = corridor_map()
    v = np.full((2, 1), -1)
    d = np.full((2, 1), np.inf, np.float32)
    v[0, 0], d[0, 0] = 7, 1.0
    res = track_drive(views, np.array([0, 1]), np.array([0.0, SPACING]), v, d, TrackSpec())
    assert np.allclose(res.street_mass[1], 0.5)  # nothing observed in the new segment: uniform


def test_motion_update_shifts_along_the_street_and_against_it_turned_round():
    views = corridor_map(streets=1, frames_per_street=50)
    spec = TrackSpec(motion_sigma_m=0.0, motion_sigma_per_m=0.0, kidnap_probability=0.0)
    belief = np.zeros(2 * views.n)
    belief[10] = belief[views.n + 30] = 0.5
    out = motion_update(belief, views, 1.0, spec)  # two frame spacings
    assert out[12] == pytest.approx(0.5) and out[views.n + 28] == pytest.approx(0.5)
    out = motion_update(belief, views, 0.25, spec)  # half a spacing: split between neighbours
    assert out[10] == pytest.approx(0.25) and out[11] == pytest.approx(0.25)
    blurred = motion_update(belief, views, 1.0, TrackSpec(motion_sigma_m=0.5, motion_sigma_per_m=0.0,
                                                          kidnap_probability=0.0))
    assert int(np.argmax(blurred[:views.n])) == 12 and blurred.sum() == pytest.approx(1.0)
    assert (blurred[:views.n] > 0).sum() > 3


def test_observation_likelihood_normalises_within_the_frame():
    lik = observation_likelihood(6, np.array([2, 4, -1]), np.array([1.0, 3.0, np.inf]), temperature=0.5)
    assert lik[2] == pytest.approx(1.0) and lik[4] == pytest.approx(math.exp(-2.0))
    assert lik[0] == pytest.approx(math.exp(-2.0))  # not among the neighbours: as far as the farthest


def test_a_neighbours_file_without_the_saved_neighbours_is_named(tmp_path):
    from streetloc.core.io import InputError
    from streetloc.tracking.drive_tracking import read_neighbours

    path = tmp_path / "drives_lidar.npz"
    np.savez(path, query_frames=np.arange(3))
    with pytest.raises(InputError, match=str(path)):
        read_neighbours(path, np.arange(3), np.arange(5))
    with pytest.raises(InputError, match="missing"):
        read_neighbours(tmp_path / "none.npz", np.arange(3), np.arange(5))
    np.savez(path, query_frames=np.arange(3), map_frames=np.arange(5), views=np.zeros((3, 2), int),
             distances=np.zeros((3, 2)))
    assert read_neighbours(path, np.arange(3), np.arange(5))[0].shape == (3, 2)
    with pytest.raises(InputError, match="do not match"):
        read_neighbours(path, np.arange(4), np.arange(5))


def test_first_fix_m():
    segments = np.array([0, 0, 0, 0, 1, 1])
    xy = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [0, 0], [2, 0]], float)
    err = np.array([9.0, 1.0, 9.0, 1.0, 9.0, 9.0])
    # Segment 0: fixed for good from the 4th frame (3 m); segment 1: never (its length, 2 m).
    assert first_fix_m(segments, xy, err) == pytest.approx((3.0 + 2.0) / 2)


def test_odometry_integrates_a_straight_line_and_a_turn():
    model = OdometryModel(wheel_radius_m=0.15, track_m=0.6, slip_factor=3.0)
    odo = WheelOdometry(model, np.random.default_rng(0))
    for _ in range(1000):  # 10 rad/s on both wheels for 1 s: 1.5 m straight ahead
        odo.step(10.0, 10.0, 0.001)
    assert odo.pose() == pytest.approx((1.5, 0.0, 0.0), abs=1e-9)
    odo = WheelOdometry(model, np.random.default_rng(0))
    w = math.pi / 2  # yaw rate of a quarter turn in 1 s on the spot: r (ω_r − ω_l) / (χ b)
    spin = w * 3.0 * 0.6 / 0.15 / 2
    for _ in range(1000):
        odo.step(-spin, spin, 0.001)
    assert odo.yaw == pytest.approx(math.pi / 2, abs=1e-9) and abs(odo.x) < 1e-9


def test_odometry_noise_is_seeded_and_the_increment_is_in_the_robot_frame():
    model = OdometryModel(0.15, 0.6, 3.0, wheel_noise_sigma=0.05, wheel_scale_sigma=0.02)
    runs = []
    for _ in range(2):
        odo = WheelOdometry(model, np.random.default_rng(5))
        for _ in range(500):
            odo.step(10.0, 10.0, 0.002)
        runs.append(odo.pose())
    assert runs[0] == runs[1] and runs[0] != pytest.approx((1.5, 0.0, 0.0), abs=1e-6)
    fwd, left, turn = odometry_increment(1.0, 1.0, math.pi / 2, 1.0, 3.0, math.pi / 2 + 0.1)
    assert (fwd, left, turn) == pytest.approx((2.0, 0.0, 0.1))


def test_neighbour_views_map_database_rows_to_views_once_each():
    from streetloc.place.localizer import neighbour_views

    n = 10  # map frames; blocks: views, turned views, thinned views, thinned turned views
    idx = np.array([[3, 23, 13, 33, 4], [17, 7, 27, 0, 1]])
    dist = np.array([[0.1, 0.2, 0.3, 0.4, 0.5], [0.1, 0.2, 0.3, 0.4, 0.5]], np.float32)
    views, d = neighbour_views(dist, idx, n, [False, True, False, True])
    # Row 23 is frame 3 thinned (the same view as row 3): kept once, with the smaller distance.
    assert views[0].tolist() == [3, 13, 4, -1, -1] and d[0, :3].tolist() == pytest.approx([0.1, 0.3, 0.5])
    assert views[1].tolist() == [17, 7, 0, 1, -1]
    assert np.isinf(d[0, 3:]).all()


def _hold_only(segments, odom, pose, kept, own, hold_m):
    """follow_drive with registration tracking off: the match's registration, else the hold."""
    from streetloc.tracking.icp_follow import HELD, FollowSpec, follow_drive

    def register_match(t):
        return (pose[t], 0.9 if kept[t] else 0.1, bool(kept[t]))

    def register_at(t, predicted):
        raise AssertionError("registration tracking is off")

    full_own = np.column_stack([own, np.zeros(len(own))])
    res = follow_drive(segments, odom, full_own, register_at, register_match,
                       FollowSpec(hold_m=hold_m, follow_step_m=0.0, max_correction_m=2.0))
    out = np.where(np.array(kept)[:, None], pose, res.pose)
    return out, res.source == HELD, res


def test_a_frame_without_a_kept_registration_is_held_on_the_last_one_by_odometry():
    # Odometry in the segment frame: straight ahead, 0.5 m a frame, then a 90° left turn.
    odom = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2],
                     [30.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    segments = np.array([0, 0, 0, 0, 0, 1])
    # Registered world pose at frame 0: (10, 5) facing +y; later frames not registered.
    pose = np.array([[10.0, 5.0, math.pi / 2]] + [[0.0, 0.0, 0.0]] * 5)
    kept = np.array([True, False, False, False, False, False])
    own = np.array([[10.0, 5.0], [10.0, 5.5], [11.0, 6.0], [11.9, 6.0], [10.0, 35.0], [10.0, 6.0]])
    out, held, res = _hold_only(segments, odom, pose, kept, own, hold_m=10.0)
    np.testing.assert_allclose(out[1], [10.0, 5.5, math.pi / 2], atol=1e-12)  # 0.5 m along +y
    assert held[1] and held[2] and held[3]
    np.testing.assert_allclose(out[3, 2], math.pi, atol=1e-12)  # turned on by the odometry's 90°
    assert not held[4]  # 30 m since the fix: beyond hold_m
    assert not held[5]  # another segment: nothing to hold
    np.testing.assert_allclose(res.pose[4, :2], own[4])  # neither: the filter's own estimate
    # A held pose must stay a plausible correction of the frame's own estimate.
    far = own.copy()
    far[2] = [20.0, 20.0]
    _, held_far, _ = _hold_only(segments, odom, pose, kept, far, hold_m=10.0)
    assert not held_far[2] and held_far[1]
    # Off at 0.
    _, held0, _ = _hold_only(segments, odom, pose, kept, own, hold_m=0.0)
    assert not held0.any()


def _corridor_drive(n=40, step=0.5):
    """A straight drive along +x at y = 0 from x = 0; odometry exact; world = odometry frame."""
    x = np.arange(n) * step
    truth = np.column_stack([x, np.zeros(n), np.zeros(n)])
    return np.zeros(n, int), truth.copy(), truth


def test_registration_tracking_rides_out_a_short_wrong_stretch_of_the_filter():
    from streetloc.tracking.icp_follow import FOLLOWED, MATCH, FollowSpec, follow_drive

    segments, odom, truth = _corridor_drive()
    own = truth.copy()
    wrong = slice(3, 9)  # the filter holds a look-alike place 60 m off for six frames (3 m)
    own[wrong, 1] = 60.0
    match_calls = []

    def register_match(t):  # ICP at the filter's match converges there, and looks fine
        match_calls.append(t)
        return own[t].copy(), 0.6, True

    def register_at(t, predicted):  # ICP from a good prediction finds the truth
        if np.hypot(*(predicted[:2] - truth[t, :2])) < 1.0:
            return truth[t] + [0.01, 0.0, 0.0], 0.8
        return predicted + [3.0, 0.0, 0.0], 0.8  # slid along a facade: a big jump

    res = follow_drive(segments, odom, own, register_at, register_match, FollowSpec())
    assert res.source[0] == MATCH and (res.source[1:] == FOLLOWED).all()
    assert np.abs(res.pose[:, :2] - truth[:, :2]).max() < 0.05
    assert match_calls == [0]  # the match is registered only where nothing is followed
    # Without registration tracking the wrong stretch comes through.
    off = follow_drive(segments, odom, own, register_at, register_match, FollowSpec(follow_step_m=0.0))
    assert np.allclose(off.pose[wrong, 1], 60.0)


def test_registration_tracking_relocalizes_when_the_filter_disagrees_long_enough():
    from streetloc.tracking.icp_follow import FOLLOWED, MATCH, FollowSpec, follow_drive

    segments, odom, truth = _corridor_drive()
    own = truth.copy()
    first = truth[0] + [0.0, 40.0, 0.0]  # a wrong first registration, 40 m off

    def register_match(t):
        return (first.copy() if t == 0 else own[t].copy()), 0.6, True

    def register_at(t, predicted):  # a wrong lock registers as well as the truth does
        return predicted.copy(), 0.6

    spec = FollowSpec(relocalize_m=5.0)
    res = follow_drive(segments, odom, own, register_at, register_match, spec)
    err = np.hypot(*(res.pose[:, :2] - truth[:, :2]).T)
    followed_wrong = np.flatnonzero((res.source == FOLLOWED) & (err > 1.0))
    # Followed while it has disagreed at most 5 m (10 frames of 0.5 m), then the filter's match.
    assert followed_wrong.tolist() == list(range(1, 11))
    assert res.source[11] == MATCH and err[11] < 1e-9
    assert (err[11:] < 1e-9).all()


def test_registration_tracking_keeps_its_track_unless_the_filters_match_registers_as_well():
    """Past ``relocalize_m`` of disagreement the filter's match replaces the followed pose only
    where the ICP check keeps it and it fits at least as well: an unsettled filter (a look-alike
    place 60 m off for the whole drive) cannot pull a registered track away."""
    from streetloc.tracking.icp_follow import FOLLOWED, MATCH, FollowSpec, follow_drive

    segments, odom, truth = _corridor_drive()
    own = truth.copy()
    own[1:, 1] = 60.0  # right at frame 0 only

    def run(match_fitness, kept):
        calls = []

        def register_match(t):
            calls.append(t)
            return (truth[0].copy(), 0.8, True) if t == 0 else (own[t].copy(), match_fitness, kept)

        def register_at(t, predicted):
            return truth[t].copy(), 0.8

        spec = FollowSpec(relocalize_m=5.0)
        return follow_drive(segments, odom, own, register_at, register_match, spec), calls

    # 0.5 m a frame: 5 m of disagreement is passed at frame 11, and from there the match is asked.
    for fitness, kept in ((0.9, False), (0.5, True)):
        res, calls = run(fitness, kept)
        assert res.source[0] == MATCH and (res.source[1:] == FOLLOWED).all(), (fitness, kept)
        assert np.abs(res.pose[:, :2] - truth[:, :2]).max() < 1e-9
        assert calls == [0, *range(11, 40)]
        np.testing.assert_allclose(res.fitness[1:], 0.8)  # the followed registration's
    res, calls = run(0.9, True)  # kept and fitting better: the filter's place takes over
    assert (res.source[1:11] == FOLLOWED).all() and res.source[11] == MATCH
    np.testing.assert_allclose(res.pose[11:, 1], 60.0)
    assert res.fitness[11] == 0.9


def test_registration_tracking_is_causal_and_rejects_big_jumps():
    from streetloc.tracking.icp_follow import FOLLOWED, FollowSpec, follow_drive

    segments, odom, truth = _corridor_drive()
    own = truth.copy()

    def make(jump_after):
        def register_at(t, predicted):
            return predicted + [(1.0 if t >= jump_after else 0.02), 0.0, 0.0], 0.8

        def register_match(t):
            return own[t].copy(), 0.6, True
        return register_at, register_match

    a = follow_drive(segments, odom, own, *make(20), FollowSpec())
    b = follow_drive(segments, odom, own, *make(30), FollowSpec())
    assert np.array_equal(a.pose[:20], b.pose[:20]) and np.array_equal(a.source[:20], b.source[:20])
    assert (a.source[20:] != FOLLOWED).all()  # a 1 m jump from the prediction is not followed
    assert (b.source[1:30] == FOLLOWED).all()


def test_the_fixed_order_convolution_is_numpys_to_rounding():
    from streetloc.tracking.bayes_filter import full_convolution

    rng = np.random.default_rng(3)
    for n, m in ((1, 1), (7, 3), (200, 9), (5, 12)):
        seg, w = rng.random(n), rng.random(m)
        np.testing.assert_allclose(full_convolution(seg, w), np.convolve(seg, w), rtol=1e-13, atol=1e-300)
