"""Benchmark of one query per mode (prints figures; not a test).

Latency of features + K-NN for a single query image against the full map
database, one torch and BLAS thread, p50 and p95 over ``--queries`` queries
(needs ``dvc repro train``):

    python benchmarks/bench_localize.py [--queries 200]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from streetloc.cnn import extract_features, inference_network, load_model  # noqa: E402
from streetloc.knn import build_index, query_index, vote_and_position  # noqa: E402
from streetloc.localize import MODES  # noqa: E402
from streetloc.params import load_params  # noqa: E402
from streetloc.train import load_images, model_path, read_index  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--queries", type=int, default=200)
    args = ap.parse_args()
    p = load_params(args.params)
    torch.set_num_threads(1)
    images_dir, models_dir = Path("data/images"), Path("models")
    db, queries = read_index(images_dir, "map"), read_index(images_dir, "query")
    step = max(1, len(queries) // args.queries)
    q_rows = queries.iloc[::step][: args.queries]
    classes = np.unique(db["street"])
    print(f"one query: features + K-NN (k={p.localize.k}), 1 thread, {len(q_rows)} queries, "
          f"database {len(db)} frames (x2 with turned views where the mode has them)")
    for name, mode in MODES.items():
        times = []
        if mode.source is None:
            index = build_index(db[["x", "y"]].to_numpy(), p.localize.k)
            q_feats = q_rows[["x", "y"]].to_numpy()
            for i in range(len(q_rows)):
                t0 = time.perf_counter()
                d, idx = query_index(index, q_feats[i:i + 1])
                vote_and_position(d, idx, db["street"].to_numpy(), db[["x", "y"]].to_numpy(), classes)
                times.append(time.perf_counter() - t0)
        else:
            model, _, _ = load_model(model_path(models_dir, "drives", mode.source))
            db_imgs = load_images(images_dir, "map", db, mode.database)
            db_feats = extract_features(model, db_imgs, p.localize.feature_layer)
            if p.localize.rotate_database and mode.database_back is not None:
                db_feats = np.concatenate([db_feats, db_feats])  # same size as the turned database
            streets = np.tile(db["street"].to_numpy(), len(db_feats) // len(db))
            xy = np.tile(db[["x", "y"]].to_numpy(), (len(db_feats) // len(db), 1))
            q_imgs = load_images(images_dir, "query", q_rows, mode.query)
            index = build_index(db_feats, p.localize.k, p.localize.pca_dims)
            net = inference_network(model)
            for i in range(len(q_rows)):
                t0 = time.perf_counter()
                f = extract_features(model, q_imgs[i:i + 1], p.localize.feature_layer, network=net)
                d, idx = query_index(index, f)
                vote_and_position(d, idx, streets, xy, classes)
                times.append(time.perf_counter() - t0)
        ms = np.array(times) * 1000
        print(f"  {name:<9s} p50 {np.percentile(ms, 50):7.2f} ms   p95 {np.percentile(ms, 95):7.2f} ms")
    print("  goal: p50 <= 5 ms")


if __name__ == "__main__":
    main()
