"""Benchmark of reading KITTI odometry scans (prints figures; not a test).

A sequence of ``--scans`` synthetic scans of ``--points`` points each (float32 x y z
reflectance, as an HDL-64E's ~120,000 points a sweep) is written to a temporary directory,
then read back through :func:`streetloc.datasets.kitti.read_kitti_sequence` and
:func:`read_velodyne_bin` with one and with two threads, side by side; medians of
``--repeats`` runs, the files in the page cache (the first, cold read is reported apart).

    python benchmarks/bench_kitti.py [--scans 1000] [--points 120000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from streetloc.datasets.kitti import read_kitti_sequence, read_velodyne_bin


def write_sequence(root: Path, scans: int, points: int) -> None:
    rng = np.random.default_rng(0)
    (root / "velodyne").mkdir(parents=True)
    block = rng.uniform(-60, 60, (points, 4)).astype(np.float32)
    for i in range(scans):
        block[:, 3] = np.float32(i / scans)
        (root / "velodyne" / f"{i:06d}.bin").write_bytes(block.tobytes())
    (root / "times.txt").write_text("".join(f"{0.1 * i:.6f}\n" for i in range(scans)))
    (root / "calib.txt").write_text("Tr: 0 -1 0 0 0 0 -1 0 1 0 0 0\n")


def read_all(root: Path, threads: int) -> int:
    seq = read_kitti_sequence(root)
    with ThreadPoolExecutor(threads) as pool:
        return sum(len(p) for p, _ in pool.map(read_velodyne_bin, seq.scans))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scans", type=int, default=1000)
    ap.add_argument("--points", type=int, default=120_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="streetloc-kitti-") as work:
        root = Path(work) / "00"
        t0 = time.perf_counter()
        write_sequence(root, args.scans, args.points)
        print(f"wrote {args.scans} scans × {args.points} points in {time.perf_counter() - t0:.1f} s")
        t0 = time.perf_counter()
        n = read_all(root, 2)
        print(f"first read (2 threads): {time.perf_counter() - t0:.2f} s, {n} points")
        times: dict[int, list[float]] = {1: [], 2: []}
        for _ in range(args.repeats):
            for threads in (1, 2):
                t0 = time.perf_counter()
                read_all(root, threads)
                times[threads].append(time.perf_counter() - t0)
        m1, m2 = statistics.median(times[1]), statistics.median(times[2])
        print(f"read {args.scans} scans: 1 thread {m1:.2f} s, 2 threads {m2:.2f} s (median of "
              f"{args.repeats}; ratio {m1 / m2:.2f}); {args.scans / m2:.0f} scans/s")


if __name__ == "__main__":
    main()
