"""Benchmark of the Table I CNN on the CPU under each set of kernels (prints figures; not a test).

Per configuration, in its own process (MKL reads its branch once): one training epoch of
256 random 224×224 images (batch 128, 2 threads) and the pool2 features of 128 images on
one thread, medians over ``--repeats`` runs taken in turn, and the weights' hash.
Configurations: ``pinned`` is what the pipeline runs (``streetloc.exact.exacttorch``: MKL's
COMPATIBLE branch, no oneDNN or NNPACK); ``avx2`` the same with MKL's AVX2 branch
(Intel CPUs only); ``free`` torch's defaults (oneDNN, MKL by CPU: other bits on other CPUs).
``*_filled``: the same with deterministic mode's fill of every new tensor's memory left on
(torch's default; the pipeline turns it off: ``cnn.set_deterministic``).

Then the feature paths side by side (pinned kernels, one thread, batch 16, ms per image,
medians over ``--repeats`` rounds that run the paths in turn): ``dense before`` (the
channels-last network in Table I's layer order, as extracted before), ``dense`` (today's
``extract_features``: contiguous memory, each ReLU after its pool) and ``sparse``
(``sparse_input=True``: conv1 over the non-zero pixels, conv2 over the positions they reach;
``sparse conv1``: the sparse path before, conv2 dense in torch), on synthetic LiDAR-like 2.5D
images (~8 % of the pixels: ring arcs, walls, blobs) and, where the pipeline has made them,
on 64 real ones (``data/images/query/lidar25d``); with the largest difference of the sparse
features from the dense ones.

Training loop (``--part train``): one epoch before and after the contiguous-memory, heap-kept
loop, side by side.

Memory (``--part micro``): one epoch of 256 LiDAR-like images (batch 128, 2 threads), the
whole mini-batch at once against ``train.micro_batch`` pieces (``streetloc.cnn.microbatch``),
with the images in memory or streamed from a scratch file (``train.stream_images``); per
configuration, in its own process, the median epoch time and the process's peak RSS
(``ru_maxrss``; the imports alone, measured first, are the floor).

    python benchmarks/bench_cnn.py [--repeats 3] [--part all|kernels|train|features|micro]
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

RUN = r"""
import hashlib, json, os, sys, time
import numpy as np
config = sys.argv[1]
import streetloc.cnn.network as cnn
from streetloc.cnn.network import TrainConfig, extract_features, train_cnn  # pins MKL, oneDNN and NNPACK off
from streetloc.exact.exacttorch import torch
if config.endswith("_filled"):  # as before: deterministic mode's NaN fill of every new tensor
    config = config.removesuffix("_filled")
    pipeline_deterministic = cnn.set_deterministic
    def filled_deterministic(seed, threads):
        pipeline_deterministic(seed, threads)
        torch.utils.deterministic.fill_uninitialized_memory = True
    cnn.set_deterministic = filled_deterministic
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

TRAIN_RUN = r"""
import hashlib, json, sys, time
sys.path.insert(0, sys.argv[2])
from bench_cnn import lidar_like_images
from streetloc.cnn.network import LocalizationCNN, TrainConfig, images_to_tensor, set_deterministic, train_cnn
from streetloc.exact.exacttorch import torch
from torch import nn
images = lidar_like_images(256)
labels = __import__("numpy").random.default_rng(0).integers(0, 4, 256)
t = time.perf_counter()
if sys.argv[1] == "now":
    model, _ = train_cnn(images, labels, 4, TrainConfig(1, 128, 3e-4, 0.9, 0, 2))
else:  # the loop as it was: channels-last memory, glibc's default mapped big blocks
    set_deterministic(0, 2)
    x, y = images_to_tensor(images), torch.from_numpy(labels)
    model = LocalizationCNN(4, x.mean(dim=0)).to(memory_format=torch.channels_last)
    opt = torch.optim.SGD(model.parameters(), lr=3e-4, momentum=0.9)
    order = torch.randperm(len(x), generator=torch.Generator().manual_seed(0))
    for start in range(0, len(x), 128):
        idx = order[start:start + 128]
        opt.zero_grad()
        batch = x[idx].contiguous(memory_format=torch.channels_last)
        nn.functional.cross_entropy(model(batch), y[idx]).backward()
        opt.step()
print(json.dumps({"train_s": time.perf_counter() - t}))
"""


MICRO_RUN = r"""
import json, resource, sys, tempfile, time
from pathlib import Path
sys.path.insert(0, sys.argv[3])
from bench_cnn import lidar_like_images
from streetloc.cnn.network import TrainConfig, train_cnn
from streetloc.cnn.training_images import ScratchFileImages
micro, stream = int(sys.argv[1]), sys.argv[2] == "stream"
floor = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
labels = __import__("numpy").random.default_rng(0).integers(0, 4, 256)
with tempfile.TemporaryDirectory() as tmp:
    if stream:  # written one image at a time, as train.stream_images does
        images = ScratchFileImages.write(Path(tmp) / "images.u8", iter(lidar_like_images(256)))
    else:
        images = lidar_like_images(256)
    t = time.perf_counter()
    train_cnn(images, labels, 4, TrainConfig(1, 128, 3e-4, 0.9, 0, 2, micro_batch=micro))
    train_s = time.perf_counter() - t
print(json.dumps({"train_s": train_s, "floor_mib": floor,
                  "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""
MICRO_CONFIGS = ((0, "memory"), (0, "stream"), (32, "stream"), (16, "stream"), (8, "stream"))


def bench_micro(repeats: int) -> None:
    """Epoch time and peak RSS: whole mini-batch against micro-batches, images in memory or
    streamed; configurations alternate, each in its own process; medians."""
    runs: dict[tuple, list[dict]] = {c: [] for c in MICRO_CONFIGS}
    for _ in range(repeats):
        for c in MICRO_CONFIGS:
            out = subprocess.run([sys.executable, "-c", MICRO_RUN, str(c[0]), c[1], str(ROOT / "benchmarks")],
                                 capture_output=True, text=True, check=True, cwd=ROOT)
            runs[c].append(json.loads(out.stdout.strip().splitlines()[-1]))
    base = statistics.median(r["train_s"] for r in runs[MICRO_CONFIGS[0]])
    print(f"{'micro_batch':>11s} {'images':>7s} {'epoch (s)':>10s} {'vs whole':>8s} {'peak RSS (MiB)':>15s}"
          f" {'imports (MiB)':>14s}")
    for c in MICRO_CONFIGS:
        t = statistics.median(r["train_s"] for r in runs[c])
        peak = statistics.median(r["peak_mib"] for r in runs[c])
        floor = statistics.median(r["floor_mib"] for r in runs[c])
        print(f"{c[0] or 'whole':>11} {c[1]:>7s} {t:10.2f} {t / base:8.2f} {peak:15.0f} {floor:14.0f}")


def bench_train(repeats: int) -> None:
    """One epoch (256 LiDAR-like images, batch 128, 2 threads, pinned kernels) in the training
    loop as it was (channels-last, mapped blocks) and as it is (contiguous, heap kept),
    alternating, each in its own process; medians."""
    runs: dict[str, list[float]] = {"before": [], "now": []}
    for _ in range(repeats):
        for c in runs:
            out = subprocess.run([sys.executable, "-c", TRAIN_RUN, c, str(ROOT / "benchmarks")],
                                 capture_output=True, text=True, check=True, cwd=ROOT)
            runs[c].append(json.loads(out.stdout.strip().splitlines()[-1])["train_s"])
    before, now = statistics.median(runs["before"]), statistics.median(runs["now"])
    print(f"training epoch: before {before:.2f} s, now {now:.2f} s (median of {repeats}), "
          f"{before / now:.2f}× faster")


CONFIGS = ("pinned", "pinned_filled", "avx2", "free", "free_filled")
BATCH = 16


def bench_kernels(repeats: int) -> None:
    runs = {c: [] for c in CONFIGS}
    for _ in range(repeats):
        for c in CONFIGS:
            out = subprocess.run([sys.executable, "-c", RUN, c], capture_output=True, text=True, check=True,
                                 cwd=ROOT)
            runs[c].append(json.loads(out.stdout.strip().splitlines()[-1]))
    base = statistics.median(r["train_s"] for r in runs["pinned"])
    print(f"{'config':13s} {'train epoch (s)':>16s} {'vs pinned':>9s} {'features (ms/img)':>18s}  weights")
    for c in CONFIGS:
        train = statistics.median(r["train_s"] for r in runs[c])
        feats = statistics.median(r["features_ms"] for r in runs[c])
        print(f"{c:13s} {train:16.2f} {train / base:9.2f} {feats:18.2f}  {runs[c][0]['weights']}")


def lidar_like_images(n: int, seed: int = 0) -> np.ndarray:
    """Synthetic 2.5D images of scans, ~8 % of the pixels non-zero as in the pipeline's: ring arcs
    of the beams on the ground around the sensor, walls, blobs (cars, trees); 0 elsewhere."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:224, :224]
    out = np.zeros((n, 224, 224, 3), np.uint8)
    for img in out:
        cy, cx = rng.normal(112, 4, 2)
        r = np.hypot(yy - cy, xx - cx)
        occ = np.zeros((224, 224), bool)
        radius = 6.0
        while radius < 150:  # beam rings, further apart with range
            occ |= np.abs(r - radius) < 0.55
            radius *= rng.uniform(1.12, 1.2)
        occ &= rng.random((224, 224)) < 0.45
        for _ in range(3):  # walls: straight lines 1–2 px thick
            t = rng.uniform(0, np.pi)
            d = rng.uniform(30, 100)
            occ |= np.abs((yy - cy) * np.cos(t) + (xx - cx) * np.sin(t) - d) < rng.uniform(0.5, 1.0)
        for _ in range(5):
            by, bx = rng.integers(0, 224, 2)
            occ |= np.hypot(yy - by, xx - bx) < rng.uniform(3, 8)
        height = rng.integers(1, 256, (224, 224), dtype=np.uint8)
        count = rng.integers(1, 12, (224, 224), dtype=np.uint8)
        rng_ch = np.clip(r * 1.6, 1, 255).astype(np.uint8)
        img[occ] = np.stack([height, count, rng_ch], -1)[occ]
    return out


def real_lidar_images(limit: int = 64) -> np.ndarray | None:
    from streetloc.core.io import read_rgb_png

    files = sorted((ROOT / "data" / "images" / "query" / "lidar25d").glob("*.png"))[:limit]
    return np.stack([read_rgb_png(f) for f in files]) if files else None


def _dense_before(model) -> Callable[[np.ndarray], np.ndarray]:
    """The features as ``extract_features`` computed them before: the fused network in Table I's
    order (ReLU, then pool) on channels-last memory."""
    from torch import nn
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    from streetloc.cnn.network import images_to_tensor
    from streetloc.exact.exacttorch import torch

    f = copy.deepcopy(model.features).eval()
    net = nn.Sequential(fuse_conv_bn_eval(f[0], f[1]), f[2], f[3], fuse_conv_bn_eval(f[4], f[5]), f[6], f[7]
                        ).to(memory_format=torch.channels_last)

    @torch.inference_mode()
    def run(images: np.ndarray) -> np.ndarray:
        out = []
        for start in range(0, len(images), BATCH):
            x = (images_to_tensor(images[start:start + BATCH]) - model.mean_image).contiguous(
                memory_format=torch.channels_last)
            out.append(net(x).flatten(1).numpy())
        return np.concatenate(out)
    return run


def _sparse_conv1_only(sparse_net, model):
    """The sparse path as it was before conv2 was evaluated sparsely too: conv1 over the non-zero
    pixels, then conv2 (+ BN) → max-pool → ReLU densely in torch (ATen im2col + MKL GEMM)."""
    from streetloc.cnn.network import _fused_layers, _tail
    from streetloc.exact.exacttorch import torch

    tail = _tail(_fused_layers(model)[1])

    @torch.inference_mode()
    def run(images: np.ndarray) -> np.ndarray:
        out = []
        for start in range(0, len(images), BATCH):
            pool1 = sparse_net.pool1(images[start:start + BATCH])
            out.append(tail(torch.from_numpy(pool1).permute(0, 3, 1, 2).contiguous()).flatten(1).numpy())
        return np.concatenate(out)
    return run


def bench_features(repeats: int) -> None:
    from streetloc.cnn.network import TrainConfig, extract_features, inference_network, train_cnn
    from streetloc.exact.exacttorch import torch

    train = lidar_like_images(32, seed=1)
    model, _ = train_cnn(train, np.arange(32) % 4, 4, TrainConfig(1, 16, 0.01, 0.9, 0, 1))
    torch.set_num_threads(1)
    dense_net, sparse_net = inference_network(model), inference_network(model, sparse_input=True)
    paths = {
        "dense before": _dense_before(model),
        "dense": lambda x: extract_features(model, x, batch_size=BATCH, network=dense_net),
        "sparse conv1": _sparse_conv1_only(sparse_net, model),
        "sparse": lambda x: extract_features(model, x, batch_size=BATCH, network=sparse_net,
                                             sparse_input=True),
    }
    sets = {"synthetic": lidar_like_images(64, seed=2)}
    real = real_lidar_images()
    if real is not None:
        sets["real lidar25d"] = real
    else:
        print("(no data/images/query/lidar25d/*.png: synthetic images only)")
    print(f"\nfeatures, ms/img (1 thread, batch {BATCH}, median of {repeats})")
    print(f"{'images':14s} {'n':>3s} {'occupied':>8s} " + " ".join(f"{p:>12s}" for p in paths)
          + "  max|sparse-dense|  of max|dense|")
    for name, images in sets.items():
        times = {p: [] for p in paths}
        for _ in range(repeats):
            for p, fn in paths.items():
                t = time.perf_counter()
                fn(images)
                times[p].append((time.perf_counter() - t) * 1000 / len(images))
        dense, sparse = paths["dense"](images), paths["sparse"](images)
        occupied = (images != 0).any(-1).mean()
        print(f"{name:14s} {len(images):3d} {occupied:8.1%} "
              + " ".join(f"{statistics.median(times[p]):12.2f}" for p in paths)
              + f"  {np.abs(sparse - dense).max():17.2e}  {np.abs(dense).max():14.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--part", choices=("all", "kernels", "train", "features", "micro"), default="all")
    args = ap.parse_args()
    if args.part in ("all", "kernels"):
        bench_kernels(args.repeats)
    if args.part in ("all", "train"):
        bench_train(args.repeats)
    if args.part in ("all", "features"):
        bench_features(args.repeats)
    if args.part in ("all", "micro"):
        bench_micro(args.repeats)


if __name__ == "__main__":
    main()
