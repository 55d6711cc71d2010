"""Names of the robustness variants and the ``drives.query`` fields each one changes.

The grammar lives here, apart from :mod:`streetloc.pipeline.robustness`, because
:mod:`streetloc.config.params` validates ``robustness.variants`` with it: the params
schema is imported by nearly every module, and the sweep imports nearly every
module, so the check must not reach the sweep.

Variant names:

* a condition: ``clear``, ``rain``, ``fog``, ``dusk``, ``night``;
* ``fog_mor<m>``: fog with a meteorological optical range of m metres (5–10000);
* ``rain_<r>mmh``: rain at r mm/h (1–200);
* ``dropout_<percent>``: that share of LiDAR returns lost on top of the condition's;
* ``noise_<n>cm``: LiDAR range noise σ of n cm on top of the condition's;
* ``exposure_x<factor>``: the camera's exposure multiplied by the factor;
* ``blackout``: the camera delivers black images and no depth.
"""

from __future__ import annotations

import re

from streetloc.config.conditions import CONDITION_NAMES

CONDITION_VARIANTS: tuple[str, ...] = CONDITION_NAMES


def variant_overrides(name: str) -> dict[str, str | float | bool]:
    """The ``drives.query`` fields a variant changes; ValueError for an unknown name."""
    if name in CONDITION_VARIANTS:
        return {"condition": name}
    if (m := re.fullmatch(r"fog_mor(\d{1,5})", name)) and 5 <= int(m.group(1)) <= 10000:
        return {"condition": "fog", "fog_mor_m": float(m.group(1))}
    if (m := re.fullmatch(r"rain_(\d{1,3})mmh", name)) and 1 <= int(m.group(1)) <= 200:
        return {"condition": "rain", "rain_mmh": float(m.group(1))}
    if name == "blackout":
        return {"camera_blackout": True}
    if m := re.fullmatch(r"dropout_(\d{1,2})", name):
        return {"lidar_dropout": int(m.group(1)) / 100.0}
    if m := re.fullmatch(r"noise_(\d{1,2})cm", name):
        return {"lidar_range_sigma_m": int(m.group(1)) / 100.0}
    if m := re.fullmatch(r"exposure_x(\d+(?:\.\d+)?)", name):
        if float(m.group(1)) > 0:
            return {"camera_exposure": float(m.group(1))}
    raise ValueError(f"unknown variant {name!r}; allowed: {', '.join(CONDITION_VARIANTS)}, "
                     "fog_mor<m>, rain_<r>mmh, dropout_<percent>, noise_<n>cm, exposure_x<factor>, blackout")
