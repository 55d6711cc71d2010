"""The ``robustness_summary`` stage's logic: the sweep's per-variant metrics merged with the
clear run's into ``reports/robustness.json``, with a CSV per mode for DVC plots and a PNG.
Its own module so that the stage depends on what it runs, not on the whole sweep."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from streetloc.core.io import InputError, atomic_dir, atomic_write_text, to_json
from streetloc.evaluation.plots import robustness_figure


def run_robustness_summary(variants: tuple[str, ...], metrics_path: Path, variants_dir: Path,
                           out_json: Path, plots_dir: Path) -> None:
    """``reports/robustness.json`` ({variant: {mode: metrics}}, ``clear`` from ``metrics.json``;
    the tracked modes as ``<mode>@tracked``),
    a CSV per mode for the DVC plots, and a PNG."""
    for path in [metrics_path] + [variants_dir / f"{v}.json" for v in variants]:
        if not path.is_file():
            raise InputError(f"{path}: missing (run the robustness stages first)")
    clear = json.loads(metrics_path.read_text())
    data = {"clear": {**clear["drives"],
                      **{f"{m}@tracked": v for m, v in clear.get("drives_tracked", {}).items()}}}
    data.update({v: json.loads((variants_dir / f"{v}.json").read_text()) for v in variants if v != "clear"})
    atomic_write_text(out_json, to_json(data))
    with atomic_dir(plots_dir) as tmp:
        modes = list(data["clear"])
        for mode in modes:
            rows = [{"variant": v, "street_accuracy": m[mode]["street_accuracy"], "med_m": m[mode]["med_m"]}
                    for v, m in data.items()]
            atomic_write_text(tmp / f"{mode}.csv", pd.DataFrame(rows).to_csv(index=False))
        robustness_figure(data, tmp / "robustness.png")
