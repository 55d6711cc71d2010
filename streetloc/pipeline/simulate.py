"""The ``simulate`` stage: the ``map`` and ``query`` drives recorded (:mod:`streetloc.sim.recording`)
and their figures (the city map, one panel per street, the conditions); with ``data.source:
kitti`` the same drives read from a recorded KITTI dataset in place of the simulator
(:mod:`streetloc.datasets.kitti_source`)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from streetloc.config.params import DataParams, ExecutorParams, SimulationParams
from streetloc.core.executor import open_executor
from streetloc.core.io import atomic_write_text, to_json
from streetloc.sim.recording import DRIVES, capture_conditions, simulate


def simulate_reports(params: SimulationParams, raw_dir: Path, reports_dir: Path) -> dict:
    """Figures of the recorded drives and the stage's metrics (coverage, collisions)."""
    from streetloc.sim.figures import city_map_figure, conditions_figure, street_panel_figure
    from streetloc.sim.world import generate_city

    layout = generate_city(params.world)
    poses = {d: pd.read_csv(raw_dir / d / "poses.csv") for d in DRIVES}
    city_map_figure(layout, poses, reports_dir / "city_map.png")
    for st in layout.streets:
        street_panel_figure(raw_dir / "map", poses["map"], st.index, st.name,
                            params.camera.depth_max_m, reports_dir / f"street_{st.index}.png")
    conditions_figure(capture_conditions(params), params.camera.depth_max_m,
                      params.lidar.max_range_m, reports_dir / "conditions.png")
    metrics: dict = {}
    for d in DRIVES:
        s = json.loads((raw_dir / d / "summary.json").read_text())
        metrics[d] = {
            "frames": s["frames"],
            "collisions": s["collisions"],
            "avoidance_activations": s["avoidance_activations"],
            "min_street_coverage": min(v["coverage"] for v in s["streets"].values()),
            "metres_driven": round(sum(v["metres_driven"] for v in s["streets"].values()), 3),
        }
    return metrics


def run_simulate_stage(params: SimulationParams, raw_dir: Path, reports_dir: Path,
                       metrics_path: Path, executor: ExecutorParams | None = None) -> None:
    """Everything the ``simulate`` stage writes, each output replaced atomically; the streets
    run on ``executor`` (None: local processes), connected before anything is written."""
    from streetloc.core.io import atomic_dir

    with open_executor(executor) as ex, atomic_dir(raw_dir) as tmp_raw:
        ex.check_shared(tmp_raw)
        simulate(params, tmp_raw, executor=ex)
        with atomic_dir(reports_dir) as tmp_reports:
            metrics = simulate_reports(params, tmp_raw, tmp_reports)
            atomic_write_text(metrics_path, to_json(metrics))


def run_kitti_stage(data: DataParams, raw_dir: Path, reports_dir: Path, metrics_path: Path) -> None:
    """What the ``simulate`` stage writes, read from the KITTI dataset of ``data.kitti``."""
    from streetloc.core.io import atomic_dir
    from streetloc.datasets.kitti_source import kitti_reports, read_kitti_drives

    tables = read_kitti_drives(data.kitti, raw_dir)
    with atomic_dir(reports_dir) as tmp_reports:
        metrics = kitti_reports(tables, tmp_reports)
        atomic_write_text(metrics_path, to_json(metrics))


def run_source_stage(data: DataParams, params: SimulationParams, raw_dir: Path, reports_dir: Path,
                     metrics_path: Path, executor: ExecutorParams | None = None) -> None:
    """The drives from ``data.source``: simulated, or read from a recorded dataset."""
    if data.source == "kitti":
        run_kitti_stage(data, raw_dir, reports_dir, metrics_path)
    else:
        run_simulate_stage(params, raw_dir, reports_dir, metrics_path, executor)
