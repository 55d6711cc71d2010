import numpy as np
import pytest

from streetloc.conditions import CONDITIONS, apply_camera_condition, apply_lidar_condition, light_direction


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
    t = np.exp(-fog.fog_beta * depth[10])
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


def test_rain_adds_spurious_near_returns_and_fog_attenuates_far_ones():
    rng = np.random.default_rng(4)
    ranges = np.full((16, 360), 20.0)
    valid = np.ones_like(ranges, bool)
    r_clear, v_clear = apply_lidar_condition(ranges, valid, 0.1, CONDITIONS["clear"], rng)
    r_rain, v_rain = apply_lidar_condition(ranges, valid, 0.1, CONDITIONS["rain"], rng)
    near_clear = (v_clear & (r_clear < 3.0)).sum()
    near_rain = (v_rain & (r_rain < 3.0)).sum()
    assert near_clear == 0 and near_rain > 20
    _, v_fog = apply_lidar_condition(ranges, valid, 0.1, CONDITIONS["fog"], rng)
    assert v_fog.mean() < 0.5 * v_clear.mean()  # e^(-2·0.03·20) ≈ 0.30
    assert v_fog.mean() == pytest.approx(np.exp(-2 * CONDITIONS["fog"].lidar_beta * 20) * 0.99, abs=0.03)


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
