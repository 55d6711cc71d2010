"""Fog (Hahner et al., ICCV 2021) and rain (Goodin et al. 2019, Marshall-Palmer drops) on a scan.

The expected outcomes are computed here from the models' equations by other means (adaptive
quadrature instead of the module's grid sums) and compared ray by ray."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, optimize

from streetloc.sensor_models import weather
from streetloc.sensor_models.intensity import received_power

THRESHOLD = 3.0e-5  # a 10 % Lambertian wall at 30 m, normal incidence, gives 3.5e-5
MAX_RANGE_M = 30.0
PULSE_M = weather.SPEED_OF_LIGHT_M_S * weather.HALF_POWER_PULSE_WIDTH_S
R1, R2 = weather.CROSSOVER_START_M, weather.CROSSOVER_END_M


def scene(rows_sky: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A (16, 360) scan: 12 rows hit a wall at ranges 2–30 m (along azimuth) with reflectivities
    0.05–0.9 (by row); the top rows see the sky."""
    ranges = np.tile(np.linspace(2.0, MAX_RANGE_M, 360), (16, 1))
    reflectivity = np.repeat(np.linspace(0.05, 0.9, 16)[:, None], 360, axis=1)
    valid = np.ones((16, 360), dtype=bool)
    valid[16 - rows_sky:] = False
    ranges[~valid] = MAX_RANGE_M
    power = np.where(valid, received_power(reflectivity, 1.0, ranges), 0.0)
    return ranges, valid, power, reflectivity


def xi(x: float) -> float:
    return min(max((x - R1) / (R2 - R1), 0.0), 1.0)


def soft_power(time_range: float, target_range: float, mor: float) -> float:
    """Hahner eq. 9 in range form, by adaptive quadrature: β ∫ sin²(π(R−x)/(cτ_H)) e^{−2αx} ξ(x)/x² dx
    over the pulse, scatterers in front of the target only."""
    alpha, beta = math.log(20.0) / mor, 0.046 / mor
    low, high = max(time_range - PULSE_M, R1), min(time_range, target_range)
    if high <= low:
        return 0.0

    def integrand(x: float) -> float:
        return math.sin(math.pi * (time_range - x) / PULSE_M) ** 2 * math.exp(-2 * alpha * x) * xi(x) / x**2

    breaks = [b for b in (R2,) if low < b < high]
    value, _ = integrate.quad(integrand, low, high, points=breaks or None, limit=200,
                              epsabs=1e-15, epsrel=1e-9)
    return beta * value


def soft_maximum(target_range: float, mor: float) -> tuple[float, float]:
    """Maximum over the received waveform of the truncated fog response, and its apparent range."""
    coarse = np.arange(R1, min(target_range, 2 * MAX_RANGE_M) + PULSE_M, 0.1)
    values = [soft_power(r, target_range, mor) for r in coarse]
    best = int(np.argmax(values))
    bounds = (coarse[max(best - 1, 0)], coarse[min(best + 1, len(coarse) - 1)])
    found = optimize.minimize_scalar(lambda r: -soft_power(r, target_range, mor), method="bounded",
                                     bounds=bounds, options={"xatol": 1e-4})
    return -found.fun, found.x - PULSE_M / 2


def test_constants():
    assert weather.extinction_from_mor(30.0) == pytest.approx(math.log(20) / 30)
    assert weather.backscatter_from_mor(30.0) == pytest.approx(0.046 / 30)
    for rate in (5.0, 50.0):  # 2 ∫ π D²/4 N(D) dD over the Marshall-Palmer drops, by quadrature
        slope = 4.1 * rate**-0.21
        area, _ = integrate.quad(lambda d, s=slope: math.pi / 4 * (d * 1e-3) ** 2 * 8000.0 * math.exp(-s * d),
                                 0, 6)
        assert weather.rain_extinction(rate) == pytest.approx(2 * area, rel=1e-9)
    assert weather.rain_extinction(0.0) == 0.0
    assert received_power(0.1, 1.0, 30.0) == pytest.approx(0.1 / math.pi / 900)
    assert received_power(0.1, 1.0, 30.0) >= THRESHOLD
    # Koschmieder: at the MOR the camera's transmission is 5 %
    transmission = np.exp(-weather.extinction_from_mor(30.0) * np.array([0.0, 30.0]))
    np.testing.assert_allclose(transmission, [1.0, 0.05])


def test_profile_matches_adaptive_quadrature():
    mor = 30.0
    profile = weather.fog_profile(mor, MAX_RANGE_M)
    ranges, power = weather.fog_backscatter_profile(mor, MAX_RANGE_M)
    np.testing.assert_array_equal(power, profile.power)
    for apparent in (-1.0, 0.5, 1.6, 3.0, 8.0, 20.0):
        j = int(np.argmin(np.abs(ranges - apparent)))
        expected = soft_power(ranges[j] + PULSE_M / 2, np.inf, mor)
        assert power[j] == pytest.approx(expected, rel=5e-3, abs=1e-9)
    for target in (2.0, 3.0, 4.5, 12.0):
        i = int(round(target / profile.step_m))
        expected, where = soft_maximum(profile.target_ranges_m[i], mor)
        assert profile.max_power_before[i] == pytest.approx(expected, rel=2e-3)
        assert profile.max_power_range_m[i] == pytest.approx(where, abs=2 * profile.step_m)


@pytest.mark.parametrize("mor", [50.0, 30.0, 20.0])
def test_fog_outcome_per_ray_follows_the_equations(mor):
    ranges, valid, power, _ = scene()
    result = weather.apply_lidar_fog(ranges, valid, power, mor, THRESHOLD, np.random.default_rng(0),
                                     calibration="physical")
    alpha = math.log(20.0) / mor
    # Beyond ~6 m the truncation no longer cuts the fog in front of the peak: one value serves.
    saturated, saturated_range = soft_maximum(1e6, mor)
    soft = np.full(ranges.shape, saturated)
    soft_range = np.full(ranges.shape, saturated_range)
    for target in np.unique(ranges[valid & (ranges < 6.0)]):
        soft[valid & (ranges == target)], soft_range[valid & (ranges == target)] = soft_maximum(target, mor)
    hard = np.where(valid, power * np.exp(-2 * alpha * ranges), 0.0)
    fog_wins = soft > hard
    best = np.maximum(soft, hard)
    detected = best >= THRESHOLD
    # Rays within 1 % of a decision boundary may go either way (grid lookup of R_0, quadrature).
    clear_cut = (np.abs(soft - hard) > 1e-2 * best) & (np.abs(best - THRESHOLD) > 1e-2 * THRESHOLD)
    assert clear_cut.mean() > 0.97
    np.testing.assert_array_equal(result.valid[clear_cut], detected[clear_cut])
    np.testing.assert_array_equal(result.replaced[clear_cut], (detected & fog_wins)[clear_cut])
    np.testing.assert_array_equal(result.lost[clear_cut], (valid & ~detected)[clear_cut])
    slack = (~clear_cut).mean()
    assert abs(result.replaced.mean() - (detected & fog_wins).mean()) <= slack
    assert abs(result.lost.sum() / valid.sum() - (valid & ~detected).sum() / valid.sum()) <= slack * 1.4
    fog = result.replaced & clear_cut
    np.testing.assert_allclose(result.ranges[fog], soft_range[fog], atol=0.1)
    np.testing.assert_allclose(result.power[fog], soft[fog], rtol=1e-2)
    kept = result.valid & ~result.replaced
    np.testing.assert_array_equal(result.ranges[kept], ranges[kept])
    np.testing.assert_allclose(result.power[kept], hard[kept], rtol=1e-12)
    # Every sky ray sees the fog itself: its peak is far above the threshold at these MORs.
    assert result.replaced[~valid].all()


@pytest.mark.parametrize("mor", [50.0, 30.0, 20.0])
def test_fog_as_calibrated_in_hahners_release(mor):
    """The default calibration: the fog's response over time times the target's own clear return
    ``P·R_0²·π/Γ`` (Γ = 1e-6) against the attenuated return; no fog where there is no target."""
    ranges, valid, power, _ = scene()
    result = weather.apply_lidar_fog(ranges, valid, power, mor, THRESHOLD, np.random.default_rng(0))
    alpha = math.log(20.0) / mor
    spatial = np.full(ranges.shape, soft_maximum(1e6, mor)[0])
    for target in np.unique(ranges[valid & (ranges < 6.0)]):
        spatial[valid & (ranges == target)] = soft_maximum(target, mor)[0]
    soft = np.where(valid, spatial * 2 / weather.SPEED_OF_LIGHT_M_S * power * ranges**2 * math.pi / 1e-6, 0.0)
    hard = np.where(valid, power * np.exp(-2 * alpha * ranges), 0.0)
    best = np.maximum(soft, hard)
    clear_cut = (np.abs(soft - hard) > 1e-2 * best) & (np.abs(best - THRESHOLD) > 1e-2 * THRESHOLD)
    assert clear_cut[valid].mean() > 0.97
    replaced = (soft > hard) & (best >= THRESHOLD)
    np.testing.assert_array_equal(result.replaced[clear_cut], replaced[clear_cut])
    np.testing.assert_array_equal(result.lost[clear_cut], (valid & (best < THRESHOLD))[clear_cut])
    assert not result.valid[~valid].any()  # the sky stays empty
    # the fog takes the far returns: lost (or replaced) beyond some range, kept before it
    taken = (result.lost | result.replaced)[valid & (power > 10 * THRESHOLD)]
    assert taken.any() and not taken.all()


def test_denser_fog_takes_more_returns():
    ranges, valid, power, _ = scene()
    taken, lost = [], []
    # A threshold above the fog's own peak isolates the attenuation: returns can only be lost.
    above_fog = 1.5 * weather.fog_profile(20.0, MAX_RANGE_M).max_power_before.max()
    for mor in (50.0, 30.0, 20.0):
        result = weather.apply_lidar_fog(ranges, valid, power, mor, THRESHOLD, np.random.default_rng(0),
                                         calibration="physical")
        taken.append((result.replaced | result.lost)[valid].mean())
        strict = weather.apply_lidar_fog(ranges, valid, power, mor, above_fog, np.random.default_rng(0),
                                         calibration="physical")
        assert not strict.replaced.any()
        lost.append(strict.lost[valid].mean())
    assert taken[0] < taken[1] < taken[2]
    assert lost[0] < lost[1] < lost[2]


def test_dark_targets_go_before_bright_ones():
    ranges, valid, power, reflectivity = scene(rows_sky=0)
    result = weather.apply_lidar_fog(ranges, valid, power, 50.0, THRESHOLD, np.random.default_rng(0))
    survives = result.valid & ~result.replaced
    # Same ranges, brighter rows: a survivor in a darker row survives in every brighter one.
    for dark, bright in zip(range(15), range(1, 16)):
        assert (survives[bright] >= survives[dark]).all()
    assert survives[0].mean() < survives[15].mean()
    assert reflectivity[0, 0] < reflectivity[15, 0]


def test_clear_air_changes_nothing():
    ranges, valid, power, _ = scene()
    result = weather.apply_lidar_fog(ranges, valid, power, 1e9, THRESHOLD, np.random.default_rng(0))
    # The darkest rows are too faint beyond ~23 m even in clear air; everything else is untouched.
    detectable = valid & (power >= THRESHOLD)
    assert detectable[valid].mean() > 0.97
    np.testing.assert_array_equal(result.valid, detectable)
    np.testing.assert_array_equal(result.lost, valid & ~detectable)
    np.testing.assert_array_equal(result.ranges, ranges)
    np.testing.assert_allclose(result.power[detectable], power[detectable], rtol=1e-6)
    assert not result.replaced.any()


def test_fog_is_deterministic_and_uses_the_generator():
    ranges, valid, power, _ = scene()
    runs = [weather.apply_lidar_fog(ranges, valid, power, 30.0, THRESHOLD, np.random.default_rng(seed),
                                    range_jitter_m=0.5, calibration="physical") for seed in (7, 7, 8)]
    for field in ("ranges", "valid", "power", "replaced", "lost"):
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field))
    assert not np.array_equal(runs[0].ranges, runs[2].ranges)


def rain_scene(repeats: int = 1):
    ranges, valid, power, reflectivity = scene()
    return tuple(np.tile(a, (repeats, 1)) for a in (ranges, valid, power, reflectivity))


def test_heavier_rain_loses_more_and_adds_more_drops():
    ranges, valid, power, _ = rain_scene()
    light = weather.apply_lidar_rain(ranges, valid, power, 5.0, THRESHOLD, np.random.default_rng(1), 0.1)
    heavy = weather.apply_lidar_rain(ranges, valid, power, 50.0, THRESHOLD, np.random.default_rng(1), 0.1)
    # the target's return is missing (lost, or a drop's instead) more often in heavy rain
    assert (light.lost | light.replaced)[valid].mean() < (heavy.lost | heavy.replaced)[valid].mean()
    both = light.valid & heavy.valid & ~light.replaced & ~heavy.replaced
    assert (heavy.power[both] < light.power[both]).all()  # the denser rain extinguishes more
    assert light.replaced.mean() < heavy.replaced.mean()
    assert heavy.replaced.any()


@pytest.mark.parametrize("rate", [5.0, 50.0])
def test_drop_returns_lie_where_a_drop_can_beat_the_threshold(rate):
    ranges, valid, power, _ = rain_scene()
    result = weather.apply_lidar_rain(ranges, valid, power, rate, THRESHOLD, np.random.default_rng(2), 0.1)
    alpha = weather.rain_extinction(rate)

    def best_drop_echo(r: float) -> float:  # the largest (6 mm) drop fully in the receiver's view
        beam = weather.BEAM_EXIT_DIAMETER_MM + weather.BEAM_DIVERGENCE_RAD * 1000 * r
        kappa = 0.046 / math.log(20.0)
        return 2 * kappa * xi(r) * (6.0 / beam) ** 2 * math.exp(-2 * alpha * r) / r**2

    farthest = optimize.brentq(lambda r: best_drop_echo(r) - THRESHOLD, 1.5, 30.0)
    drops = result.ranges[result.replaced]
    assert drops.size > 0
    assert drops.min() >= max(0.1, R1) and drops.max() <= farthest
    assert (drops < np.where(valid, ranges, np.inf)[result.replaced]).all()
    hard = np.where(valid, power * np.exp(-2 * alpha * ranges), 0.0)
    assert (result.power[result.replaced] >= np.maximum(hard, THRESHOLD)[result.replaced] * (1 - 1e-9)).all()


def test_drop_rate_on_sky_rays_matches_marshall_palmer():
    """P(drop return) = 1 − exp(−∫ λ dr), λ(r) = π d(r)²/4 · ∫_{D_min(r)}^{6 mm} N(D) dD."""
    rate = 25.0
    n = 40_000
    ranges, valid = np.full(n, MAX_RANGE_M), np.zeros(n, dtype=bool)
    result = weather.apply_lidar_rain(ranges, valid, np.zeros(n), rate, THRESHOLD,
                                      np.random.default_rng(4), 0.1)
    alpha, slope = weather.rain_extinction(rate), 4.1 * rate**-0.21
    kappa = 0.046 / math.log(20.0)

    def drops_per_metre(r: float) -> float:
        if xi(r) == 0.0:
            return 0.0
        beam = weather.BEAM_EXIT_DIAMETER_MM + weather.BEAM_DIVERGENCE_RAD * 1000 * r
        d_min = beam * r * math.sqrt(THRESHOLD * math.exp(2 * alpha * r) / (2 * kappa * xi(r)))
        if d_min >= 6.0:
            return 0.0
        in_size_range = math.exp(-slope * d_min) - math.exp(-slope * 6.0)
        return math.pi * (beam * 1e-3) ** 2 / 4 * 8000 / slope * in_size_range

    expected_count, _ = integrate.quad(drops_per_metre, R1, 10.0, points=[R2], limit=200)
    expected = 1 - math.exp(-expected_count)
    observed = result.replaced.mean()
    assert 0.01 < expected < 0.99
    assert abs(observed - expected) < 4 * math.sqrt(expected * (1 - expected) / n) + 0.02 * expected


def test_goodin_range_noise_and_no_rain():
    n = 20_000
    ranges, valid = np.full(n, 10.0), np.ones(n, dtype=bool)
    power = received_power(0.9, 1.0, ranges)
    result = weather.apply_lidar_rain(ranges, valid, power, 50.0, THRESHOLD, np.random.default_rng(6), 0.1)
    target = result.valid & ~result.replaced
    errors = result.ranges[target] - 10.0
    sigma = 0.02 * 10.0 * (1 - math.exp(-50.0)) ** 2
    assert abs(errors.std() - sigma) < 0.05 * sigma and abs(errors.mean()) < 0.05 * sigma
    dry = weather.apply_lidar_rain(ranges, valid, power, 0.0, THRESHOLD, np.random.default_rng(6), 0.1)
    np.testing.assert_array_equal(dry.ranges, ranges)
    np.testing.assert_array_equal(dry.power, power)
    assert dry.valid.all() and not dry.replaced.any() and not dry.lost.any()


def test_rain_is_deterministic():
    ranges, valid, power, _ = rain_scene()
    runs = [weather.apply_lidar_rain(ranges, valid, power, 25.0, THRESHOLD, np.random.default_rng(seed), 0.1)
            for seed in (9, 9, 10)]
    for field in ("ranges", "valid", "power", "replaced", "lost"):
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field))
    assert not np.array_equal(runs[0].ranges, runs[2].ranges)
