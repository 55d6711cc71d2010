"""K-NN over features (paper II-D, eq. 8): the street by vote, the position by weighted mean."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.decomposition import PCA
from sklearn.neighbors import NearestNeighbors


@dataclass(frozen=True)
class FeatureIndex:
    projection: PCA | None
    neighbours: NearestNeighbors


def build_index(database: np.ndarray, k: int, pca_dims: int = 0, seed: int = 0) -> FeatureIndex:
    """A Euclidean (eq. 8) k-NN index over the database rows, built once.

    With ``pca_dims`` > 0 the rows are first projected onto their leading
    principal components (fitted on the database): a single query then reads
    a few hundred numbers per database row instead of 6272, which is what
    makes it fast (the search is memory-bound). The search itself is brute
    force over float32: in this many dimensions the trees do not prune.
    """
    data = np.asarray(database, dtype=np.float32)
    projection = None
    if 0 < pca_dims < min(data.shape):
        projection = PCA(n_components=pca_dims, svd_solver="randomized", random_state=seed).fit(data)
        data = projection.transform(data).astype(np.float32)
    nn = NearestNeighbors(n_neighbors=min(k, len(data)), algorithm="brute", metric="euclidean")
    return FeatureIndex(projection, nn.fit(data))


def query_index(index: FeatureIndex, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distances, indices), each (q, k), of the queries' nearest database rows."""
    q = np.asarray(queries, dtype=np.float32)
    if index.projection is not None:
        q = index.projection.transform(q).astype(np.float32)
    return index.neighbours.kneighbors(q)


def knn_search(database: np.ndarray, queries: np.ndarray, k: int, pca_dims: int = 0,
               seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Build the index and query it in one go."""
    return query_index(build_index(database, k, pca_dims, seed), queries)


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
