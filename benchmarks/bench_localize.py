"""Benchmark of one query per mode (prints figures; not a test).

Latency of one query against the full map database, every mode side by side
in one run (CNN features + K-NN, raw pixels + K-NN, Scan Context descriptor +
ring-key search + column shifts, the LiDAR modes plus ICP, and ``lidar_retrieval_rerank``
with its first 5 distinct candidates registered), one torch and
BLAS thread, p50 and p95 over ``--queries`` queries; then the `lidar` and `scancontext`
queries and the ``lidar_retrieval`` ones again, taking turns query by query (needs
``dvc repro train train_retrieval``):

    python benchmarks/bench_localize.py [--queries 200]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from streetloc.cnn.network import extract_features, inference_network, load_model
from streetloc.cnn.retrieval import embed_descriptors, load_descriptor
from streetloc.config.params import load_params
from streetloc.core.io import read_pcd
from streetloc.icp.registration import icp_relative_pose, icp_target, yaw_matrix
from streetloc.imaging.image_files import load_images, read_index
from streetloc.place.knn import build_index, query_index
from streetloc.place.localizer import database_blocks, is_sparse_kind, mode_model_path
from streetloc.place.matches import vote_and_position
from streetloc.place.modes import MODES, PIXELS_SIZE
from streetloc.place.scancontext import ScanContextIndex, ScanContextSpec, scan_context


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
    map_targets: dict = {}
    icp_only: list = []
    print(f"one query: features + K-NN (k={p.localize.k}), 1 thread, {len(q_rows)} queries, "
          f"database {len(db)} frames (times the turned and thinned views where the mode has them)")
    sensors = json.loads((Path("data/raw/map") / "sensors.json").read_text())
    height = sensors["base_height_m"] + sensors["lidar"]["mount_xyz_base"][2]
    sc_spec = ScanContextSpec(max_radius_m=sensors["lidar"]["max_range_m"])
    q_scans = [read_pcd(Path(f"data/raw/query/lidar/{int(f):06d}.pcd")) for f in q_rows["frame"]]
    sc_query = None
    turns: dict = {}  # the LiDAR modes timed again beside Scan Context: their query's parts
    for name, mode in MODES.items():
        times = []
        if mode.kind == "oracle":
            index = build_index(db[["x", "y"]].to_numpy(), p.localize.k)
            q_feats = q_rows[["x", "y"]].to_numpy()
            for i in range(len(q_rows)):
                t0 = time.perf_counter()
                d, idx = query_index(index, q_feats[i:i + 1])
                vote_and_position(d, idx, db["street"].to_numpy(), db[["x", "y"]].to_numpy(), classes)
                times.append(time.perf_counter() - t0)
        elif mode.kind == "scancontext":
            db_scans = [read_pcd(Path(f"data/raw/map/lidar/{int(f):06d}.pcd")) for f in db["frame"]]
            sc_index = ScanContextIndex(np.stack([scan_context(pts, height, sc_spec) for pts in db_scans]),
                                        sc_spec)
            sc_query = sc_index
            for pts in q_scans:
                t0 = time.perf_counter()
                sc_index.query(scan_context(pts, height, sc_spec))
                times.append(time.perf_counter() - t0)
        elif mode.kind == "icp" and mode.cloud == "lidar":
            index, embed, q_imgs, _, _, db_feats, pca_dims = turns[mode.refines]  # timed above
            if mode.rerank:  # its first candidates: a deeper search of the same database (not timed)
                index = build_index(db_feats, 4 * mode.rerank, pca_dims)
            for i, pts in enumerate(q_scans):
                t0 = time.perf_counter()
                _, idx = query_index(index, embed(q_imgs[i:i + 1]))
                views = list(dict.fromkeys((int(r) % len(db), (int(r) // len(db)) % 2 == 1) for r in idx[0]))
                t_target = 0.0  # the map's ICP targets are made once by the localize stage: not timed
                for top, turned in views[:max(1, mode.rerank)]:  # blocks: view, turned view, ...
                    t_made = time.perf_counter()
                    if top not in map_targets:
                        map_targets[top] = icp_target(read_pcd(
                            Path(f"data/raw/map/lidar/{int(db['frame'].iloc[top]):06d}.pcd")))
                    t_target += time.perf_counter() - t_made
                    t1 = time.perf_counter()
                    icp_relative_pose(pts, map_targets[top], yaw_matrix(np.pi if turned else 0.0))
                    if not mode.rerank:
                        icp_only.append(time.perf_counter() - t1)
                times.append(time.perf_counter() - t0 - t_target)
        elif mode.kind == "icp":
            continue  # depth25d_icp: see benchmarks/bench_track.py for the camera-only query
        else:
            db_imgs = load_images(images_dir / "map", db, mode.database)
            q_imgs = load_images(images_dir / "query", q_rows, mode.query)
            if mode.kind == "pixels":
                net = model = None

                def embed(imgs):
                    return np.stack([cv2.resize(im, (PIXELS_SIZE, PIXELS_SIZE), interpolation=cv2.INTER_AREA)
                                     for im in imgs]).reshape(len(imgs), -1).astype(np.float32)
            elif mode.kind == "retrieval":
                model, _, _ = load_descriptor(mode_model_path(models_dir, "drives", mode))
                sparse = is_sparse_kind(mode.query)
                net = inference_network(model, sparse_input=sparse)

                def embed(imgs, model=model, net=net, sparse=sparse):
                    return embed_descriptors(model, imgs, network=net, sparse_input=sparse)
            else:
                model, _, _ = load_model(mode_model_path(models_dir, "drives", mode))
                sparse = is_sparse_kind(mode.query)  # as localize embeds the queries
                net = inference_network(model, sparse_input=sparse)

                def embed(imgs, model=model, net=net, sparse=sparse):
                    return extract_features(model, imgs, p.localize.feature_layer, network=net,
                                            sparse_input=sparse)
            db_feats = embed(db_imgs)
            # As many rows as the mode's database (turned and thinned views included).
            db_feats = np.concatenate([db_feats] * len(database_blocks(mode, p.localize, db.columns)))
            reps = len(db_feats) // len(db)
            streets = np.tile(db["street"].to_numpy(), reps)
            xy = np.tile(db[["x", "y"]].to_numpy(), (reps, 1))
            pca_dims = 0 if mode.kind == "retrieval" else p.localize.pca_dims  # as localize builds it
            index = build_index(db_feats, p.localize.k, pca_dims)
            if name in ("lidar", "lidar_retrieval"):
                turns[name] = (index, embed, q_imgs, streets, xy, db_feats, pca_dims)
            for i in range(len(q_rows)):
                t0 = time.perf_counter()
                f = embed(q_imgs[i:i + 1])
                d, idx = query_index(index, f)
                vote_and_position(d, idx, streets, xy, classes)
                times.append(time.perf_counter() - t0)
        ms = np.array(times) * 1000
        print(f"  {name:<9s} p50 {np.percentile(ms, 50):7.2f} ms   p95 {np.percentile(ms, 95):7.2f} ms")
    print(f"  (lidar_icp: ICP alone p50 {np.percentile(np.array(icp_only) * 1000, 50):.2f} ms)")
    print("  goal: p50 <= 5 ms")
    if turns and sc_query is not None:
        # The CNN queries against Scan Context's, taking turns query by query (drift in the
        # machine's speed then falls on all alike), three rounds.
        pair: dict[str, list[float]] = {name: [] for name in [*turns, "scancontext"]}
        for _ in range(3):
            for i, pts in enumerate(q_scans):
                for name, (index, embed, q_imgs, streets, xy, _, _) in turns.items():
                    t0 = time.perf_counter()
                    d, idx = query_index(index, embed(q_imgs[i:i + 1]))
                    vote_and_position(d, idx, streets, xy, classes)
                    pair[name].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                sc_query.query(scan_context(pts, height, sc_spec))
                pair["scancontext"].append(time.perf_counter() - t0)
        med = {k: float(np.median(v)) * 1000 for k, v in pair.items()}
        sc = med.pop("scancontext")
        print(f"  taking turns, {len(pair['scancontext'])} queries each: scancontext p50 {sc:.2f} ms; "
              + "; ".join(f"{k} p50 {v:.2f} ms, {k} / scancontext {v / sc:.2f}" for k, v in med.items())
              + " (goal <= 1)")

if __name__ == "__main__":
    main()
