"""A K-NN mode's first candidates re-ranked by ICP: each query's cloud registered against the
map scans of its first N distinct candidate views, and the candidate whose registration is
accepted with the highest fitness kept as the match (none accepted: the mode's own top-1).

A descriptor ranks places by how alike their images look; the registration tests the
geometry itself, so a near look-alike further down the list that the scan fits better
wins. The refined pose is the registration's, as for the ICP modes refining the top-1 alone.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# (query frames, map frames, turned round) → the registrations at those pairs
# (:func:`streetloc.icp.query_icp.register_at_matches`'s arrays).
Register = Callable[[np.ndarray, np.ndarray, np.ndarray], dict[str, np.ndarray]]


def distinct_candidates(matches: dict[str, np.ndarray], depth: int) -> np.ndarray:
    """(q, ``depth``) database rows of each query's first ``depth`` distinct candidate views of
    a ``knn`` mode's matches: distinct (map frame, turned round) pairs, best first (a frame's
    fog-thinned view is the same place and the same scan as its clear one). A query with
    fewer distinct views repeats its last."""
    idx = matches["idx"]
    key = matches["row_frame"][idx].astype(np.int64) * 2 + matches["row_turned"][idx].astype(np.int64)
    out = np.empty((len(idx), depth), np.int64)
    for q in range(len(idx)):
        _, first = np.unique(key[q], return_index=True)
        rows = idx[q, np.sort(first)[:depth]]
        out[q, :len(rows)] = rows
        out[q, len(rows):] = rows[-1]
    return out


def rerank_by_icp(matches: dict[str, np.ndarray], depth: int, register: Register,
                  first: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The registrations of each query at its ``depth`` first distinct candidates
    (:func:`distinct_candidates`), the best accepted one kept per query (ties: the better
    ranked). ``first``: the registrations at the top-1 matches where already made (an ICP
    mode refining the same mode with the same cloud), so that they are not made twice.

    Per query, ``register``'s arrays of the kept candidate (``x``, ``y``, ``yaw``,
    ``fitness``, ``accepted``) and the kept candidate itself: its map ``frame``, ``turned``,
    position (``top_x``, ``top_y``), ``street`` and ``rank`` (0: the mode's own top-1)."""
    rows = distinct_candidates(matches, depth)
    query_frames = matches["query_frame"]
    n = len(rows)
    fitness = np.full((n, depth), -np.inf)
    columns: list[dict[str, np.ndarray]] = []
    for j in range(depth):
        new = np.ones(n, bool) if j == 0 else rows[:, j] != rows[:, j - 1]  # a repeat: no new candidate
        if j == 0 and first is not None:
            reg = {key: np.asarray(first[key]) for key in ("x", "y", "yaw", "fitness", "accepted")}
        else:
            part = register(query_frames[new], matches["row_frame"][rows[new, j]],
                            matches["row_turned"][rows[new, j]])
            reg = {key: np.full(n, np.nan) for key in ("x", "y", "yaw", "fitness")}
            reg["accepted"] = np.zeros(n, np.int64)
            for key in reg:
                reg[key][new] = part[key]
        columns.append(reg)
        fitness[:, j] = np.where(new & reg["accepted"].astype(bool), reg["fitness"], -np.inf)
    best = np.argmax(fitness, axis=1)  # the first of equal maxima: the better ranked
    best = np.where(np.isfinite(fitness[np.arange(n), best]), best, 0)  # none accepted: the top-1
    out = {key: np.stack([c[key] for c in columns], axis=1)[np.arange(n), best]
           for key in ("x", "y", "yaw", "fitness", "accepted")}
    kept = rows[np.arange(n), best]
    out.update(frame=matches["row_frame"][kept], turned=matches["row_turned"][kept],
               top_x=matches["row_x"][kept], top_y=matches["row_y"][kept],
               street=matches["row_street"][kept], rank=best.astype(np.int64))
    return out
