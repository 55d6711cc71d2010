"""K-NN over features (paper II-D, eq. 8): the street by vote, the position by weighted mean."""

from __future__ import annotations

import numpy as np
from sklearn.neighbors import NearestNeighbors


def knn_search(database: np.ndarray, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Euclidean (eq. 8) k nearest database rows of each query: (distances, indices), (q, k).

    Brute force over a float32 matrix product: for a few thousand database rows
    it beats the trees in high dimension (6272-d pool2 features).
    """
    nn = NearestNeighbors(n_neighbors=min(k, len(database)), algorithm="brute", metric="euclidean")
    nn.fit(database.astype(np.float32))
    dist, idx = nn.kneighbors(queries.astype(np.float32))
    return dist, idx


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
