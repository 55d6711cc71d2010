"""Benchmark of the Table I CNN on the CPU under each set of kernels (prints figures; not a test).

Per configuration, in its own process (MKL reads its branch once): one training epoch of
256 random 224×224 images (batch 128, 2 threads) and the pool2 features of 128 images on
one thread, medians over ``--repeats`` runs taken in turn, and the weights' hash.
Configurations: ``pinned`` is what the pipeline runs (``streetloc.exacttorch``: MKL's
COMPATIBLE branch, no oneDNN or NNPACK); ``avx2`` the same with MKL's AVX2 branch
(Intel CPUs only); ``free`` torch's defaults (oneDNN, MKL by CPU: other bits on other CPUs).

    python benchmarks/bench_cnn.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

RUN = r"""
import hashlib, json, os, sys, time
import numpy as np
config = sys.argv[1]
from streetloc.cnn import TrainConfig, extract_features, train_cnn  # pins MKL, oneDNN and NNPACK off
from streetloc.exacttorch import torch
# MKL reads MKL_CBWR at its first call, which has not happened yet: undo or change the pin.
if config == "avx2":
    os.environ["MKL_CBWR"] = "AVX2,STRICT"
elif config == "free":
    del os.environ["MKL_CBWR"]
    torch.backends.mkldnn.enabled = True
    torch.backends.nnpack.set_flags(True)
rng = np.random.default_rng(0)
images, labels = rng.integers(0, 256, (256, 224, 224, 3), dtype=np.uint8), rng.integers(0, 4, 256)
t = time.perf_counter()
model, _ = train_cnn(images, labels, 4, TrainConfig(1, 128, 3e-4, 0.9, 0, 2))
train_s = time.perf_counter() - t
torch.set_num_threads(1)
t = time.perf_counter()
extract_features(model, images[:128], batch_size=16)
features_ms = (time.perf_counter() - t) * 1000 / 128
digest = hashlib.md5(b"".join(v.numpy().tobytes() for v in model.state_dict().values())).hexdigest()[:12]
print(json.dumps({"train_s": train_s, "features_ms": features_ms, "weights": digest}))
"""

CONFIGS = ("pinned", "avx2", "free")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    runs = {c: [] for c in CONFIGS}
    for _ in range(args.repeats):
        for c in CONFIGS:
            out = subprocess.run([sys.executable, "-c", RUN, c], capture_output=True, text=True, check=True)
            runs[c].append(json.loads(out.stdout.strip().splitlines()[-1]))
    base = statistics.median(r["train_s"] for r in runs["pinned"])
    print(f"{'config':8s} {'train epoch (s)':>16s} {'vs pinned':>9s} {'features (ms/img)':>18s}  weights")
    for c in CONFIGS:
        train = statistics.median(r["train_s"] for r in runs[c])
        feats = statistics.median(r["features_ms"] for r in runs[c])
        print(f"{c:8s} {train:16.2f} {train / base:9.2f} {feats:18.2f}  {runs[c][0]['weights']}")


if __name__ == "__main__":
    main()
