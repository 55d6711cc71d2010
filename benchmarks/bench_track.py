"""Benchmark of localization over a drive (prints figures; not a test).

On the default map (needs ``dvc repro track``), one thread, p50 and p95 over the query
drive's frames:

* one filter update (motion + observation + estimate) of ``streetloc.tracking.bayes_filter`` over the
  map's views, from the saved ``depth25d`` neighbours;
* the camera-only query end to end, as a robot with only the RGB-D camera runs it per
  frame: its depth image → beam-sampled depth-2.5D image → CNN features (sparse
  convolutions) → PCA projection and K-NN over the map index → the filter update.

    python benchmarks/bench_track.py [--queries 200]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from streetloc.cnn.network import extract_features, inference_network, load_model
from streetloc.cnn.training import model_path
from streetloc.config.params import load_params
from streetloc.core.io import read_depth_png
from streetloc.exact.exacttorch import torch
from streetloc.imaging.depth25d import NoBeamReturnError, beam_sampled_depth_to_25d_image
from streetloc.imaging.frames import image_specs
from streetloc.imaging.image_files import read_index
from streetloc.place.knn import IndexSpec, load_index, query_index
from streetloc.place.localizer import database_blocks, neighbour_views
from streetloc.place.modes import MODES
from streetloc.tracking.bayes_filter import (
    MapViews,
    TrackSpec,
    estimate_view,
    forward_increments,
    motion_update,
    observation_likelihood,
)
from streetloc.tracking.drive_tracking import query_odometry, read_neighbours


def _pct(times: list[float]) -> str:
    ms = np.array(times) * 1000
    return f"p50 {np.median(ms):7.3f} ms   p95 {np.percentile(ms, 95):7.3f} ms"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--queries", type=int, default=200)
    args = ap.parse_args()
    p = load_params(args.params)
    torch.set_num_threads(1)
    raw, images = Path("data/raw"), Path("data/images")
    db, queries = read_index(images, "map"), read_index(images, "query")
    views = MapViews.from_poses(db)
    spec = TrackSpec(**p.track.model_dump())
    near_v, near_d = read_neighbours(Path("data/neighbours/drives_depth25d.npz"), queries["frame"].to_numpy(),
                                     db["frame"].to_numpy())
    odo = query_odometry(pd.read_csv(raw / "query" / "poses.csv"), queries["frame"].to_numpy())
    forward = forward_increments(odo)
    n_states = 2 * views.n
    print(f"map: {views.n} frames, {n_states} views; {len(queries)} query frames; 1 thread")

    belief = np.full(n_states, 1.0 / n_states)
    updates = []
    for t in range(1, len(queries)):
        t0 = time.perf_counter()
        belief = motion_update(belief, views, float(forward[t]), spec)
        belief = belief * observation_likelihood(n_states, near_v[t], near_d[t], spec.temperature)
        belief /= belief.sum()
        estimate_view(belief, views, spec)
        updates.append(time.perf_counter() - t0)
    print(f"filter update (motion + observation + estimate): {_pct(updates)}")

    sensors = json.loads((raw / "map" / "sensors.json").read_text())
    s = image_specs(p.images, sensors)
    view = replace(s.raster, forward=s.axes == "heading")
    mode = MODES["depth25d"]
    model, _, _ = load_model(model_path(Path("models"), "drives", mode.source))
    net = inference_network(model, sparse_input=True)
    index = load_index(Path("data/features/drives_depth25d.npz"),
                       IndexSpec(p.localize.index, p.localize.hnsw_m, p.localize.hnsw_ef_construction,
                                 p.localize.hnsw_ef_search))
    turned_blocks = [b.turned for b in database_blocks(mode, p.localize, db.columns)]
    step = max(1, len(queries) // args.queries)
    rows = list(range(1, len(queries), step))[: args.queries]
    parts = {"depth image → beam-sampled 2.5D": [], "CNN features (sparse)": [], "K-NN": [],
             "filter update": [], "end to end": []}
    belief = np.full(n_states, 1.0 / n_states)
    for t in rows:
        depth = read_depth_png(raw / "query" / "depth" / f"{int(queries['frame'].iloc[t]):06d}.png")
        t0 = time.perf_counter()
        try:
            img = beam_sampled_depth_to_25d_image(depth, s.camera, s.axes, ground=s.ground, beams=s.beams,
                                                  noise=s.noise, raster=view, max_range_m=s.lidar_max_range_m,
                                                  tolerance_deg=s.beam_tolerance_deg)
        except NoBeamReturnError:
            img = np.zeros((224, 224, 3), np.uint8)
        t1 = time.perf_counter()
        feats = extract_features(model, img[None], p.localize.feature_layer, 1, net, sparse_input=True)
        t2 = time.perf_counter()
        dist, idx = query_index(index, feats)
        v, d = neighbour_views(dist, idx, len(db), turned_blocks)
        t3 = time.perf_counter()
        belief = motion_update(belief, views, float(forward[t]), spec)
        belief = belief * observation_likelihood(n_states, v[0], d[0], spec.temperature)
        belief /= belief.sum()
        estimate_view(belief, views, spec)
        t4 = time.perf_counter()
        for name, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0)):
            parts[name].append(dt)
    print(f"camera-only query end to end, {len(rows)} frames:")
    for name, times in parts.items():
        print(f"  {name:34s} {_pct(times)}")


if __name__ == "__main__":
    main()
