"""A localization mode's matches: everything of its answer that the K of the K-NN vote does not
change, kept between the stages that search (``localize``, ``localize_variant``) and those that
vote (``vote``, ``robustness_summary``), and the vote that makes per-query tables of them.

Three forms, each a dict of arrays saved as one ``.npz`` (no pickles):

* ``knn`` (CNN, pixels and oracle modes): each query's nearest database rows, best first, and
  their feature distances, with what the vote needs of each row and of each query;
* ``table`` (Scan Context: its best candidate): the per-query table itself, a column an array;
* ``icp``: the registrations at the refined mode's top-1 matches.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from streetloc.core.io import InputError, atomic_write_npz, atomic_write_text, read_npz, to_json
from streetloc.icp.query_icp import apply_registrations
from streetloc.place.modes import read_mode_listing
from streetloc.place.result_tables import result_table

# What a per-query table needs of the queries (their truth), kept in each mode's matches.
QUERY_COLUMNS = ("frame", "x", "y", "yaw", "street")
# What the vote needs of each database row (a map frame in one block of views).
ROW_COLUMNS = ("x", "y", "yaw", "street", "frame", "turned")
MATCHES_MODES = "modes.json"  # beside the matches: the modes they hold, in order


def _query_arrays(queries: pd.DataFrame) -> dict[str, np.ndarray]:
    return {f"query_{c}": queries[c].to_numpy() for c in QUERY_COLUMNS}


def _queries_of(matches: dict[str, np.ndarray]) -> pd.DataFrame:
    return pd.DataFrame({c: matches[f"query_{c}"] for c in QUERY_COLUMNS})


def knn_matches(queries: pd.DataFrame, dist: np.ndarray, idx: np.ndarray, rows: dict[str, np.ndarray],
                classes: np.ndarray) -> dict[str, np.ndarray]:
    """A K-NN mode's answer before the vote: each query's nearest database rows (``idx``) and
    their feature distances, best first; ``rows``: each database row's :data:`ROW_COLUMNS`;
    ``classes``: the streets. :func:`vote_table` makes the per-query table of any K up to
    ``idx``'s columns."""
    return {"form": np.array("knn"), "dist": dist, "idx": idx, "classes": classes,
            **{f"row_{c}": rows[c] for c in ROW_COLUMNS}, **_query_arrays(queries)}


def table_matches(table: pd.DataFrame) -> dict[str, np.ndarray]:
    """A mode whose table no K changes (Scan Context: its best candidate), kept as it is."""
    def column(values: np.ndarray) -> np.ndarray:  # strings as unicode arrays: no pickles in the file
        return values.astype(str) if values.dtype == object else values
    return {"form": np.array("table"), "columns": np.array(list(table.columns)),
            **{f"column_{i}": column(table[c].to_numpy()) for i, c in enumerate(table.columns)}}


def icp_matches(refines: str, registered: dict[str, np.ndarray], queries: pd.DataFrame
                ) -> dict[str, np.ndarray]:
    """An ICP mode's registrations at its base mode's top-1 matches
    (:func:`streetloc.icp.query_icp.register_at_matches`): the same whatever the base's K."""
    return {"form": np.array("icp"), "refines": np.array(refines),
            **{f"registered_{key}": value for key, value in registered.items()}, **_query_arrays(queries)}


def _table_columns(matches: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {c: matches[f"column_{i}"] for i, c in enumerate(matches["columns"].tolist())}


def top_matches(matches: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(query frames, top-1 map frames, top-1 turned round) of a ``knn`` or ``table`` mode."""
    if str(matches["form"]) == "table":
        col = _table_columns(matches)
        return col["query_frame"], col["top1_frame"], col["top1_turned"]
    top = matches["idx"][:, 0]
    return matches["query_frame"], matches["row_frame"][top], matches["row_turned"][top]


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


def vote_table(matches: dict[str, np.ndarray], k: int, what: str = "matches") -> pd.DataFrame:
    """A ``knn`` or ``table`` mode's per-query table: the street voted by its ``k`` nearest rows
    (:func:`vote_and_position`), their feature-distance weighted position, and the yaw and
    frame of the nearest. ``what`` names the matches in an error."""
    if str(matches["form"]) == "table":
        return pd.DataFrame(_table_columns(matches))
    dist, idx = matches["dist"], matches["idx"]
    if k > idx.shape[1] and idx.shape[1] < len(matches["row_frame"]):
        raise InputError(f"{what}: K = {k}, but only {idx.shape[1]} nearest views were kept per query "
                         "(raise localize.candidates)")
    dist, idx = dist[:, :k], idx[:, :k]
    db_xy = np.column_stack([matches["row_x"], matches["row_y"]])
    classes = matches["classes"]
    pred_street, pred_xy, shares = vote_and_position(dist, idx, matches["row_street"], db_xy, classes)
    top, frames = idx[:, 0], matches["row_frame"]
    return result_table(_queries_of(matches), classes, pred_street=pred_street, pred_xy=pred_xy,
                        pred_yaw=matches["row_yaw"][top], shares=shares, top_frame=frames[top],
                        top_turned=matches["row_turned"][top], top_xy=db_xy[top],
                        neighbour_frames=[" ".join(map(str, frames[row])) for row in idx],
                        neighbour_dists=[" ".join(f"{d:.4f}" for d in row) for row in dist])


def vote_all(matches: dict[str, dict[str, np.ndarray]], k: int, what: str = "matches"
             ) -> dict[str, pd.DataFrame]:
    """Every mode's per-query table from its matches (in the order given, an ICP mode after the
    mode it refines), voting with ``k``."""
    tables: dict[str, pd.DataFrame] = {}
    for name, m in matches.items():
        if str(m["form"]) == "icp":
            base = str(m["refines"])
            if base not in tables:
                raise InputError(f"{what}: mode {name} refines mode {base}, whose matches are missing")
            registered = {key.removeprefix("registered_"): v for key, v in m.items()
                          if key.startswith("registered_")}
            tables[name] = apply_registrations(tables[base], registered, m["query_yaw"])
        else:
            tables[name] = vote_table(m, k, f"{what} ({name})")
    return tables


def write_matches(directory: Path, prefix: str, matches: dict[str, dict[str, np.ndarray]]) -> None:
    """Each mode's matches as ``<prefix><mode>.npz`` under ``directory``, and their modes, in
    order, as ``<prefix>modes.json``."""
    for name, arrays in matches.items():
        atomic_write_npz(directory / f"{prefix}{name}.npz", **arrays)
    atomic_write_text(directory / f"{prefix}{MATCHES_MODES}", to_json(list(matches)))


def read_matches(directory: Path, prefix: str = "") -> dict[str, dict[str, np.ndarray]]:
    """The matches :func:`write_matches` wrote (an InputError naming a missing or corrupt file)."""
    names = read_mode_listing(directory / f"{prefix}{MATCHES_MODES}", "localize")
    out = {}
    for name in names:
        path = directory / f"{prefix}{name}.npz"
        arrays = read_npz(path, f"{name} matches")
        if "form" not in arrays or str(arrays["form"]) not in ("knn", "table", "icp"):
            raise InputError(f"{path}: missing or corrupt {name} matches (no known 'form')")
        out[name] = arrays
    return out
