"""IHS colour transform and RGB-D fusion (paper II-B, eq. 4–7).

Fusion rule (:func:`fuse_rgbd`): the depth image, normalised over
[``depth_min_m``, ``depth_max_m``] and inverted so that near surfaces are bright,
is injected into the intensity channel: ``I' = (1 − w)·I + w·D`` (``w = 1``
replaces I, the default; ``0 < w < 1`` blends). Hue and saturation are kept,
and the inverse transform gives the fused RGB image. Pixels without a depth
reading (0) keep their own intensity. An intensity raised at fixed hue and
saturation can push a channel above 1; channels are clipped to [0, 1].
"""

from __future__ import annotations

import cv2
import numpy as np

from streetloc.exact import exactmath

FUSION_MODES = ("replace", "blend")


def rgb_to_ihs(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RGB floats in [0, 1], shape (…, 3) → (I, H in degrees, S), each (…).

    Eq. 5: θ = arccos(½[(R−G)+(R−B)] / √((R−G)² + (R−B)(G−B))); eq. 4: H = θ
    if B ≤ G else 360° − θ; eq. 6: S = 1 − 3·min(R,G,B)/(R+G+B); eq. 7:
    I = (R+G+B)/3. Greys (θ undefined) get H = 0, S = 0; black I = S = 0.
    Computes in float32 for float32 input, float64 otherwise.
    """
    rgb = np.asarray(rgb)
    if rgb.dtype != np.float32:
        rgb = rgb.astype(np.float64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    total = r + g + b
    intensity = total / 3
    num = 0.5 * ((r - g) + (r - b))
    den = np.sqrt((r - g) ** 2 + (r - b) * (g - b))
    grey = den <= (1e-6 if rgb.dtype == np.float32 else 1e-12)
    theta = np.degrees(exactmath.arccos(np.clip(num / np.where(grey, 1, den), -1, 1)))
    hue = np.where(b <= g, theta, 360 - theta)
    hue = np.where(grey | (hue >= 360), 0, hue).astype(rgb.dtype)  # 360° is 0°
    darkest = np.minimum(np.minimum(r, g), b)
    sat = 1 - 3 * darkest / np.where(total > 0, total, 1)
    sat = np.where(grey | (total <= 0), 0, sat).astype(rgb.dtype)
    return intensity, hue, sat


def ihs_to_rgb(intensity: np.ndarray, hue_deg: np.ndarray, sat: np.ndarray) -> np.ndarray:
    """The inverse transform (the sector formulas), (…) ×3 → (…, 3).

    In the sector containing H (RG: 0–120°, GB: 120–240°, BR: 240–360°), with
    h = H minus the sector start: the channel after the sector's pair is
    I(1 − S), its first channel I(1 + S·cos h / cos(60° − h)), and the second
    3I minus the other two.
    """
    i = np.asarray(intensity)
    dtype = np.float32 if i.dtype == np.float32 else np.float64
    i = i.astype(dtype, copy=False)
    h = np.asarray(hue_deg, dtype=dtype)
    h = h - 360 * np.floor(h / 360)
    s = np.asarray(sat, dtype=dtype)
    gb = ((h >= 120) & (h < 240)).astype(dtype)
    br = (h >= 240).astype(dtype)
    rg = 1 - gb - br
    hr = np.radians(h - dtype(120) * gb - dtype(240) * br)
    low = i * (1 - s)
    high = i * (1 + s * exactmath.cos(hr) / exactmath.cos(dtype(np.pi / 3) - hr))
    mid = 3 * i - (low + high)
    # Sector RG → (R, G, B) = (high, mid, low); GB → (low, high, mid); BR → (mid, low, high).
    return np.stack([high * rg + low * gb + mid * br, mid * rg + high * gb + low * br,
                     low * rg + mid * gb + high * br], axis=-1)


def ihs_with_intensity(rgb: np.ndarray, intensity: np.ndarray, new_intensity: np.ndarray,
                       out: np.ndarray | None = None) -> np.ndarray:
    """``ihs_to_rgb(new_intensity, *rgb_to_ihs(rgb)[1:])`` in closed form: RGB → IHS, I
    replaced, IHS → RGB.

    H and S are invariant to scaling the RGB vector (S = 1 − min/I, and θ depends on
    channel ratios only), and the inverse (eq. 6–7) is linear in I at fixed H and S, so
    the round trip is ``rgb · I'/I``; black (I = 0, grey by convention: H = S = 0) becomes
    the grey ``(I', I', I')``. This skips the arccos and the two cosines per pixel
    (``tests/test_ihs.py`` checks the two against each other). ``out``: written there (it may
    be ``rgb`` itself)."""
    lit = intensity > 0
    scale = (new_intensity / np.where(lit, intensity, 1))[..., None]
    out = rgb * scale if out is None else np.multiply(rgb, scale, out=out)
    np.copyto(out, new_intensity[..., None], where=~lit[..., None])
    return out


def fuse_rgbd(rgb_uint8: np.ndarray, depth_m: np.ndarray, *, depth_min_m: float = 0.4,
              depth_max_m: float = 40.0, mode: str = "replace", weight: float = 1.0,
              size_px: int = 224) -> np.ndarray:
    """RGB (h, w, 3) uint8 + metric depth (h, w) → the (size, size, 3) uint8 IHS fusion."""
    if mode not in FUSION_MODES:
        raise ValueError(f"mode must be one of {FUSION_MODES}, got {mode!r}")
    if rgb_uint8.shape[:2] != depth_m.shape:
        raise ValueError(f"RGB {rgb_uint8.shape[:2]} and depth {depth_m.shape} differ in size")
    # In place where a step has the array to itself, and element-wise: the same operations in
    # the same order as the plain expressions, so the same bits (tests/test_ihs.py), in about
    # 40 % of the time (benchmarks/bench_images.py).
    rgb = rgb_uint8.astype(np.float32)
    rgb /= np.float32(255)
    # (R + G) + B: the order numpy's sum over the 3-long channel axis adds in, element-wise
    # (no strided reduction, and nothing a CPU's vector width could reorder).
    intensity = rgb[..., 0] + rgb[..., 1]
    intensity += rgb[..., 2]
    intensity /= np.float32(3)
    has_depth = depth_m > 0
    near_bright = depth_m.astype(np.float32)
    near_bright -= depth_min_m
    near_bright /= depth_max_m - depth_min_m
    np.clip(near_bright, 0, 1, out=near_bright)
    np.subtract(1, near_bright, out=near_bright)
    if mode == "replace":  # (1 − 1)·I + 1·D is D exactly
        fused_i = np.where(has_depth, near_bright, intensity)
    else:
        fused_i = np.where(has_depth, (1 - weight) * intensity + weight * near_bright, intensity
                           ).astype(np.float32)
    out = ihs_with_intensity(rgb, intensity, fused_i, out=rgb)
    np.clip(out, 0, 1, out=out)
    out *= 255
    img = np.rint(out, out=out).astype(np.uint8)
    if img.shape[:2] != (size_px, size_px):
        img = cv2.resize(img, (size_px, size_px), interpolation=cv2.INTER_AREA)
    return img
