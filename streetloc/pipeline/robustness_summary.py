"""The ``robustness_summary`` stage: each variant's single-frame tables voted with ``localize.k``
from its matches (``localize_variant``; a mode not run again answers as on the clear drive) and
their metrics (``reports/robustness/<variant>.json``), merged with the tracked ones and the
clear run's into ``reports/robustness.json``, with a CSV per mode for DVC plots, a PNG and the
headline figures (``reports/robustness_headline.json``)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from streetloc.core.io import InputError, atomic_dir, atomic_write_text, to_json
from streetloc.core.variant_files import VariantRecording, saved_table
from streetloc.evaluation.plots import robustness_figure
from streetloc.evaluation.tables import table_metrics
from streetloc.place.matches import read_matches, vote_all
from streetloc.place.modes import SWEPT_MODES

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
    the variants of a robustness summary (``{variant: {mode: metrics}}``, ``clear`` left out;
    none without variants)."""
    variants = [v for v in data if v != "clear"]
    out = {}
    for mode in [m for base in modes for m in (base, f"{base}@tracked")]:
        acc = [data[v][mode]["street_accuracy"] for v in variants if mode in data[v]]
        if acc:
            out[mode] = {"worst_street_accuracy": min(acc),
                         "mean_street_accuracy": round(sum(acc) / len(acc), 6)}
    return out


def variant_metrics(k: int, matches_dir: Path, modes_file: Path, queries_dir: Path) -> dict:
    """Every swept mode's single-frame metrics on one variant (:data:`SWEPT_MODES`: those of
    ``metrics.json``'s ``drives`` but the re-ranking ones): the modes run again voted with
    ``k`` from their matches under ``matches_dir``, the others the clear drive's tables
    (``queries_dir/drives_<mode>.csv``)."""
    rerun = VariantRecording(matches_dir, modes_file).read_modes()["run"]
    matches = read_matches(matches_dir)
    if sorted(matches) != sorted(rerun):
        raise InputError(f"{matches_dir}: matches of {', '.join(matches) or 'no mode'}, but {modes_file} "
                         f"runs {', '.join(rerun) or 'no mode'} again (run localize_variant again)")
    tables = vote_all(matches, k, str(matches_dir))
    for mode in SWEPT_MODES:
        if mode not in tables:
            tables[mode] = saved_table(queries_dir / f"drives_{mode}.csv", "vote")
    return {mode: table_metrics(tables[mode]) for mode in SWEPT_MODES}


def run_robustness_summary(variants: tuple[str, ...], k: int, metrics_path: Path, queries_dir: Path,
                           matches_dir: Path, modes_dir: Path, variants_dir: Path, tracked_dir: Path,
                           out_json: Path, plots_dir: Path, headline_path: Path | None = None) -> None:
    """``reports/robustness.json`` ({variant: {mode: metrics}} of the swept modes, ``clear``
    from ``metrics.json``;
    the tracked modes as ``<mode>@tracked``), a CSV per mode for the DVC plots, a PNG, and with
    ``headline_path`` the worst and mean street accuracy of the headline modes there. Per
    variant, the single-frame metrics (:func:`variant_metrics` of ``matches_dir/<v>/`` and
    ``modes_dir/<v>.json``) are written to ``variants_dir/<v>.json``; the tracked ones are
    ``tracked_dir/<v>.json`` (``track_variant``)."""
    names = [v for v in variants if v != "clear"]
    for path in [metrics_path] + [tracked_dir / f"{v}.json" for v in names]:
        if not path.is_file():
            raise InputError(f"{path}: missing (run the robustness stages first)")
    with atomic_dir(variants_dir) as tmp:
        for v in names:
            metrics = variant_metrics(k, matches_dir / v, modes_dir / f"{v}.json", queries_dir)
            atomic_write_text(tmp / f"{v}.json", to_json(metrics))
    files = [(variants_dir / f"{v}.json", tracked_dir / f"{v}.json") for v in names]
    clear = json.loads(metrics_path.read_text())
    data = {"clear": {**{m: v for m, v in clear["drives"].items() if m in SWEPT_MODES},
                      **{f"{m}@tracked": v for m, v in clear.get("drives_tracked", {}).items()}}}
    for v, (single, tracked) in zip(names, files):
        data[v] = {**_read_json(single), **_read_json(tracked)}
    atomic_write_text(out_json, to_json(data))
    if headline_path is not None:
        atomic_write_text(headline_path, to_json(robustness_headline(data)))
    with atomic_dir(plots_dir) as tmp:
        modes = list(data["clear"])
        for mode in modes:
            # (no street accuracy where the data has no streets)
            rows = [{"variant": v, **{key: m[mode][key] for key in ("street_accuracy", "med_m")
                                      if key in m[mode]}} for v, m in data.items()]
            atomic_write_text(tmp / f"{mode}.csv", pd.DataFrame(rows).to_csv(index=False))
        if names:  # no variants (a recorded source): nothing to draw
            robustness_figure(data, tmp / "robustness.png")
