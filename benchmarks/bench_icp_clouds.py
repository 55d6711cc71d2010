"""Benchmark of a query drive's ICP modes with and without shared query clouds (prints figures;
not a test).

A robustness variant registers its query drive in every ICP mode, single frame and tracked:
``lidar_icp`` and ``lidar_retrieval_icp`` twice each (their LiDAR scans), ``depth25d_icp``
twice (the camera's depth). Reading a scan, de-noising it (DROR) and voxel-downsampling it
costs about as much as registering it, so the ``localize_variant`` stages make each frame's
ICP source once (:class:`streetloc.icp.query_icp.QueryClouds`) and every mode registers that.

On the committed clear query drive (``dvc repro localize``), taking turns ``--repeats`` times:
the six ICP runs with one shared :class:`QueryClouds`, and with none (budget 0: each
registration makes its source, as before sharing). Prints the median wall seconds of each,
their ratio, and checks that both give the same tables:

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


def icp_runs(clouds: QueryClouds, database: DriveFrames, query: DriveFrames, sensors: dict, threads: int,
             spec: TrackSpec) -> dict[str, pd.DataFrame]:
    """Every ICP mode over the query drive, single frame then tracked, sharing ``clouds``."""
    targets = Path("data/features") / f"drives_{ICP_TARGETS}.npz"
    odometry = query_odometry(pd.read_csv(query.raw / "poses.csv"), query.rows["frame"].to_numpy())
    out = {}
    icp_modes = [(name, mode) for name, mode in MODES.items() if mode.kind == "icp"]
    for name, mode in icp_modes:
        own = pd.read_csv(f"reports/queries/drives_{mode.refines}.csv").iloc[:len(query.rows)]
        out[name] = refine_with_icp(own, database, query, icp_spec(mode.cloud), targets, True, mode.cloud,
                                    sensors, threads, clouds)
    for name, mode in icp_modes:
        own = pd.read_csv(f"reports/tracked/{mode.refines}.csv").iloc[:len(query.rows)]
        out[f"{name}@tracked"] = tracked_icp_table(own, database, query, odometry, mode.cloud, sensors,
                                                   targets, True, spec, clouds)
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
    seconds: dict[str, list[float]] = {"shared": [], "unshared": []}
    tables: dict[str, dict] = {}
    for _ in range(args.repeats):
        for label, budget in (("shared", 256 << 20), ("unshared", 0)):
            start = time.perf_counter()
            tables[label] = icp_runs(QueryClouds(budget), database, query, sensors,
                                     params.localize.icp_threads, spec)
            seconds[label].append(time.perf_counter() - start)
    same = all(tables["shared"][k].equals(tables["unshared"][k]) for k in tables["shared"])
    shared, unshared = statistics.median(seconds["shared"]), statistics.median(seconds["unshared"])
    print(f"{len(queries)} queries, {len(tables['shared'])} ICP runs, {params.localize.icp_threads} threads, "
          f"{args.repeats} repeats")
    print(f"shared clouds:   median {shared:.1f} s  ({', '.join(f'{s:.1f}' for s in seconds['shared'])})")
    print(f"unshared clouds: median {unshared:.1f} s  ({', '.join(f'{s:.1f}' for s in seconds['unshared'])})")
    print(f"ratio unshared / shared: {unshared / shared:.2f}; same tables: {same}")


if __name__ == "__main__":
    main()
