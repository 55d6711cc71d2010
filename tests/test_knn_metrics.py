import numpy as np
import pytest

from streetloc.core.protocols import random_split
from streetloc.evaluation.metrics import (
    error_distance,
    localization_metrics,
    mean_error_distance,
    mean_square_error,
    paper_mse,
    recall_at_1,
)
from streetloc.place.knn import knn_search
from streetloc.place.matches import vote_and_position


def test_knn_vote_and_weighted_position():
    db = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0], [11.0, 0.0], [1.2, 0.0]])
    db_street = np.array([1, 1, 2, 2, 2])
    db_xy = np.array([[0.0, 0.0], [2.0, 0.0], [50.0, 0.0], [52.0, 0.0], [4.0, 0.0]])
    q = np.array([[0.5, 0.0], [10.4, 0.0], [1.1, 0.0]])
    dist, idx = knn_search(db, q, 1)
    np.testing.assert_array_equal(idx[:, 0], [0, 2, 1])  # 0.5 ties 0 and 1: either is right
    label, xy, shares = vote_and_position(dist, idx, db_street, db_xy, np.array([1, 2]))
    np.testing.assert_array_equal(label, [1, 2, 1])
    np.testing.assert_allclose(xy[1], [50.0, 0.0])
    dist, idx = knn_search(db, q, 3)
    label, xy, shares = vote_and_position(dist, idx, db_street, db_xy, np.array([1, 2]))
    # Query 2 at 1.1: neighbours 1.0 (st 1, d 0.1), 1.2 (st 2, d 0.1), 0.0 (st 1, d 1.1) → street 1
    assert label[2] == 1
    np.testing.assert_allclose(shares[2], [2 / 3, 1 / 3])
    w = 1 / np.array([0.1, 0.1, 1.1])
    expected = (w[0] * 2.0 + w[1] * 4.0 + w[2] * 0.0) / w.sum()
    np.testing.assert_allclose(xy[2, 0], expected, rtol=1e-5)


def test_vote_tie_goes_to_the_nearer_neighbour():
    dist = np.array([[1.0, 2.0]])
    idx = np.array([[1, 0]])
    label, _, _ = vote_and_position(dist, idx, np.array([1, 2]), np.zeros((2, 2)), np.array([1, 2]))
    assert label[0] == 2


def test_equations_9_to_12_on_hand_computed_examples():
    pred = np.array([[3.0, 4.0], [1.0, 1.0], [0.0, 0.0]])
    true = np.array([[0.0, 0.0], [1.0, 2.0], [0.0, 0.0]])
    ed = error_distance(pred, true)
    np.testing.assert_allclose(ed, [5.0, 1.0, 0.0])  # eq. 9
    assert mean_error_distance(ed) == pytest.approx(2.0)  # eq. 10: (5 + 1 + 0) / 3
    assert mean_square_error(ed) == pytest.approx(26 / 3)  # eq. 11: (25 + 1 + 0) / 3
    shares = np.array([[1.0, 0.0], [0.5, 0.5]])
    onehot = np.array([[1.0, 0.0], [0.0, 1.0]])
    assert paper_mse(shares, onehot) == pytest.approx((0 + 0 + 0.25 + 0.25) / 4)  # eq. 12
    assert recall_at_1(np.array([1.0, 6.0, 26.0]), 5.0) == pytest.approx(1 / 3)


def test_metrics_have_every_key():
    m = localization_metrics(np.array([1, 2, 2]), np.array([1, 2, 1]), np.array([1.0, 3.0, 30.0]),
                             np.array([0.5, 9.0, 30.0]), np.array([[1, 0], [0, 1], [1, 0]]),
                             np.array([[1, 0], [0, 1], [0, 1]]))
    assert set(m) == {"n_queries", "street_accuracy", "macro_f1", "paper_mse", "med_m", "mse_m2", "median_m",
                      "p95_m", "recall1_5m", "recall1_10m", "recall1_25m", "success_2m"}
    assert m["street_accuracy"] == pytest.approx(2 / 3) and m["success_2m"] == pytest.approx(1 / 3)
    assert m["recall1_10m"] == pytest.approx(2 / 3) and m["median_m"] == pytest.approx(3.0)


def test_random_split_is_seeded_and_disjoint():
    a, b = random_split(100, 0.7, 3)
    a2, _ = random_split(100, 0.7, 3)
    assert len(a) == 70 and len(b) == 30 and not set(a) & set(b)
    np.testing.assert_array_equal(a, a2)


@pytest.mark.parametrize("kind", ["kdtree", "hnsw"])
def test_indexes_agree_with_brute_force(kind):
    from streetloc.place.knn import IndexSpec

    rng = np.random.default_rng(0)
    # Features along smooth curves, as a drive's frames are, plus noise.
    t = np.linspace(0, 20, 5000)
    db = np.column_stack([np.sin(t * f + ph) for f, ph in rng.uniform(0.2, 2, (16, 2))])
    db += rng.normal(0, 0.01, db.shape)
    q = db[rng.integers(0, len(db), 300)] + rng.normal(0, 0.01, (300, db.shape[1]))
    ref_d, ref_i = knn_search(db, q, 3)
    d, i = knn_search(db, q, 3, spec=IndexSpec(kind=kind))
    assert (i[:, 0] == ref_i[:, 0]).mean() >= 0.99
    np.testing.assert_allclose(d[:, 0], ref_d[:, 0], rtol=1e-3, atol=1e-4)
    if kind == "hnsw":  # the graph is built in a fixed order: the same answers every time
        d2, i2 = knn_search(db, q, 3, spec=IndexSpec(kind=kind))
        assert np.array_equal(i, i2) and np.array_equal(d, d2)


def test_unknown_index_is_rejected():
    from streetloc.place.knn import IndexSpec

    with pytest.raises(ValueError, match="brute, kdtree, hnsw"):
        knn_search(np.zeros((5, 2)), np.zeros((1, 2)), 1, spec=IndexSpec(kind="annoy"))


def test_saved_index_answers_like_the_built_one(tmp_path):
    from streetloc.core.io import InputError
    from streetloc.place.knn import IndexSpec, build_index, load_index, query_index, save_index

    rng = np.random.default_rng(1)
    db, q = rng.normal(size=(400, 300)), rng.normal(size=(20, 300))
    index = build_index(db, 2, pca_dims=16)
    save_index(index, tmp_path / "index.npz")
    loaded = load_index(tmp_path / "index.npz", IndexSpec())
    for a, b in zip(query_index(index, q), query_index(loaded, q)):
        assert np.array_equal(a, b)
    (tmp_path / "bad.npz").write_bytes(b"truncated")
    with pytest.raises(InputError, match="bad.npz"):
        load_index(tmp_path / "bad.npz", IndexSpec())
