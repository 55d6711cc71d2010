"""Benchmark of a query drive's ICP modes with and without shared query clouds (prints figures;
not a test).

A robustness variant registers its query drive in every ICP mode, single frame and tracked:
``lidar_icp`` and ``lidar_retrieval_icp`` twice each (their LiDAR scans), ``depth25d_icp``
twice (the camera's depth). Reading a scan, de-noising it (DROR) and voxel-downsampling it
costs about as much as registering it, so each stage makes each frame's ICP source once
(:class:`streetloc.icp.query_icp.QueryClouds`) and every ICP mode it runs registers that: the
``localize_variant`` stage's single-frame modes share one, the ``track_variant`` stage's
tracked modes another.

On the committed clear query drive (``dvc repro track``), taking turns ``--repeats`` times,
the six ICP runs: ``per_stage`` (one :class:`QueryClouds` for the single-frame runs, another
for the tracked ones, as the stages run them), ``one`` (one for all six: what a single stage
doing both would share) and ``unshared`` (budget 0: each registration makes its source).
Prints the median wall seconds of each, the ratios, and checks that all give the same tables:

    python benchmarks/bench_icp_clouds.py [--repeats 3] [--queries N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import pandas as pd

from streetloc.config.params import load_params
from streetloc.core.protocols import DriveFrames
from streetloc.icp.query_icp import QueryClouds, refine_with_icp
from streetloc.icp.registration import icp_spec
from streetloc.imaging.image_files import read_index
from streetloc.place.modes import ICP_TARGETS, MODES
from streetloc.tracking.bayes_filter import TrackSpec
from streetloc.tracking.drive_tracking import query_odometry, tracked_icp_table


def icp_runs(single: QueryClouds, tracked: QueryClouds, database: DriveFrames, query: DriveFrames,
             sensors: dict, threads: int, spec: TrackSpec) -> dict[str, pd.DataFrame]:
    """Every ICP mode over the query drive, single frame (sharing ``single``) then tracked
    (sharing ``tracked``)."""
    targets = Path("data/features") / f"drives_{ICP_TARGETS}.npz"
    odometry = query_odometry(pd.read_csv(query.raw / "poses.csv"), query.rows["frame"].to_numpy())
    out = {}
    icp_modes = [(name, mode) for name, mode in MODES.items() if mode.kind == "icp"]
    for name, mode in icp_modes:
        own = pd.read_csv(f"reports/queries/drives_{mode.refines}.csv").iloc[:len(query.rows)]
        out[name] = refine_with_icp(own, database, query, icp_spec(mode.cloud), targets, True, mode.cloud,
                                    sensors, threads, single)
    for name, mode in icp_modes:
        own = pd.read_csv(f"reports/tracked/{mode.refines}.csv").iloc[:len(query.rows)]
        out[f"{name}@tracked"] = tracked_icp_table(own, database, query, odometry, mode.cloud, sensors,
                                                   targets, True, spec, tracked)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--queries", type=int, default=0, help="the first N queries only (0: all)")
    args = ap.parse_args()
    params = load_params("params.yaml")
    sensors = json.loads(Path("data/raw/map/sensors.json").read_text())
    queries = read_index(Path("data/images"), "query")
    if args.queries:
        queries = queries.iloc[:args.queries]
    database = DriveFrames(read_index(Path("data/images"), "map"), Path("data/raw/map"))
    query = DriveFrames(queries, Path("data/raw/query"))
    spec = TrackSpec(**params.track.model_dump())
    setups = {"per_stage": lambda: (QueryClouds(), QueryClouds()),
              "one": lambda: (QueryClouds(),) * 2,
              "unshared": lambda: (QueryClouds(0), QueryClouds(0))}
    seconds: dict[str, list[float]] = {label: [] for label in setups}
    tables: dict[str, dict] = {}
    for _ in range(args.repeats):
        for label, clouds in setups.items():
            start = time.perf_counter()
            tables[label] = icp_runs(*clouds(), database, query, sensors, params.localize.icp_threads, spec)
            seconds[label].append(time.perf_counter() - start)
    same = all(tables[label][k].equals(tables["unshared"][k]) for label in setups for k in tables[label])
    med = {label: statistics.median(v) for label, v in seconds.items()}
    print(f"{len(queries)} queries, {len(tables['one'])} ICP runs, {params.localize.icp_threads} threads, "
          f"{args.repeats} repeats")
    for label, v in seconds.items():
        print(f"{label:<10s} median {med[label]:.1f} s  ({', '.join(f'{x:.1f}' for x in v)})")
    print(f"unshared / per_stage {med['unshared'] / med['per_stage']:.2f}; per_stage / one "
          f"{med['per_stage'] / med['one']:.2f}; same tables: {same}")

if __name__ == "__main__":
    main()
