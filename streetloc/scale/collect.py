"""One city's figures (stage ``collect@<city>`` of ``scale/dvc.yaml``): its size, its drives,
each mode's database and the metrics its ``evaluate`` stage wrote, on the ``drives`` protocol
(the map drive the database, the separate query drive the queries)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from streetloc.config.params import Params
from streetloc.core.io import InputError, atomic_write_text, to_json
from streetloc.place.localizer import database_blocks
from streetloc.place.modes import MODES

PROTOCOL = "drives"
TRACKED_KEY = f"{PROTOCOL}_tracked"  # metrics.json's section of the tracked modes
SINGLE_FRAME_METRICS = ("street_accuracy", "recall1_5m", "recall1_10m", "med_m", "median_m")
TRACKED_METRICS = (*SINGLE_FRAME_METRICS, "first_fix_m")


def _read_json(path: Path, what: str) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: missing or corrupt {what} ({exc})") from None


def database_rows(name: str, p: Params, map_frames: int, map_kinds: list[str]) -> int:
    """The database views a mode searches: one per map frame and block of views (turned round,
    fog-thinned, turned wedges) for the image modes, one per map frame for Scan Context and the
    oracle; an ICP mode searches the database of the mode it refines."""
    mode = MODES[name]
    if mode.kind == "icp":
        return database_rows(mode.refines, p, map_frames, map_kinds)
    if mode.kind in ("scancontext", "oracle"):
        return map_frames
    return len(database_blocks(mode, p.localize, map_kinds)) * map_frames


def _figures(metrics: dict, keys: tuple[str, ...]) -> dict:
    return {k: metrics[k] for k in keys if k in metrics}


def city_figures(name: str, p: Params, simulate_metrics: dict, metrics: dict, map_kinds: list[str]) -> dict:
    """The city's row of the study (pure: from the parsed files)."""
    w = p.world
    n_x = w.streets_x or -(-w.streets // 2)
    if PROTOCOL not in metrics:
        raise InputError(f"metrics.json of city {name}: no {PROTOCOL!r} protocol")
    single = metrics[PROTOCOL]
    tracked = metrics.get(TRACKED_KEY, {})
    sim_map, sim_query = simulate_metrics["map"], simulate_metrics["query"]
    return {
        "city": name, "streets": w.streets, "grid": f"{n_x}x{w.streets - n_x}", "size_m": w.size_m,
        "area_km2": round(w.size_m * w.size_m / 1e6, 6), "world_seed": w.seed,
        "spacing_m": p.drives.map.spacing_m,
        "map_frames": sim_map["frames"], "query_frames": sim_query["frames"],
        "map_metres": sim_map["metres_driven"], "query_metres": sim_query["metres_driven"],
        "min_street_coverage": min(sim_map["min_street_coverage"], sim_query["min_street_coverage"]),
        "collisions": sim_map["collisions"] + sim_query["collisions"],
        "index": p.localize.index,
        "database_rows": {m: database_rows(m, p, sim_map["frames"], map_kinds) for m in single},
        "single_frame": {m: _figures(v, SINGLE_FRAME_METRICS) for m, v in single.items()},
        "tracked": {m: _figures(v, TRACKED_METRICS) for m, v in tracked.items()},
    }


def run_collect_stage(name: str, p: Params, city_dir: Path, out_path: Path) -> None:
    """Stage ``collect@<name>``: the city's figures from its pipeline's outputs, to ``out_path``."""
    reports = city_dir / "reports"
    index_path = city_dir / "data" / "images" / "map" / "index.csv"
    try:
        map_kinds = list(pd.read_csv(index_path, nrows=0).columns)
    except (OSError, ValueError) as exc:
        raise InputError(f"{index_path}: missing or corrupt image index ({exc})") from None
    row = city_figures(name, p, _read_json(reports / "simulate_metrics.json", "simulate metrics"),
                       _read_json(reports / "metrics.json", "metrics"), map_kinds)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_path, to_json(row))
