import numpy as np
import pytest

from streetloc.imaging.ihs import fuse_rgbd, ihs_to_rgb, rgb_to_ihs


def test_round_trip_of_random_colours():
    rgb = np.random.default_rng(0).random((100_000, 3))
    back = ihs_to_rgb(*rgb_to_ihs(rgb))
    assert np.abs(back - rgb).max() < 1e-6


@pytest.mark.parametrize("rgb,hue", [((1, 0, 0), 0.0), ((0, 1, 0), 120.0), ((0, 0, 1), 240.0),
                                     ((1, 1, 0), 60.0), ((0, 1, 1), 180.0), ((1, 0, 1), 300.0)])
def test_hue_of_primaries_and_secondaries(rgb, hue):
    i, h, s = rgb_to_ihs(np.array(rgb, float))
    assert h == pytest.approx(hue, abs=1e-9)
    assert s == pytest.approx(1.0)
    assert i == pytest.approx(sum(rgb) / 3)


def test_greys_and_black_give_no_nan():
    greys = np.array([[0, 0, 0], [0.5, 0.5, 0.5], [1, 1, 1], [1e-9, 1e-9, 1e-9]], float)
    i, h, s = rgb_to_ihs(greys)
    assert np.isfinite(i).all() and np.isfinite(h).all() and np.isfinite(s).all()
    np.testing.assert_array_equal(h, 0.0)
    np.testing.assert_array_equal(s, 0.0)
    assert i[0] == 0.0
    np.testing.assert_allclose(ihs_to_rgb(i, h, s), greys, atol=1e-12)


def test_fusion_puts_depth_into_intensity_and_keeps_hue():
    rgb = np.zeros((224, 224, 3), np.uint8)
    rgb[..., 0] = 200
    rgb[..., 1] = 60
    depth = np.tile(np.linspace(1.0, 39.0, 224), (224, 1))
    depth[:10] = 0.0  # no reading: keeps its own intensity
    out = fuse_rgbd(rgb, depth, depth_min_m=0.4, depth_max_m=40.0)
    assert out.shape == (224, 224, 3) and out.dtype == np.uint8
    i, h, _ = rgb_to_ihs(out / 255.0)
    i0, h0, _ = rgb_to_ihs(rgb / 255.0)
    assert np.allclose(i[:10], i0[:10], atol=2 / 255)
    assert (np.diff(i[50, 60:]) <= 1e-9).all() and i[50, 60] > i[50, 200]  # near is bright
    # Hue is kept where the new intensity needs no clipping (far, darker pixels).
    assert np.abs(h[50:, 150:] - h0[50:, 150:]).max() < 3.0


def test_blend_weight_zero_is_the_input():
    rgb = np.random.default_rng(1).integers(0, 256, (224, 224, 3), dtype=np.uint8)
    depth = np.full((224, 224), 5.0)
    out = fuse_rgbd(rgb, depth, mode="blend", weight=0.0)
    assert np.abs(out.astype(int) - rgb).max() <= 1


def test_closed_form_intensity_swap_equals_the_ihs_round_trip():
    from streetloc.imaging.ihs import ihs_with_intensity

    rng = np.random.default_rng(3)
    rgb = rng.random((50_000, 3))  # float64: the round trip's own rounding stays far below the tolerance
    rgb[:100] = rgb[:100, :1]  # greys
    rgb[100:110] = 0.0  # black
    intensity, hue, sat = rgb_to_ihs(rgb)
    new_i = rng.random(len(rgb))
    np.testing.assert_allclose(ihs_with_intensity(rgb, intensity, new_i), ihs_to_rgb(new_i, hue, sat),
                               atol=1e-9)


def _plain_fusion(rgb_uint8: np.ndarray, depth_m: np.ndarray, depth_min_m: float, depth_max_m: float,
                  weight: float) -> np.ndarray:
    """The fusion written as plain expressions (a channel-axis sum, a generic blend), as the
    pipeline computed it before its in-place form."""
    rgb = rgb_uint8.astype(np.float32) / np.float32(255)
    intensity = rgb.sum(axis=-1) / np.float32(3)
    near = 1 - np.clip((depth_m.astype(np.float32) - depth_min_m) / (depth_max_m - depth_min_m), 0, 1)
    fused = np.where(depth_m > 0, (1 - weight) * intensity + weight * near, intensity).astype(np.float32)
    scale = fused / np.where(intensity > 0, intensity, 1)
    out = np.where((intensity > 0)[..., None], rgb * scale[..., None], fused[..., None])
    return np.rint(np.clip(out, 0, 1) * 255).astype(np.uint8)


@pytest.mark.parametrize("mode, weight", [("replace", 1.0), ("blend", 0.3), ("blend", 1.0)])
def test_in_place_fusion_gives_the_plain_expressions_bits(mode, weight):
    rng = np.random.default_rng(7)
    for _ in range(5):
        rgb = rng.integers(0, 256, (224, 224, 3), dtype=np.uint8)
        rgb[:20] = 0  # black
        rgb[20:40] = rgb[20:40, :, :1]  # greys
        depth = np.where(rng.random((224, 224)) < 0.2, 0.0, rng.random((224, 224)) * 50.0)
        np.testing.assert_array_equal(
            fuse_rgbd(rgb, depth, depth_min_m=0.4, depth_max_m=40.0, mode=mode, weight=weight),
            _plain_fusion(rgb, depth, 0.4, 40.0, 1.0 if mode == "replace" else weight))
