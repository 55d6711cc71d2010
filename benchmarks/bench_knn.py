"""Benchmark of the K-NN search against database size (prints figures; not a test).

Query time (one query at a time, one thread, p50/p95) and index memory for
database sizes 10³ … 10⁶, brute force (the exact reference) against the
KD-tree and the HNSW graph, side by side in one run, and the top-1 agreement
of each index with brute force. Features: the ``lidar`` mode's real
PCA-projected CNN features of the map drive (both views) where the city has
that many, synthetic beyond: more "streets" drawn as smooth random curves in
the same feature space, with the real features' principal spectrum, and
queries that lie between neighbouring frames as a query drive's do
(needs ``dvc repro train`` for the real features; ``--synthetic-only`` skips them).

    python benchmarks/bench_knn.py [--sizes 1000 10000 100000 1000000] [--queries 300]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from streetloc.place.knn import IndexSpec, build_index, query_index


def real_features(dims: int) -> np.ndarray | None:
    from pathlib import Path

    from streetloc.cnn.network import extract_features, inference_network, load_model
    from streetloc.config.params import load_params
    from streetloc.imaging.image_files import load_images, read_index

    model_file = Path("models/table1/drives_lidar25d.pt")
    if not model_file.is_file():
        return None
    p = load_params("params.yaml")
    db = read_index(Path("data/images"), "map")
    imgs = load_images(Path("data/images/map"), db, "lidar25d")
    model, _, _ = load_model(model_file)
    net = inference_network(model)
    feats = np.concatenate([extract_features(model, imgs, p.localize.feature_layer, 64, net),
                            extract_features(model, np.ascontiguousarray(imgs[:, ::-1, ::-1]),
                                             p.localize.feature_layer, 64, net)])
    from sklearn.decomposition import PCA

    return PCA(n_components=dims, random_state=0).fit_transform(feats).astype(np.float32)


def synthetic_features(n: int, dims: int, spectrum: np.ndarray, rng: np.random.Generator,
                       frames_per_street: int = 200) -> np.ndarray:
    """``n`` rows: streets of consecutive frames, each a smooth random curve (a sum of a few
    sinusoids per dimension) scaled by the real features' per-component spread."""
    streets = -(-n // frames_per_street)
    t = np.linspace(0.0, 1.0, frames_per_street, dtype=np.float32)
    out = np.empty((streets * frames_per_street, dims), np.float32)
    for s in range(streets):
        freq = rng.uniform(0.5, 3.0, (3, dims)).astype(np.float32)
        phase = rng.uniform(0, 2 * np.pi, (3, dims)).astype(np.float32)
        amp = rng.normal(0, 1, (3, dims)).astype(np.float32) / np.sqrt(3)
        curve = (amp[:, None, :] * np.sin(2 * np.pi * freq[:, None, :] * t[None, :, None]
                                           + phase[:, None, :])).sum(axis=0)
        out[s * frames_per_street:(s + 1) * frames_per_street] = curve * spectrum
    return out[:n]


def queries_between_frames(db: np.ndarray, q: int, rng: np.random.Generator) -> np.ndarray:
    """Queries half-way between neighbouring database rows, with the gap's size of noise."""
    i = rng.integers(0, len(db) - 1, q)
    mid = (db[i] + db[i + 1]) / 2
    gap = np.linalg.norm(db[i + 1] - db[i], axis=1, keepdims=True)
    return (mid + rng.normal(0, 1, mid.shape).astype(np.float32) * gap / np.sqrt(db.shape[1])
            ).astype(np.float32)


def index_bytes(index) -> int:
    nn = index.neighbours
    if hasattr(nn, "nbytes"):
        return nn.nbytes
    fit_x = nn._fit_X
    tree = getattr(nn, "_tree", None)
    extra = 0
    if tree is not None:
        data, idx, nodes, bounds = tree.get_arrays()
        extra = idx.nbytes + nodes.nbytes + bounds.nbytes
    return fit_x.nbytes + extra


def time_queries(index, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    times, top = [], []
    for row in queries:
        t0 = time.perf_counter()
        _, idx = query_index(index, row[None, :])
        times.append(time.perf_counter() - t0)
        top.append(idx[0, 0])
    return np.array(times) * 1000, np.array(top)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000, 1_000_000])
    ap.add_argument("--queries", type=int, default=300)
    ap.add_argument("--dims", type=int, default=128)
    ap.add_argument("--kinds", nargs="+", default=["brute", "kdtree", "hnsw"])
    ap.add_argument("--kdtree-max", type=int, default=100_000, help="largest size the KD-tree is timed at")
    ap.add_argument("--synthetic-only", action="store_true")
    ap.add_argument("--csv", default=None, help="also write the figures to this CSV file")
    ap.add_argument("--plot", default=None, help="also draw them into this PNG file")
    args = ap.parse_args()
    import faiss

    faiss.omp_set_num_threads(1)
    rng = np.random.default_rng(0)
    real = None if args.synthetic_only else real_features(args.dims)
    spectrum = (real.std(axis=0) if real is not None
                else (np.arange(1, args.dims + 1) ** -0.5).astype(np.float32))
    rows = []
    print(f"one query at a time, 1 thread, {args.queries} queries, {args.dims}-d features "
          f"({'real' if real is not None else 'no real'} features: {0 if real is None else len(real)} rows)")
    print(f"{'rows':>9s} {'source':>9s} {'index':>7s} {'build s':>8s} {'p50 ms':>8s} {'p95 ms':>8s} "
          f"{'MiB':>8s} {'top1 agree':>10s}")
    for n in args.sizes:
        if real is not None and n <= len(real):
            db, source = real[:n], "real"
        else:
            db = synthetic_features(n - (0 if real is None else len(real)), args.dims, spectrum, rng)
            db = db if real is None else np.concatenate([real, db])
            source = "synthetic" if real is None else "real+syn"
        q = queries_between_frames(db, args.queries, rng)
        ref_top = None
        for kind in args.kinds:
            if kind == "kdtree" and n > args.kdtree_max:
                continue
            t0 = time.perf_counter()
            index = build_index(db, 1, 0, spec=IndexSpec(kind=kind))
            build_s = time.perf_counter() - t0
            ms, top = time_queries(index, q)
            if kind == "brute":
                ref_top = top
            agree = float((top == ref_top).mean()) if ref_top is not None else float("nan")
            mib = index_bytes(index) / 2**20
            rows.append({"rows": n, "source": source, "index": kind, "build_s": build_s,
                         "p50_ms": float(np.percentile(ms, 50)), "p95_ms": float(np.percentile(ms, 95)),
                         "index_mib": mib, "top1_agreement": agree})
            r = rows[-1]
            print(f"{n:>9d} {source:>9s} {kind:>7s} {build_s:8.2f} {r['p50_ms']:8.3f} {r['p95_ms']:8.3f} "
                  f"{mib:8.1f} {agree:10.3f}", flush=True)
            del index
    print("goal: hnsw p50 <= 1 ms at 10^6 rows with top-1 agreement >= 0.99")
    if args.csv:
        import pandas as pd

        pd.DataFrame(rows).to_csv(args.csv, index=False, float_format="%.4f")
    if args.plot:
        plot(rows, args.plot)


def plot(rows: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_t, ax_m) = plt.subplots(1, 2, figsize=(10, 4))
    for kind in dict.fromkeys(r["index"] for r in rows):
        sub = [r for r in rows if r["index"] == kind]
        n = [r["rows"] for r in sub]
        ax_t.loglog(n, [r["p50_ms"] for r in sub], "o-", label=kind)
        ax_m.loglog(n, [r["index_mib"] for r in sub], "o-", label=kind)
    ax_t.axhline(1.0, color="grey", ls="--", lw=0.8)
    ax_t.set(xlabel="database rows", ylabel="one query, p50 (ms)", title="K-NN query time")
    ax_m.set(xlabel="database rows", ylabel="index memory (MiB)", title="K-NN index memory")
    for ax in (ax_t, ax_m):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
