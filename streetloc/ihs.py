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

FUSION_MODES = ("replace", "blend")


def rgb_to_ihs(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RGB floats in [0, 1], shape (…, 3) → (I, H in degrees, S), each (…).

    Eq. 5: θ = arccos(½[(R−G)+(R−B)] / √((R−G)² + (R−B)(G−B))); eq. 4: H = θ
    if B ≤ G else 360° − θ; eq. 6: S = 1 − 3·min(R,G,B)/(R+G+B); eq. 7:
    I = (R+G+B)/3. Greys (θ undefined) get H = 0, S = 0; black I = S = 0.
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    total = r + g + b
    intensity = total / 3.0
    num = 0.5 * ((r - g) + (r - b))
    den = np.sqrt((r - g) ** 2 + (r - b) * (g - b))
    grey = den <= 1e-12
    theta = np.degrees(np.arccos(np.clip(num / np.where(grey, 1.0, den), -1.0, 1.0)))
    hue = np.where(b <= g, theta, 360.0 - theta)
    hue = np.where(grey, 0.0, hue % 360.0)
    darkest = np.minimum(np.minimum(r, g), b)
    sat = np.where(total > 0, 1.0 - 3.0 * darkest / np.where(total > 0, total, 1.0), 0.0)
    sat = np.where(grey, 0.0, sat)
    return intensity, hue, sat


def ihs_to_rgb(intensity: np.ndarray, hue_deg: np.ndarray, sat: np.ndarray) -> np.ndarray:
    """The inverse transform (the sector formulas), (…) ×3 → (…, 3).

    In the sector containing H (RG: 0–120°, GB: 120–240°, BR: 240–360°), with
    h = H minus the sector start: the channel after the sector's pair is
    I(1 − S), its first channel I(1 + S·cos h / cos(60° − h)), and the second
    3I minus the other two.
    """
    i = np.asarray(intensity, dtype=np.float64)
    h = np.asarray(hue_deg, dtype=np.float64) % 360.0
    s = np.asarray(sat, dtype=np.float64)
    sector = np.minimum((h // 120.0).astype(np.int64), 2)
    hr = np.radians(h - 120.0 * sector)
    low = i * (1.0 - s)
    high = i * (1.0 + s * np.cos(hr) / np.cos(np.radians(60.0) - hr))
    mid = 3.0 * i - (low + high)
    out = np.empty(i.shape + (3,))
    # (first, second, third) channel of each sector: RG → (R, G, B), GB → (G, B, R), BR → (B, R, G)
    for k, (first, second, third) in enumerate(((0, 1, 2), (1, 2, 0), (2, 0, 1))):
        m = sector == k
        out[..., first][m], out[..., second][m], out[..., third][m] = high[m], mid[m], low[m]
    return out


def fuse_rgbd(rgb_uint8: np.ndarray, depth_m: np.ndarray, *, depth_min_m: float = 0.4,
              depth_max_m: float = 40.0, mode: str = "replace", weight: float = 1.0,
              size_px: int = 224) -> np.ndarray:
    """RGB (h, w, 3) uint8 + metric depth (h, w) → the (size, size, 3) uint8 IHS fusion."""
    if mode not in FUSION_MODES:
        raise ValueError(f"mode must be one of {FUSION_MODES}, got {mode!r}")
    if rgb_uint8.shape[:2] != depth_m.shape:
        raise ValueError(f"RGB {rgb_uint8.shape[:2]} and depth {depth_m.shape} differ in size")
    intensity, hue, sat = rgb_to_ihs(rgb_uint8 / 255.0)
    has_depth = depth_m > 0
    near_bright = 1.0 - np.clip((depth_m - depth_min_m) / (depth_max_m - depth_min_m), 0.0, 1.0)
    w = 1.0 if mode == "replace" else weight
    fused_i = np.where(has_depth, (1.0 - w) * intensity + w * near_bright, intensity)
    out = np.clip(ihs_to_rgb(fused_i, hue, sat), 0.0, 1.0)
    img = np.rint(out * 255.0).astype(np.uint8)
    if img.shape[:2] != (size_px, size_px):
        img = cv2.resize(img, (size_px, size_px), interpolation=cv2.INTER_AREA)
    return img
