"""Robustness sweeps: the query drive re-recorded under another condition or a sensor fault.

Variant names (``robustness.variants``):

* a condition: ``clear``, ``rain``, ``fog``, ``dusk``, ``night``;
* ``dropout_<percent>``: that share of LiDAR returns lost on top of the condition's;
* ``noise_<n>cm``: LiDAR range noise σ of n cm on top of the condition's;
* ``exposure_x<factor>``: the camera's exposure multiplied by the factor;
* ``blackout``: the camera delivers black images and no depth.

Each variant re-records only the query drive (same route, seed and everything
else) and localizes it against the unchanged clear map with the models of the
``drives`` protocol.
"""

from __future__ import annotations

import re

CONDITION_VARIANTS = ("clear", "rain", "fog", "dusk", "night")


def variant_overrides(name: str) -> dict:
    """The ``drives.query`` fields a variant changes; ValueError for an unknown name."""
    if name in CONDITION_VARIANTS:
        return {"condition": name}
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
                     "dropout_<percent>, noise_<n>cm, exposure_x<factor>, blackout")


def run_robustness_variant(params, name: str, raw_dir, images_dir, models_dir, index_dir, work_dir,
                           out_json) -> None:
    """Re-record the query drive as the variant, make its images, localize it in every mode
    against the clear map (the ``localize`` stage's map indexes); write the metrics (same
    keys as ``metrics.json``)."""
    import json
    from dataclasses import replace

    import pandas as pd

    from streetloc.cnn import set_deterministic
    from streetloc.evaluate import table_metrics
    from streetloc.images import make_drive_images
    from streetloc.io import InputError, atomic_dir, atomic_write_text, to_json
    from streetloc.localize import localize_all
    from streetloc.simulate import simulate
    from streetloc.train import read_index

    query = replace(params.drives.query, **variant_overrides(name))
    variant = replace(params, drives=replace(params.drives, query=query))
    set_deterministic(params.train.seed, params.train.threads)
    sensors_path = raw_dir / "map" / "sensors.json"
    if not sensors_path.is_file():
        raise InputError(f"{sensors_path}: missing (run the simulate stage first)")
    with atomic_dir(work_dir) as tmp:
        simulate(variant, tmp / "raw", drives=("query",))
        make_drive_images(tmp / "raw" / "query", tmp / "images" / "query", variant.images)
        tables = localize_all(read_index(images_dir, "map"), raw_dir / "map", images_dir / "map",
                              pd.read_csv(tmp / "images" / "query" / "index.csv"), tmp / "raw" / "query",
                              tmp / "images" / "query", models_dir, "drives", params.localize,
                              json.loads(sensors_path.read_text()), index_dir, reuse_indexes=True)
        atomic_write_text(out_json, to_json({mode: table_metrics(t) for mode, t in tables.items()}))


def run_robustness_summary(variants: tuple[str, ...], metrics_path, variants_dir, out_json,
                           plots_dir) -> None:
    """``reports/robustness.json`` ({variant: {mode: metrics}}, ``clear`` from ``metrics.json``),
    a CSV per mode for the DVC plots, and a PNG."""
    import json

    import pandas as pd

    from streetloc.io import InputError, atomic_dir, atomic_write_text, to_json
    from streetloc.plots import robustness_figure

    for path in [metrics_path] + [variants_dir / f"{v}.json" for v in variants]:
        if not path.is_file():
            raise InputError(f"{path}: missing (run the robustness stages first)")
    data = {"clear": json.loads(metrics_path.read_text())["drives"]}
    data.update({v: json.loads((variants_dir / f"{v}.json").read_text()) for v in variants if v != "clear"})
    atomic_write_text(out_json, to_json(data))
    with atomic_dir(plots_dir) as tmp:
        modes = list(data["clear"])
        for mode in modes:
            rows = [{"variant": v, "street_accuracy": m[mode]["street_accuracy"], "med_m": m[mode]["med_m"]}
                    for v, m in data.items()]
            atomic_write_text(tmp / f"{mode}.csv", pd.DataFrame(rows).to_csv(index=False))
        robustness_figure(data, tmp / "robustness.png")
