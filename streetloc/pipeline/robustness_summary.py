"""The ``robustness_summary`` stage: the per-variant metrics merged with the clear run's into
``reports/robustness.json``, with a CSV per mode for DVC plots, a PNG and the headline figures
(``reports/robustness_headline.json``)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from streetloc.core.io import InputError, atomic_dir, atomic_write_text, to_json
from streetloc.evaluation.plots import robustness_figure

HEADLINE_MODES = ("lidar", "lidar_icp", "lidar_retrieval", "depth25d")


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not JSON ({exc.msg})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected an object of modes")
    return data


def robustness_headline(data: dict, modes: tuple[str, ...] = HEADLINE_MODES) -> dict:
    """Per headline mode, single frame and tracked: the worst and the mean street accuracy over
    the variants of a robustness summary (``{variant: {mode: metrics}}``, ``clear`` left out)."""
    variants = [v for v in data if v != "clear"]
    out = {}
    for mode in [m for base in modes for m in (base, f"{base}@tracked")]:
        acc = [data[v][mode]["street_accuracy"] for v in variants if mode in data[v]]
        if acc:
            out[mode] = {"worst_street_accuracy": min(acc),
                         "mean_street_accuracy": round(sum(acc) / len(acc), 6)}
    return out


def run_robustness_summary(variants: tuple[str, ...], metrics_path: Path, variants_dir: Path,
                           tracked_dir: Path, out_json: Path, plots_dir: Path,
                           headline_path: Path | None = None) -> None:
    """``reports/robustness.json`` ({variant: {mode: metrics}}, ``clear`` from ``metrics.json``;
    the tracked modes as ``<mode>@tracked``), a CSV per mode for the DVC plots, a PNG, and with
    ``headline_path`` the worst and mean street accuracy of the headline modes there. Per
    variant, the single-frame metrics are ``variants_dir/<v>.json`` (``localize_variant``), the
    tracked ones ``tracked_dir/<v>.json`` (``track_variant``)."""
    files = [(variants_dir / f"{v}.json", tracked_dir / f"{v}.json") for v in variants if v != "clear"]
    for path in [metrics_path] + [f for pair in files for f in pair]:
        if not path.is_file():
            raise InputError(f"{path}: missing (run the robustness stages first)")
    clear = json.loads(metrics_path.read_text())
    data = {"clear": {**clear["drives"],
                      **{f"{m}@tracked": v for m, v in clear.get("drives_tracked", {}).items()}}}
    for v, (single, tracked) in zip([v for v in variants if v != "clear"], files):
        data[v] = {**_read_json(single), **_read_json(tracked)}
    atomic_write_text(out_json, to_json(data))
    if headline_path is not None:
        atomic_write_text(headline_path, to_json(robustness_headline(data)))
    with atomic_dir(plots_dir) as tmp:
        modes = list(data["clear"])
        for mode in modes:
            rows = [{"variant": v, "street_accuracy": m[mode]["street_accuracy"], "med_m": m[mode]["med_m"]}
                    for v, m in data.items()]
            atomic_write_text(tmp / f"{mode}.csv", pd.DataFrame(rows).to_csv(index=False))
        robustness_figure(data, tmp / "robustness.png")
