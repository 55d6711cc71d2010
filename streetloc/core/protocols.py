"""Evaluation protocols: which frames form the database and which are the queries.

``drives``: database = every frame of the ``map`` drive, queries = every frame
of the separate ``query`` drive (a second visit). ``random70``: the paper's
random 70/30 split of the map drive's frames — queries then have their
neighbouring frames, 0.5 m away, in the database (leakage), which is why both
are reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

PROTOCOLS = ("drives", "random70")
# The street of a frame recorded where there are no streets (a KITTI sequence): the simulated
# city numbers its streets from 1. Where every frame has it, no street accuracy is reported.
NO_STREET = 0


@dataclass(frozen=True)
class DriveFrames:
    """Some frames of one drive and where their data lies: their rows (the drive's poses, or the
    images stage's ``index.csv``), the drive's recording (``data/raw/<drive>``) and its images
    (``data/images/<drive>``; None where only the recording is read)."""

    rows: pd.DataFrame
    raw: Path
    images: Path | None = None


def random_split(n: int, train_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Sorted (train, test) positions of a seeded random split of n items."""
    order = np.random.default_rng(seed).permutation(n)
    cut = int(round(train_fraction * n))
    return np.sort(order[:cut]), np.sort(order[cut:])


def protocol_frames(protocol: str, map_index: pd.DataFrame, query_index: pd.DataFrame,
                    train_fraction: float, seed: int) -> tuple[pd.DataFrame, str, pd.DataFrame, str]:
    """(database rows, database drive, query rows, query drive) of a protocol."""
    if protocol == "drives":
        return map_index, "map", query_index, "query"
    if protocol == "random70":
        train, test = random_split(len(map_index), train_fraction, seed)
        return map_index.iloc[train], "map", map_index.iloc[test], "map"
    raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")


def labels_for(rows: pd.DataFrame, kind: str, place_m: float) -> np.ndarray:
    """Class labels: the street (the paper) or a place (street and N-metre segment along it;
    where the frames have no streets, the N-metre square of the ground plane they lie in)."""
    if kind == "street":
        return rows["street"].to_numpy().astype(str)
    if (rows["street"].to_numpy() == NO_STREET).all():
        cells = np.floor(rows[["x", "y"]].to_numpy(float) / place_m).astype(int)
        return np.array([f"{cx}:{cy}" for cx, cy in cells])
    seg = np.floor(rows["s_m"].to_numpy() / place_m).astype(int)
    return np.array([f"{s}:{g}" for s, g in zip(rows["street"], seg)])
