import numpy as np

from streetloc.config.conditions import CONDITIONS, drive_condition
from streetloc.sensor_models.camera_condition import (
    apply_camera_condition,
    camera_extinction,
    light_direction,
)
from streetloc.sensor_models.intensity import detection_threshold, received_power
from streetloc.sensor_models.lidar_condition import apply_lidar_condition


def _scene(h: int = 40, w: int = 50):
    rgb = np.full((h, w, 3), 0.4, np.float32)
    depth = np.tile(np.linspace(1.0, 30.0, w), (h, 1))
    hit = np.ones((h, w), bool)
    hit[:5] = False  # a strip of sky
    sin_el = np.full((h, w), 0.2, np.float32)
    return rgb, depth, hit, sin_el


def test_fog_follows_atmospheric_scattering():
    rgb, depth, hit, sin_el = _scene()
    fog = CONDITIONS["fog"]
    out, _ = apply_camera_condition(rgb, depth, hit, sin_el, fog, np.random.default_rng(0))
    t = np.exp(-camera_extinction(fog) * depth[10])
    a = np.asarray(fog.sky_horizon)[None, :]
    expected = (0.4 * t[:, None] + a * (1 - t[:, None])) * fog.exposure * 255
    # Mean over the rows removes most of the sensor noise.
    np.testing.assert_allclose(out[5:].mean(axis=0), np.clip(expected, 0, 255), atol=2.0)
    # Far pixels fade to the air-light: contrast with the near ones shrinks with depth.
    airlight = a.mean() * fog.exposure * 255
    assert abs(out[10, -1].mean() - airlight) < abs(out[10, 0].mean() - airlight)


def test_sky_is_painted_and_never_white():
    rgb, depth, hit, sin_el = _scene()
    for cond in CONDITIONS.values():
        out, d = apply_camera_condition(rgb, depth, hit, sin_el, cond, np.random.default_rng(1))
        assert out[:5].mean() < 250 and (d[:5] == 0).all()


def test_night_is_darker_and_noisier_than_clear():
    rgb, depth, hit, sin_el = _scene()

    def shot(name: str, scene: np.ndarray) -> np.ndarray:
        rng = np.random.default_rng(2)
        return apply_camera_condition(scene, depth, hit, sin_el, CONDITIONS[name], rng)[0]

    clear = shot("clear", rgb * 0.7)
    night = shot("night", rgb * CONDITIONS["night"].ambient)
    assert night.mean() < clear.mean()
    assert night[5:].astype(float).std() > clear[5:].astype(float).std()


def test_depth_noise_grows_with_range_and_fog_loses_far_readings():
    rgb, depth, hit, sin_el = _scene(200, 50)
    _, d = apply_camera_condition(rgb, depth, hit, sin_el, CONDITIONS["clear"], np.random.default_rng(3))
    err = (d - depth)[5:]
    assert err[:, -5:].std() > 5 * err[:, :5].std()
    _, dfog = apply_camera_condition(rgb, depth, hit, sin_el, CONDITIONS["fog"], np.random.default_rng(3))
    assert (dfog[5:, -5:] == 0).mean() > 0.9 and (dfog[5:, :5] > 0).mean() > 0.9


def _lidar(ranges, cond, rng, rho=0.35, min_reflectivity=0.05):
    hit = np.ones_like(ranges, bool)
    power = received_power(np.full_like(ranges, rho), np.ones_like(ranges), ranges)
    return apply_lidar_condition(ranges, hit, power, 0.1, 30.0, detection_threshold(min_reflectivity, 30.0),
                                 5.0, cond, rng)


def test_rain_adds_spurious_near_returns_and_fog_attenuates_far_ones():
    rng = np.random.default_rng(4)
    ranges = np.full((16, 360), 20.0)
    clear = _lidar(ranges, CONDITIONS["clear"], rng)
    rain = _lidar(ranges, drive_condition("rain", rain_mmh=50.0), rng)
    near_clear = (clear.valid & (clear.ranges < 5.0)).sum()
    near_rain = (rain.valid & (rain.ranges < 5.0)).sum()
    assert near_clear == 0 and near_rain > 20
    # a 35 % wall at 20 m: seen through 100 m of fog, lost at MOR 30 m (e^(−2·0.1·20) ≈ 2 %)
    assert _lidar(ranges, CONDITIONS["fog"], rng).valid.mean() > 0.95
    assert _lidar(ranges, drive_condition("fog", fog_mor_m=30.0), rng).valid.mean() < 0.05


def test_a_weaker_return_than_the_threshold_is_lost_and_intensity_falls_with_range():
    ranges = np.tile(np.linspace(1.0, 29.5, 360), (16, 1))
    dark = _lidar(ranges, CONDITIONS["clear"], np.random.default_rng(1), rho=0.03)
    # a 3 % target is seen out to sqrt(0.03 / 0.05) · 30 m ≈ 23 m
    assert dark.valid[ranges < 22.5].mean() > 0.99 and not dark.valid[ranges > 23.5].any()
    bright = _lidar(ranges, CONDITIONS["clear"], np.random.default_rng(1))
    seen = bright.valid[0] & (ranges[0] > 5.5)  # (the clear air's 0.2 % dropout aside)
    inten = bright.intensity[0].astype(float)
    assert inten[0] == 255 and (np.diff(inten[seen]) <= 0).all() and inten[seen][-1] < inten[100]


def test_every_condition_is_deterministic_for_a_seed():
    rgb, depth, hit, sin_el = _scene()
    for cond in CONDITIONS.values():
        a = apply_camera_condition(rgb, depth, hit, sin_el, cond, np.random.default_rng(5))
        b = apply_camera_condition(rgb, depth, hit, sin_el, cond, np.random.default_rng(5))
        assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_light_comes_from_above_the_horizon():
    for cond in CONDITIONS.values():
        d = np.array(light_direction(cond))
        assert d[2] > 0 and np.isclose(np.linalg.norm(d), 1.0)
