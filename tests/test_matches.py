"""A mode's matches (what the K of the K-NN vote does not change) and the vote over them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from streetloc.core.io import InputError
from streetloc.place.knn import knn_search
from streetloc.place.matches import (
    icp_matches,
    knn_matches,
    read_matches,
    table_matches,
    top_matches,
    vote_all,
    vote_table,
    write_matches,
)


def _world(seed: int = 0, n_db: int = 60, n_q: int = 25):
    """A database of 3 streets and queries near some of its rows, with feature vectors."""
    rng = np.random.default_rng(seed)
    db = pd.DataFrame({"frame": np.arange(n_db), "x": rng.uniform(0, 100, n_db),
                       "y": rng.uniform(0, 100, n_db), "yaw": rng.uniform(-3, 3, n_db),
                       "street": rng.integers(1, 4, n_db)})
    feats = rng.normal(size=(n_db, 8)).astype(np.float32)
    pick = rng.integers(0, n_db, n_q)
    queries = pd.DataFrame({"frame": np.arange(n_q) + 1000, "x": db["x"].to_numpy()[pick] + 0.5,
                            "y": db["y"].to_numpy()[pick], "yaw": db["yaw"].to_numpy()[pick],
                            "street": db["street"].to_numpy()[pick]})
    q_feats = feats[pick] + rng.normal(scale=0.8, size=(n_q, 8)).astype(np.float32)
    rows = {"x": db["x"].to_numpy(), "y": db["y"].to_numpy(), "yaw": db["yaw"].to_numpy(),
            "street": db["street"].to_numpy(), "frame": db["frame"].to_numpy(),
            "turned": np.zeros(n_db, bool)}
    return db, feats, queries, q_feats, rows


@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_a_deeper_search_votes_as_a_search_for_k(k: int):
    """The vote over the first k of 10 kept views is the vote of a search for k: an experiment
    over K needs no new search."""
    db, feats, queries, q_feats, rows = _world()
    classes = np.unique(db["street"].to_numpy())
    deep = knn_matches(queries, *knn_search(feats, q_feats, 10), rows, classes)
    own = knn_matches(queries, *knn_search(feats, q_feats, k), rows, classes)
    a, b = vote_table(deep, k), vote_table(own, k)
    assert a.to_csv(index=False, float_format="%.6f") == b.to_csv(index=False, float_format="%.6f")
    if k > 1:  # the vote does move with K
        assert not vote_table(deep, 1).equals(a)


def test_a_k_beyond_the_kept_views_is_named():
    db, feats, queries, q_feats, rows = _world()
    matches = knn_matches(queries, *knn_search(feats, q_feats, 3), rows, np.unique(db["street"]))
    with pytest.raises(InputError, match=r"K = 5, but only 3 nearest views were kept.*localize.candidates"):
        vote_table(matches, 5, "drives_lidar")


def test_matches_round_trip_through_their_files(tmp_path: Path):
    """Every form written and read back votes to the same tables, bytes for bytes; the ICP form
    keeps the refined mode's own estimate where no registration was accepted."""
    db, feats, queries, q_feats, rows = _world(1)
    knn = knn_matches(queries, *knn_search(feats, q_feats, 4), rows, np.unique(db["street"]))
    table = vote_table(knn, 1)
    accepted = np.arange(len(queries)) % 2
    registered = {"x": np.where(accepted, 7.0, np.nan), "y": np.where(accepted, 8.0, np.nan),
                  "yaw": np.where(accepted, 0.5, np.nan), "fitness": accepted * 0.9,
                  "accepted": accepted.astype(np.int64)}
    matches = {"lidar": knn, "scancontext": table_matches(table),
               "lidar_icp": icp_matches("lidar", registered, queries)}
    write_matches(tmp_path, "drives_", matches)
    back = read_matches(tmp_path, "drives_")
    assert list(back) == ["lidar", "scancontext", "lidar_icp"]
    for k in (1, 3):
        ours, theirs = vote_all(matches, k), vote_all(back, k)
        for name in matches:
            assert ours[name].to_csv(index=False) == theirs[name].to_csv(index=False), (name, k)
    refined = vote_all(back, 3)
    keep = accepted.astype(bool)
    assert (refined["lidar_icp"]["pred_x"].to_numpy()[keep] == 7.0).all()
    np.testing.assert_array_equal(refined["lidar_icp"]["pred_x"].to_numpy()[~keep],
                                  refined["lidar"]["pred_x"].to_numpy()[~keep])
    frames, top, turned = top_matches(back["scancontext"])
    np.testing.assert_array_equal(top, table["top1_frame"].to_numpy())
    np.testing.assert_array_equal(frames, queries["frame"].to_numpy())


def test_missing_or_corrupt_matches_are_named(tmp_path: Path):
    with pytest.raises(InputError, match=r"drives_modes.json: missing \(run the localize stage first\)"):
        read_matches(tmp_path, "drives_")
    (tmp_path / "modes.json").write_text('["lidar", "nonsense"]')
    with pytest.raises(InputError, match=r"modes.json: expected a list of mode names"):
        read_matches(tmp_path)
    (tmp_path / "modes.json").write_text('["lidar"]')
    (tmp_path / "lidar.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(InputError, match=r"lidar.npz: missing or corrupt lidar matches"):
        read_matches(tmp_path)
    db, feats, queries, q_feats, rows = _world()
    icp_only = {"lidar_icp": icp_matches("lidar", {"x": np.zeros(len(queries))}, queries)}
    with pytest.raises(InputError, match=r"lidar_icp refines mode lidar, whose matches are missing"):
        vote_all(icp_only, 1)
