"""K-NN over features (paper II-D, eq. 8): the street by vote, the position by weighted mean."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sklearn.decomposition import PCA
from sklearn.neighbors import NearestNeighbors

INDEX_KINDS = ("brute", "kdtree", "hnsw")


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


class _HnswIndex:
    """Faiss HNSW behind scikit-learn's ``kneighbors`` signature (Euclidean distances)."""

    def __init__(self, data: np.ndarray, k: int, spec: IndexSpec) -> None:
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
    """Features onto their leading principal components (fitted by scikit-learn's PCA),
    kept as plain arrays so that an index can be saved and rebuilt exactly."""

    mean: np.ndarray  # (d,)
    components: np.ndarray  # (c, d)

    def transform(self, x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, np.float32) - self.mean) @ self.components.T).astype(np.float32)


@dataclass(frozen=True)
class FeatureIndex:
    projection: Projection | None
    neighbours: NearestNeighbors | _HnswIndex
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
        pca = PCA(n_components=pca_dims, svd_solver="randomized", random_state=seed).fit(data)
        projection = Projection(pca.mean_.astype(np.float32), pca.components_.astype(np.float32))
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
    algorithm = "brute" if spec.kind == "brute" else "kd_tree"
    nn = NearestNeighbors(n_neighbors=k, algorithm=algorithm, metric="euclidean")
    return FeatureIndex(projection, nn.fit(data), data, k)


def save_index(index: FeatureIndex, path: Path) -> None:
    """The index's arrays as ``.npz`` (the search structure is rebuilt on load)."""
    from streetloc.io import atomic_write_npz

    arrays = {"data": index.data, "k": np.array(index.k)}
    if index.projection is not None:
        arrays.update(mean=index.projection.mean, components=index.projection.components)
    atomic_write_npz(path, **arrays)


def load_index(path: Path, spec: IndexSpec) -> FeatureIndex:
    """An index saved by :func:`save_index`; ``InputError`` names an unreadable file."""
    from streetloc.io import InputError, read_npz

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


def vote_and_position(dist: np.ndarray, idx: np.ndarray, db_labels: np.ndarray, db_xy: np.ndarray,
                      classes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(predicted label, predicted (x, y), vote shares over ``classes``) per query.

    Label: the majority of the k neighbours (a tie goes to the nearer one's
    label). Position: the mean of the neighbours' positions weighted by
    1 / feature distance (k = 1: the neighbour's position).
    """
    labels = db_labels[idx]  # (q, k)
    shares = (labels[:, :, None] == classes[None, None, :]).mean(axis=1)  # (q, c)
    best = shares.max(axis=1, keepdims=True)
    tied = shares == best
    # Tie-break by the nearest neighbour among the tied labels.
    rank = np.where(labels[:, :, None] == classes[None, None, :], np.arange(idx.shape[1])[None, :, None],
                    idx.shape[1])
    first = rank.min(axis=1)  # (q, c): position of each label's nearest neighbour
    choice = np.argmin(np.where(tied, first, np.iinfo(np.int64).max), axis=1)
    weights = 1.0 / np.maximum(dist, 1e-9)
    xy = (db_xy[idx] * weights[..., None]).sum(axis=1) / weights.sum(axis=1, keepdims=True)
    return classes[choice], xy, shares
