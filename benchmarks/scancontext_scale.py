"""Why Scan Context falls at city scale: its ring-key candidates, its radius, the query's
lateral offset, measured one at a time (prints figures and writes a JSON; not a test).

Scan Context (``streetloc/place/scancontext.py``, kept as published) ranks the map by the
ring key (per ring, the mean height: rotation-invariant) and re-ranks its 10 nearest by the
column-shift distance of the full descriptors. In the 10-street city of the scale study
(0.25 km², a frame every 2 m) it localized 38 % of the queries to their street. Three
suspects, each varied alone on the same recorded city:

* the ring-key pre-selection: how often the true place (a map frame within 5 m) is among the
  ring key's C nearest at all (``candidate_recall``), and the accuracy when C grows;
* the radius (the LiDAR's 30 m range): a shorter one sees less of the street;
* the query drive's 1 m lateral offset from the map's line: the same city driven again on
  the map's line (offset 0).

    python benchmarks/scancontext_scale.py --work /tmp/sc10 --out reports/scale/scancontext_at_scale.json

The city is ``params.yaml``'s with ``world.streets`` / ``world.size_m`` and both drives'
``spacing_m`` set as the scale study sets them; the recordings stay under ``--work`` (kept
between runs: delete it to record again).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from scipy.spatial import cKDTree

from streetloc.config.params import params_from_dict, params_to_dict
from streetloc.core.io import read_pcd
from streetloc.place.scancontext import ScanContextIndex, ScanContextSpec, ring_key, scan_context
from streetloc.sensor_models.beams import lidar_height_m

WITHIN_M = 5.0  # a place is found when the match lies this close to the query's true position


def city_params(base: Path, streets: int, side_m: float, spacing_m: float, query_offset_m: float) -> dict:
    """``base``'s params with the city's size, both drives' spacing and the query's offset."""
    d = yaml.safe_load(base.read_text())
    d["world"].update({"streets": streets, "streets_x": 0, "size_m": float(side_m)})
    for drive in ("map", "query"):
        d["drives"][drive]["spacing_m"] = float(spacing_m)
    d["drives"]["query"]["lateral_offset_m"] = float(query_offset_m)
    p = params_from_dict(d)
    cruise = p.controller.cruise_speed_mps * min(p.drives.map.speed_scale, p.drives.query.speed_scale)
    needed = math.ceil(4.0 * side_m / cruise)  # as the scale study: four times a street at cruise speed
    d["sim"]["max_time_per_street_s"] = float(max(p.sim.max_time_per_street_s, needed))
    return params_to_dict(params_from_dict(d))


def record(params: dict, out: Path, drives: tuple[str, ...]) -> None:
    """The drives recorded into ``out`` unless they are there already."""
    from streetloc.sim.recording import simulate

    if all((out / d / "poses.csv").is_file() for d in drives):
        return
    t0 = time.perf_counter()
    simulate(params_from_dict(params).simulation, out, drives=drives)
    print(f"recorded {', '.join(drives)} into {out} in {time.perf_counter() - t0:.0f} s")


def descriptors(drive: Path, height_m: float, spec: ScanContextSpec) -> tuple[pd.DataFrame, np.ndarray]:
    poses = pd.read_csv(drive / "poses.csv")
    desc = np.stack([scan_context(read_pcd(drive / "lidar" / f"{int(f):06d}.pcd"), height_m, spec)
                     for f in poses["frame"]])
    return poses, desc


def evaluate(db: pd.DataFrame, db_desc: np.ndarray, q: pd.DataFrame, q_desc: np.ndarray,
             spec: ScanContextSpec, recall_candidates: tuple[int, ...]) -> dict:
    """Street accuracy and Recall@1 (5 m) of Scan Context with ``spec``; the share of queries
    with a true place among the ring key's C nearest, for each C of ``recall_candidates``."""
    db_xy, q_xy = db[["x", "y"]].to_numpy(), q[["x", "y"]].to_numpy()
    true_places = cKDTree(db_xy).query_ball_point(q_xy, WITHIN_M)
    index = ScanContextIndex(db_desc, spec)
    top = np.array([index.query(d)[0] for d in q_desc])
    found = np.linalg.norm(db_xy[top] - q_xy, axis=1) <= WITHIN_M
    keys = cKDTree(ring_key(db_desc))
    street_ok = db["street"].to_numpy()[top] == q["street"].to_numpy()
    out = {"street_accuracy": round(float(street_ok.mean()), 4),
           "recall1_5m": round(float(found.mean()), 4), "candidate_recall": {}}
    for c in recall_candidates:
        _, cand = keys.query(ring_key(q_desc), k=min(c, len(db)))
        cand = cand.reshape(len(q), -1)
        hit = [bool(set(cand[i]) & set(true_places[i])) for i in range(len(q))]
        out["candidate_recall"][str(c)] = round(float(np.mean(hit)), 4)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--streets", type=int, default=10)
    ap.add_argument("--size-m", type=float, default=500.0)
    ap.add_argument("--spacing", type=float, default=2.0)
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    offsets = {}
    for offset in (None, 0.0):  # the params' query offset, then the map's line
        p = city_params(args.params, args.streets, args.size_m, args.spacing,
                        yaml.safe_load(args.params.read_text())["drives"]["query"]["lateral_offset_m"]
                        if offset is None else offset)
        offsets[p["drives"]["query"]["lateral_offset_m"]] = p
    base_offset = next(iter(offsets))
    record(offsets[base_offset], args.work / "city", ("map", "query"))
    record(offsets[0.0], args.work / "on_line", ("query",))
    p = params_from_dict(offsets[base_offset])
    height = lidar_height_m(json.loads((args.work / "city" / "map" / "sensors.json").read_text()))
    max_range = p.lidar.max_range_m
    results = []
    for radius in (max_range, max_range * 2 / 3, max_range / 2):
        spec_r = ScanContextSpec(max_radius_m=radius)
        db, db_desc = descriptors(args.work / "city" / "map", height, spec_r)
        queries = {base_offset: descriptors(args.work / "city" / "query", height, spec_r),
                   0.0: descriptors(args.work / "on_line" / "query", height, spec_r)}
        for offset, (q, q_desc) in queries.items():
            for candidates in ((10, 25, 50) if radius == max_range else (10,)):
                spec = ScanContextSpec(max_radius_m=radius, candidates=candidates)
                t0 = time.perf_counter()
                row = {"radius_m": radius, "candidates": candidates, "query_offset_m": offset,
                       **evaluate(db, db_desc, q, q_desc, spec, (10, 50, 200, len(db)))}
                results.append(row)
                print(json.dumps(row), f"({time.perf_counter() - t0:.0f} s)", flush=True)
    summary = {"command": "python benchmarks/scancontext_scale.py --work <dir> --out <json>"
                          f" --streets {args.streets} --size-m {args.size_m} --spacing {args.spacing}",
               "city": {"streets": args.streets, "size_m": args.size_m, "spacing_m": args.spacing,
                        "map_frames": int(len(db))},
               "within_m": WITHIN_M, "results": results}
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
