"""K-NN over features (paper II-D, eq. 8): the street by vote, the position by weighted mean."""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from streetloc.exact.exacttorch import torch

if TYPE_CHECKING:
    from sklearn.neighbors import NearestNeighbors

INDEX_KINDS = ("brute", "kdtree", "hnsw")
# Rows of float64 features multiplied at once: up to DENSE_ROWS in one product (as the
# pipeline's database always was), more in slabs of SLAB_ROWS, so that memory holds one
# slab, not a city's database (10⁴ views × 6272 × 8 bytes = 0.5 GB; docs/scale_and_memory.md).
DENSE_ROWS, SLAB_ROWS = 4096, 1024


def _rows_per_product(n: int) -> int:
    """Rows multiplied at once when ``n`` rows are: all of them, or slabs above DENSE_ROWS."""
    return max(n, 1) if n <= DENSE_ROWS else SLAB_ROWS
# Queries searched at a time by the brute index (their rows' products do not depend on how
# many come together at 128 projected dimensions: tests/test_memory.py).
QUERY_ROWS = 256


@dataclass(frozen=True)
class IndexSpec:
    """How the database is searched.

    ``brute``: exact Euclidean search over every row (the reference);
    ``kdtree``: scikit-learn's KD-tree, exact as well, fast only where the
    (projected) features are low-dimensional; ``hnsw``: Faiss' hierarchical
    navigable small-world graph (Malkov & Yashunin 2018), approximate,
    sub-millisecond at 10⁶ rows. ``m`` is the graph degree, ``ef_construction``
    and ``ef_search`` the candidate-list lengths while building and searching.
    """

    kind: str = "brute"
    m: int = 32
    ef_construction: int = 80
    ef_search: int = 64


class _BruteIndex:
    """Exact Euclidean search over every row (eq. 8).

    Squared distances ‖q‖² + ‖d‖² − 2·q·d in float64, the products by torch's MKL
    GEMM pinned to one code branch (``streetloc.exact.exacttorch``): scikit-learn's brute
    search multiplies with numpy's OpenBLAS, whose kernel, and so whose bits, depend on
    the CPU. Ties go to the lower row (stable sort)."""

    def __init__(self, data: np.ndarray, k: int) -> None:
        self.k = k
        rows = np.asarray(data, dtype=np.float64)
        self.rows, self.sq = torch.tensor(rows), (rows * rows).sum(axis=1)

    def kneighbors(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q_all = np.asarray(queries, dtype=np.float64)
        dist_out = np.empty((len(q_all), self.k), np.float32)
        idx_out = np.empty((len(q_all), self.k), np.int64)
        for start in range(0, len(q_all), QUERY_ROWS):  # queries × rows distances, a block at a time
            q = q_all[start:start + QUERY_ROWS]
            cross = (torch.tensor(q) @ self.rows.T).numpy()
            d2 = (q * q).sum(axis=1)[:, None] + self.sq[None, :] - 2.0 * cross
            if self.k == 1:  # the first minimum: what the stable sort puts first, without sorting
                idx = np.argmin(d2, axis=1)[:, None]
            else:
                idx = np.argsort(d2, axis=1, kind="stable")[:, :self.k]
            dist_out[start:start + len(q)] = np.sqrt(np.maximum(np.take_along_axis(d2, idx, axis=1), 0.0))
            idx_out[start:start + len(q)] = idx
        return dist_out, idx_out


class _HnswIndex:
    """Faiss HNSW behind scikit-learn's ``kneighbors`` signature (Euclidean distances)."""

    def __init__(self, data: np.ndarray, k: int, spec: IndexSpec) -> None:
        # Faiss loads an AVX2, AVX-512 or generic build by CPU; pinning the AVX2 one gives
        # the same distances, and so the same graph, everywhere.
        os.environ.setdefault("FAISS_OPT_LEVEL", "avx2")
        import faiss

        self.k = k
        self.index = faiss.IndexHNSWFlat(data.shape[1], spec.m)
        self.index.hnsw.efConstruction = spec.ef_construction
        self.index.hnsw.efSearch = max(spec.ef_search, k)
        # One thread while the graph is built: the insertion order, and so the graph, is fixed.
        threads = faiss.omp_get_max_threads()
        faiss.omp_set_num_threads(1)
        try:
            self.index.add(np.ascontiguousarray(data, dtype=np.float32))
        finally:
            faiss.omp_set_num_threads(threads)

    def kneighbors(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d2, idx = self.index.search(np.ascontiguousarray(queries, dtype=np.float32), self.k)
        return np.sqrt(np.maximum(d2, 0.0)), idx.astype(np.int64)

    @property
    def nbytes(self) -> int:
        import faiss

        return int(faiss.serialize_index(self.index).nbytes)


@dataclass(frozen=True)
class Projection:
    """Features onto their leading principal components (:func:`fit_projection`),
    kept as plain arrays so that an index can be saved and rebuilt exactly."""

    mean: np.ndarray  # (d,)
    components: np.ndarray  # (c, d)

    @cached_property
    def _components_t(self) -> torch.Tensor:
        """The components as the float64 tensor the products read (made once: a 6272 × 128
        copy per call was most of a single query's search)."""
        return torch.tensor(self.components.astype(np.float64)).T

    def transform(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        out = np.empty((len(x), self.components.shape[0]), np.float32)
        mean = self.mean.astype(np.float64)
        step = _rows_per_product(len(x))
        for start in range(0, len(x), step):
            centred = np.array(x[start:start + step], dtype=np.float64)  # a copy: centred in place
            centred -= mean
            out[start:start + len(centred)] = (torch.from_numpy(centred) @ self._components_t).numpy()
            del centred
        return out


class _CentredSlabs:
    """The rows minus their mean as float64: one tensor, made once, up to ``DENSE_ROWS``
    rows; above, slabs of ``SLAB_ROWS`` made again for every product, each product's sum
    over the rows taken slab by slab in order."""

    def __init__(self, data: np.ndarray) -> None:
        self.data, n = data, len(data)
        self.step = _rows_per_product(n)
        self.starts = list(range(0, n, self.step))
        total = None
        for start in self.starts:
            part = np.asarray(data[start:start + self.step], np.float64).sum(axis=0)
            total = part if total is None else total + part
        self.mean = total / n  # one slab: x.mean(axis=0), bit for bit
        self._kept = self._make(0) if len(self.starts) == 1 else None

    def _make(self, start: int) -> torch.Tensor:
        slab = np.array(self.data[start:start + self.step], dtype=np.float64)
        slab -= self.mean
        return torch.from_numpy(slab)

    def _product(self, fn, concatenate: bool) -> torch.Tensor:
        total, parts = None, []
        for start in self.starts:
            slab = self._kept if self._kept is not None else self._make(start)
            part = fn(slice(start, start + self.step), slab)
            del slab  # before the next slab is made: one in memory at a time
            if concatenate:
                parts.append(part)
            else:
                total = part if total is None else total + part
        return torch.cat(parts) if concatenate else total

    def times(self, m: torch.Tensor) -> torch.Tensor:
        """A @ m, A the centred rows."""
        return self._product(lambda rows, slab: slab @ m, concatenate=True)

    def transposed_times(self, m: torch.Tensor) -> torch.Tensor:
        """Aᵀ @ m."""
        return self._product(lambda rows, slab: slab.T @ m[rows], concatenate=False)

    def times_transposed(self, q: torch.Tensor) -> torch.Tensor:
        """qᵀ @ A."""
        return self._product(lambda rows, slab: q[rows].T @ slab, concatenate=False)


def fit_projection(data: np.ndarray, dims: int, seed: int, power_iterations: int = 7,
                   oversamples: int = 10) -> Projection:
    """The leading ``dims`` principal components of the rows, by randomized SVD (Halko,
    Martinsson & Tropp 2011, Alg. 4.4 with QR re-orthonormalisation; scikit-learn's
    ``PCA(svd_solver="randomized")`` with its defaults of 10 oversamples and 7 power
    iterations). Done here in float64 torch (MKL pinned, ``streetloc.exact.exacttorch``)
    rather than by scikit-learn, whose products go to numpy's CPU-dependent OpenBLAS.
    Signs as scikit-learn's ``svd_flip``: each component's largest entry is positive.
    Over more than ``DENSE_ROWS`` rows the products run slab by slab (memory: one float64
    slab, not all rows), their sums over the rows in slab order."""
    a = _CentredSlabs(np.asarray(data))
    mean = a.mean
    omega = np.random.default_rng(seed).standard_normal((data.shape[1], dims + oversamples))
    q, _ = torch.linalg.qr(a.times(torch.tensor(omega)))
    for _ in range(power_iterations):
        q, _ = torch.linalg.qr(a.transposed_times(q))
        q, _ = torch.linalg.qr(a.times(q))
    _, _, vt = torch.linalg.svd(a.times_transposed(q), full_matrices=False)
    components = vt[:dims].numpy()
    rows = np.arange(dims)
    signs = np.sign(components[rows, np.abs(components).argmax(axis=1)])
    components = components * np.where(signs == 0, 1.0, signs)[:, None]
    return Projection(mean.astype(np.float32), components.astype(np.float32))


@dataclass(frozen=True)
class FeatureIndex:
    projection: Projection | None
    neighbours: NearestNeighbors | _BruteIndex | _HnswIndex
    data: np.ndarray  # the (projected) database rows the search runs over
    k: int


def build_index(database: np.ndarray, k: int, pca_dims: int = 0, seed: int = 0,
                spec: IndexSpec = IndexSpec()) -> FeatureIndex:
    """A Euclidean (eq. 8) k-NN index over the database rows, built once.

    With ``pca_dims`` > 0 the rows are first projected onto their leading
    principal components (fitted on the database): a single query then reads
    a few hundred numbers per database row instead of 6272, which is what
    makes it fast (the search is memory-bound). ``spec`` chooses the search
    structure over the projected rows.
    """
    data = np.asarray(database, dtype=np.float32)
    projection = None
    if 0 < pca_dims < min(data.shape):
        projection = fit_projection(data, pca_dims, seed)
        data = projection.transform(data)
    return index_over(data, projection, k, spec)


def index_over(data: np.ndarray, projection: Projection | None, k: int, spec: IndexSpec) -> FeatureIndex:
    """The search structure over already projected rows."""
    if spec.kind not in INDEX_KINDS:
        raise ValueError(f"unknown index {spec.kind!r}; allowed: {', '.join(INDEX_KINDS)}")
    data = np.ascontiguousarray(data, dtype=np.float32)
    k = min(k, len(data))
    if spec.kind == "hnsw":
        return FeatureIndex(projection, _HnswIndex(data, k, spec), data, k)
    if spec.kind == "brute":
        return FeatureIndex(projection, _BruteIndex(data, k), data, k)
    from sklearn.neighbors import NearestNeighbors  # here: 90 MB of imports the other kinds do without

    nn = NearestNeighbors(n_neighbors=k, algorithm="kd_tree", metric="euclidean")
    return FeatureIndex(projection, nn.fit(data), data, k)


def save_index(index: FeatureIndex, path: Path) -> None:
    """The index's arrays as ``.npz`` (the search structure is rebuilt on load)."""
    from streetloc.core.io import atomic_write_npz

    arrays = {"data": index.data, "k": np.array(index.k)}
    if index.projection is not None:
        arrays.update(mean=index.projection.mean, components=index.projection.components)
    atomic_write_npz(path, **arrays)


def load_index(path: Path, spec: IndexSpec) -> FeatureIndex:
    """An index saved by :func:`save_index`; ``InputError`` names an unreadable file."""
    from streetloc.core.io import InputError, read_npz

    z = read_npz(path, "feature index")
    if not {"data", "k"} <= set(z):
        raise InputError(f"{path}: missing or corrupt feature index (no 'data' or 'k' array)")
    projection = Projection(z["mean"], z["components"]) if "mean" in z else None
    return index_over(z["data"], projection, int(z["k"]), spec)


def query_index(index: FeatureIndex, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distances, indices), each (q, k), of the queries' nearest database rows."""
    q = np.asarray(queries, dtype=np.float32)
    if index.projection is not None:
        q = index.projection.transform(q)
    return index.neighbours.kneighbors(q)


def knn_search(database: np.ndarray, queries: np.ndarray, k: int, pca_dims: int = 0,
               seed: int = 0, spec: IndexSpec = IndexSpec()) -> tuple[np.ndarray, np.ndarray]:
    """Build the index and query it in one go."""
    return query_index(build_index(database, k, pca_dims, seed, spec), queries)
