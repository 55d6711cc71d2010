"""Benchmark of the retrieval descriptor's training against the Table I CNN's (prints figures;
not a test).

On the map drive's LiDAR 2.5D images of ``data/images`` (needs ``dvc repro images``), taking
turns: one Table I CNN trained with the ``train`` params (street labels), then the
``retrieval`` descriptor with the ``retrieval`` params, ``--repeats`` times each, each in a
fresh child process so that peak memory is its own. Prints the median wall seconds of each, the
seconds per epoch and per anchor (retrieval) or image (Table I), their ratio, and the peak RSS
of each child:

    python benchmarks/bench_retrieval.py [--repeats 2] [--frames N]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path


def _child(kind: str, params: str, frames: int | None) -> None:
    import numpy as np
    import pandas as pd

    from streetloc.cnn.network import TrainConfig, train_cnn
    from streetloc.cnn.retrieval import train_place_descriptor
    from streetloc.config.params import load_params
    from streetloc.core.protocols import labels_for
    from streetloc.imaging.image_files import load_images
    from streetloc.pipeline.train_retrieval import retrieval_config

    p = load_params(params)
    db = pd.read_csv("data/images/map/index.csv")
    if frames:
        db = db.iloc[:frames]
    images = load_images(Path("data/images/map"), db, "lidar25d")
    t0 = time.perf_counter()
    if kind == "table1":
        t = p.train
        labels = labels_for(db, t.labels, t.place_m)
        classes = sorted(set(labels))
        cfg = TrainConfig(t.epochs, t.batch_size, t.learning_rate, t.momentum, t.seed, t.threads,
                          t.micro_batch)
        _, curve = train_cnn(images, np.searchsorted(classes, labels), len(classes), cfg)
        epochs = t.epochs
    else:
        cfg = retrieval_config(p.retrieval, p.train.threads)
        _, curve = train_place_descriptor(images, db[["x", "y"]].to_numpy(), cfg)
        epochs = p.retrieval.epochs
    wall = time.perf_counter() - t0
    rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"kind": kind, "wall_s": wall, "epochs": epochs, "frames": len(db),
                      "iterations": len(curve), "rss_mib": rss_mib}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--frames", type=int, default=None, help="the first N map frames only")
    ap.add_argument("--child", choices=("table1", "retrieval"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.child, args.params, args.frames)
        return
    runs: dict[str, list[dict]] = {"table1": [], "retrieval": []}
    for _ in range(args.repeats):
        for kind in runs:  # taking turns
            cmd = [sys.executable, __file__, "--child", kind, "--params", args.params]
            if args.frames:
                cmd += ["--frames", str(args.frames)]
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            runs[kind].append(json.loads(out.strip().splitlines()[-1]))
    med = {k: statistics.median(r["wall_s"] for r in v) for k, v in runs.items()}
    for kind, rs in runs.items():
        r = rs[0]
        print(f"{kind:9s}: {med[kind]:6.1f} s median of {len(rs)} ({r['epochs']} epochs, "
              f"{r['frames']} frames, {r['iterations']} iterations; "
              f"{med[kind] / r['epochs']:.1f} s per epoch, "
              f"{1000 * med[kind] / (r['epochs'] * r['frames']):.1f} ms per frame and epoch); "
              f"peak RSS {max(x['rss_mib'] for x in rs):.0f} MiB")
    print(f"retrieval / Table I: {med['retrieval'] / med['table1']:.2f}")


if __name__ == "__main__":
    main()
