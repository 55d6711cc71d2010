"""A K-NN mode's first candidates re-ranked by ICP: each query's cloud registered against the
map scans of its first N distinct candidate views, and the candidate whose registration is
accepted with the highest fitness kept as the match (none accepted: the mode's own top-1).

A descriptor ranks places by how alike their images look; the registration tests the
geometry itself, so a near look-alike further down the list that the scan fits better
wins. The refined pose is the registration's, as for the ICP modes refining the top-1 alone.

Two descriptors miss different places (the retrieval descriptor and the Table I features:
docs/localization.md), so their candidate lists may be pooled (:func:`pooled_candidates`), each
view registered once, and the best fit over both kept.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# (query frames, map frames, turned round) → the registrations at those pairs
# (:func:`streetloc.icp.query_icp.register_at_matches`'s arrays).
Register = Callable[[np.ndarray, np.ndarray, np.ndarray], dict[str, np.ndarray]]


def memoized(register: Register) -> Register:
    """``register`` that registers each (query frame, map frame, turned round) pair once and
    answers it again from memory: re-ranking modes with the same cloud and checks share their
    candidates' registrations. A registration is a function of its pair alone
    (:func:`streetloc.icp.query_icp.register_at_matches`), so the arrays are the same."""
    known: dict[tuple[int, int, int], tuple[float, ...]] = {}
    keys = ("x", "y", "yaw", "fitness", "accepted")

    def register_once(query_frames: np.ndarray, map_frames: np.ndarray, turned: np.ndarray
                      ) -> dict[str, np.ndarray]:
        pairs = [(int(q), int(m), int(t)) for q, m, t in zip(query_frames, map_frames, turned)]
        new = list(dict.fromkeys(pair for pair in pairs if pair not in known))
        if new:
            q, m, t = (np.array(column, np.int64) for column in zip(*new))
            done = register(q, m, t.astype(bool))
            for i, pair in enumerate(new):
                known[pair] = tuple(done[key][i] for key in keys)
        rows = [known[pair] for pair in pairs]
        out = {key: np.array([row[j] for row in rows], np.float64) for j, key in enumerate(keys[:4])}
        out["accepted"] = np.array([row[4] for row in rows], np.int64)
        return out
    return register_once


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


def candidate_views(matches: dict[str, np.ndarray], depth: int) -> dict[str, np.ndarray]:
    """Each query's first ``depth`` distinct candidate views of a ``knn`` mode's matches
    (:func:`distinct_candidates`), as (q, ``depth``) arrays: the map ``frame``, ``turned``,
    its position (``x``, ``y``), ``street``, and ``new`` (False where a query with fewer
    distinct views repeats one)."""
    rows = distinct_candidates(matches, depth)
    views = {"frame": matches["row_frame"][rows], "turned": matches["row_turned"][rows],
             "x": matches["row_x"][rows], "y": matches["row_y"][rows], "street": matches["row_street"][rows]}
    views["new"] = _first_of_each(views["frame"], views["turned"])
    return views


def pooled_candidates(*lists: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Candidate lists of several modes (:func:`candidate_views`) one after the other, per
    query: a view already in an earlier list is not ``new`` (it is registered once)."""
    pooled = {key: np.concatenate([c[key] for c in lists], axis=1) for key in lists[0]}
    pooled["new"] = _first_of_each(pooled["frame"], pooled["turned"])
    return pooled


def _first_of_each(frame: np.ndarray, turned: np.ndarray) -> np.ndarray:
    """(q, n) True where a row's view (frame, turned) is not in an earlier column of the row."""
    key = frame.astype(np.int64) * 2 + turned.astype(np.int64)
    earlier = np.tri(key.shape[1], k=-1, dtype=bool)  # [j, i]: column i is before column j
    return ~((key[:, :, None] == key[:, None, :]) & earlier[None]).any(axis=2)


def rerank_by_icp(candidates: dict[str, np.ndarray], query_frames: np.ndarray, register: Register,
                  first: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The registrations of each query at its candidate views (:func:`candidate_views`, or
    :func:`pooled_candidates`), the best accepted one kept per query (ties: the better
    ranked). ``first``: the registrations at the first candidates where already made (an ICP
    mode refining the same mode with the same cloud), so that they are not made twice.

    Per query, ``register``'s arrays of the kept candidate (``x``, ``y``, ``yaw``,
    ``fitness``, ``accepted``) and the kept candidate itself: its map ``frame``, ``turned``,
    position (``top_x``, ``top_y``), ``street`` and ``rank`` (0: the mode's own top-1)."""
    n, depth = candidates["frame"].shape
    fitness = np.full((n, depth), -np.inf)
    columns: list[dict[str, np.ndarray]] = []
    for j in range(depth):
        new = candidates["new"][:, j]
        if j == 0 and first is not None:
            reg = {key: np.asarray(first[key]) for key in ("x", "y", "yaw", "fitness", "accepted")}
        else:
            part = register(query_frames[new], candidates["frame"][new, j], candidates["turned"][new, j])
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
    kept = {key: candidates[key][np.arange(n), best] for key in ("frame", "turned", "x", "y", "street")}
    out.update(frame=kept["frame"], turned=kept["turned"], top_x=kept["x"], top_y=kept["y"],
               street=kept["street"], rank=best.astype(np.int64))
    return out
