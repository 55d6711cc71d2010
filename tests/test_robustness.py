import numpy as np
import pytest
import yaml

from streetloc.config.conditions import CONDITIONS, drive_condition
from streetloc.config.params import DriveParams, ParamsError, params_from_dict
from streetloc.config.variants import variant_overrides
from streetloc.sensor_models.faults import fault_camera, fault_lidar, faulted_sensors
from streetloc.sensor_models.intensity import detection_threshold, received_power
from streetloc.sensor_models.lidar_condition import apply_lidar_condition
from tests.conftest import ROOT


@pytest.mark.parametrize("name,expected", [
    ("fog", {"condition": "fog"}), ("dropout_25", {"lidar_dropout": 0.25}),
    ("noise_5cm", {"lidar_range_sigma_m": 0.05}), ("exposure_x0.25", {"camera_exposure": 0.25}),
    ("blackout", {"camera_blackout": True}), ("fog_mor30", {"condition": "fog", "fog_mor_m": 30.0}),
    ("rain_50mmh", {"condition": "rain", "rain_mmh": 50.0}),
])
def test_variant_names(name, expected):
    assert variant_overrides(name) == expected


def test_unknown_variant_is_a_params_error():
    data = yaml.safe_load((ROOT / "params.yaml").read_text())
    data["robustness"]["variants"] = ["fog", "hail"]
    with pytest.raises(ParamsError, match=r"robustness.variants\[1\]: got 'hail', unknown variant 'hail'"):
        params_from_dict(data)


def _frame():
    rng = np.random.default_rng(0)
    dirs = rng.normal(size=(20000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    ranges = rng.uniform(1.0, 29.0, len(dirs))
    rgb = rng.integers(20, 200, (64, 64, 3), dtype=np.uint8)
    depth = rng.uniform(1.0, 20.0, (64, 64))
    return dirs * ranges[:, None], ranges, rgb, depth


@pytest.mark.parametrize("dropout", [0.1, 0.25, 0.5])
def test_dropout_removes_the_stated_fraction(dropout):
    points, _, _, _ = _frame()
    intensity = np.arange(len(points), dtype=np.float32)
    kept, kept_intensity = fault_lidar(points, intensity, DriveParams(lidar_dropout=dropout), 0.1,
                                       np.random.default_rng(1))
    assert 1 - len(kept) / len(points) == pytest.approx(dropout, abs=0.02)
    assert np.isin(kept[:, 0], points[:, 0]).all()  # returns are lost, not moved
    # each kept return keeps its own intensity
    np.testing.assert_array_equal(points[kept_intensity.astype(int)], kept)


@pytest.mark.parametrize("sigma", [0.02, 0.05, 0.10])
def test_range_noise_has_the_stated_sigma_along_each_ray(sigma):
    points, ranges, _, _ = _frame()
    noisy, _ = fault_lidar(points, None, DriveParams(lidar_range_sigma_m=sigma), 0.1,
                           np.random.default_rng(2))
    r = np.linalg.norm(noisy, axis=1)
    assert (r - ranges).std() == pytest.approx(sigma, rel=0.05)
    np.testing.assert_allclose(noisy / r[:, None], points / ranges[:, None], atol=1e-12)


def test_exposure_scales_and_blackout_blanks_the_camera():
    _, _, rgb, depth = _frame()
    dark, d = fault_camera(rgb, depth, DriveParams(camera_exposure=0.25))
    assert dark.mean() == pytest.approx(rgb.mean() * 0.25, rel=0.02) and np.array_equal(d, depth)
    bright, _ = fault_camera(rgb, depth, DriveParams(camera_exposure=2.0))
    assert bright.mean() > 1.5 * rgb.mean() and bright.max() == 255
    black, d = fault_camera(rgb, depth, DriveParams(camera_blackout=True))
    assert not black.any() and not d.any()


def test_no_fault_draws_nothing_and_changes_nothing():
    points, _, rgb, depth = _frame()
    rng = np.random.default_rng(4)
    assert np.array_equal(fault_lidar(points, None, DriveParams(), 0.1, rng)[0], points)
    assert all(np.array_equal(a, b) for a, b in zip(fault_camera(rgb, depth, DriveParams()), (rgb, depth)))
    assert rng.random() == np.random.default_rng(4).random()
    assert faulted_sensors(DriveParams()) == ()
    assert faulted_sensors(DriveParams(lidar_dropout=0.1, camera_blackout=True)) == ("lidar", "camera")


def test_fog_shortens_the_lidar_maximum_return():
    far = np.tile(np.linspace(1, 29, 360), (16, 1))
    hit = np.ones_like(far, bool)
    power = received_power(np.full_like(far, 0.35), np.ones_like(far), far)

    def seen(cond):
        out = apply_lidar_condition(far, hit, power, 0.1, 30.0, detection_threshold(0.05, 30.0), 5.0, cond,
                                    np.random.default_rng(5))
        return far[out.valid & (np.abs(out.ranges - far) < 0.5)]  # the wall's own returns

    clear, fog = seen(CONDITIONS["clear"]), seen(drive_condition("fog", fog_mor_m=30.0))
    assert len(clear) > 0.99 * far.size
    assert np.percentile(fog, 95) < np.percentile(clear, 95) - 2.0
    assert fog.mean() < clear.mean() - 3.0  # e^(-2αr): far returns are lost first
