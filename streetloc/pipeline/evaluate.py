"""The ``evaluate`` stage: the per-query and tracked tables → ``reports/metrics.json``, the
per-street table and the figures."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from streetloc.config.params import DataParams
from streetloc.core.io import atomic_dir, atomic_write_text, to_json
from streetloc.core.protocols import PROTOCOLS
from streetloc.evaluation.tables import (
    TRACKED,
    error_cdf,
    headline_metrics,
    per_street_rows,
    read_queries,
    read_tracked,
    table_metrics,
)
from streetloc.place.modes import TRACKED_MODES, modes_for_sensors
from streetloc.sim.world import generate_city


def run_evaluate_stage(queries_dir: Path, tracked_dir: Path, metrics_path: Path, per_street_path: Path,
                       plots_dir: Path, world_params, headline_path: Path | None = None,
                       data: DataParams | None = None) -> None:
    """metrics.json, per_street.csv and the plots (error CDFs, confusions, trajectory map);
    the tracked modes under the protocol key ``drives_tracked``; with ``headline_path`` also the
    headline figures (:func:`streetloc.evaluation.tables.headline_metrics`) there. The modes
    are those ``data``'s sensors allow, tracked where its drives have odometry; a recorded
    source has no streets: no confusions, no city map."""
    data = data or DataParams()
    modes = modes_for_sensors(data.sensors)
    from streetloc.evaluation.plots import confusion_figure, error_cdf_figure, trajectory_map_figure

    metrics: dict = {}
    per_street: list[dict] = []
    tables = {(pr, m): read_queries(queries_dir, pr, m) for pr in PROTOCOLS for m in modes}
    if data.tracked:
        tables.update({(TRACKED, m): read_tracked(tracked_dir, m) for m in TRACKED_MODES if m in modes})
    with atomic_dir(plots_dir) as tmp:
        (tmp / "cdf").mkdir()
        (tmp / "confusion").mkdir()
        for (protocol, mode), t in tables.items():
            metrics.setdefault(protocol, {})[mode] = table_metrics(t)
            if data.source == "simulate":
                per_street += per_street_rows(protocol, mode, t)
            if protocol in ("drives", TRACKED):
                name = mode if protocol == "drives" else f"tracked_{mode}"
                cdf = error_cdf(t["error_m"].to_numpy())
                atomic_write_text(tmp / "cdf" / f"{name}.csv", cdf.to_csv(index=False))
                if data.source != "simulate":
                    continue
                atomic_write_text(tmp / "confusion" / f"{name}.csv",
                                  t[["true_street", "pred_street"]].rename(
                                      columns={"true_street": "actual", "pred_street": "predicted"}
                                  ).to_csv(index=False))
        drives = {m: tables[("drives", m)] for m in modes}
        error_cdf_figure(drives, tmp / "error_cdf.png")
        if data.source == "simulate":
            city = generate_city(world_params)
            confusion_figure(drives, tmp / "confusion.png", {s.index: s.name for s in city.streets})
            trajectory_map_figure(city, drives, tmp / "trajectories.png")
    atomic_write_text(metrics_path, to_json(metrics))
    if headline_path is not None:
        atomic_write_text(headline_path, to_json(headline_metrics(metrics)))
    atomic_write_text(per_street_path, pd.DataFrame(per_street).to_csv(index=False))
