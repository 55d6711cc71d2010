"""The retrieval descriptor: the miner by metres, its training and its determinism."""

import dataclasses

import numpy as np
import torch

from streetloc.cnn.retrieval import (
    DriveViews,
    RetrievalConfig,
    ViewKind,
    all_metre_triplets,
    embed_descriptors,
    load_descriptor,
    metre_triplets,
    positive_partners,
    save_descriptor,
    shift_sideways,
    train_place_descriptor,
)
from streetloc.cnn.training_images import MemoryImages


def test_miner_picks_positives_and_negatives_by_metres():
    # Views 0-3 on a line (0, 3, 6, 20 m), view 4 at 0 m facing the other way, view 5 at 9 m.
    xy = np.array([[0, 0], [3, 0], [6, 0], [20, 0], [0, 0], [9, 0]], float)
    turned = np.array([0, 0, 0, 0, 1, 0], bool)
    rng = np.random.default_rng(0)
    emb = torch.from_numpy(rng.normal(size=(6, 4)))
    dist = torch.cdist(emb, emb)
    a, p, n = metre_triplets(xy, turned, dist, positive_m=5.0, negative_m=7.0)
    got = {int(i): (int(j), int(k)) for i, j, k in zip(a, p, n)}
    # View 0's only positive is view 1 (3 m, same facing): view 4 at the same place faces the
    # other way, view 2 is 6 m off. Its negatives are views 3 and 5 (20 and 9 m), the nearer
    # in the descriptor the hardest.
    assert got[0][0] == 1 and got[0][1] == (3 if dist[0, 3] < dist[0, 5] else 5)
    # View 1 (3 m): positives 0 and 2, the farther in the descriptor; negatives 3 (17 m) only
    # (view 5 is 6 m off, view 4 is 3 m off).
    assert got[1][0] == (0 if dist[1, 0] > dist[1, 2] else 2) and got[1][1] == 3
    # View 4 has no positive (no other turned view): no triplet; view 3 (20 m) has none either.
    assert 4 not in got and 3 not in got
    for i, (j, k) in got.items():
        assert np.hypot(*(xy[i] - xy[j])) <= 5 and turned[i] == turned[j] and i != j
        assert np.hypot(*(xy[i] - xy[k])) > 7


def test_miner_without_triplets_returns_empty_indices():
    xy = np.array([[0, 0], [100, 0]], float)
    a, p, n = metre_triplets(xy, np.zeros(2, bool), torch.zeros(2, 2), 5.0, 7.0)
    assert len(a) == len(p) == len(n) == 0


def test_positive_partners_within_metres():
    xy = np.array([[0, 0], [4, 0], [4, 4], [50, 0]], float)
    partners = positive_partners(xy, 5.0)
    assert [list(p) for p in partners] == [[1], [0, 2], [1], []]


def test_shift_sideways_moves_columns_and_empties_the_rest():
    img = np.zeros((1, 224, 224, 3), np.uint8)
    img[0, :, 100] = 255
    right = shift_sideways(np.repeat(img, 3, 0), np.array([4, -4, 0]))
    assert right[0, :, 104].all() and not right[0, :, 100].any()
    assert right[1, :, 96].all() and not right[1, :, 100].any()
    np.testing.assert_array_equal(right[2], img[0])


def _street_views(n: int = 40, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Views along a 2 m-spaced street: a facade of random heights scrolling under the sensor
    (0.18 m pixels), so that views a few metres apart overlap and distant ones do not."""
    rng = np.random.default_rng(seed)
    facade = rng.integers(30, 255, n * 12 + 224).astype(np.uint8)
    images = np.zeros((n, 224, 224, 3), np.uint8)
    for i in range(n):
        rows = facade[i * 11:i * 11 + 224]
        images[i, :, 20:30, 0] = rows[:, None]
        images[i, :, 190:196, 1] = rows[::-1, None]
    xy = np.stack([np.arange(n) * 2.0, np.zeros(n)], axis=1)
    return images, xy


def test_training_is_deterministic_and_the_loss_falls(tmp_path):
    images, xy = _street_views()
    cfg = RetrievalConfig(dim=32, epochs=4, batch_size=24, learning_rate=0.05, shift_px=2, threads=1)
    a, curve_a = train_place_descriptor(images, xy, cfg)
    b, curve_b = train_place_descriptor(images, xy, cfg)
    assert curve_a == curve_b
    for pa, pb in zip(a.state_dict().values(), b.state_dict().values()):
        assert torch.equal(pa, pb)
    first = np.mean([c["loss"] for c in curve_a if c["epoch"] == 1])
    last = np.mean([c["loss"] for c in curve_a if c["epoch"] == cfg.epochs])
    assert last < first
    save_descriptor(tmp_path / "d.pt", a, cfg, {"drive": "map"})
    c, cfg_c, meta = load_descriptor(tmp_path / "d.pt")
    assert cfg_c == cfg and meta == {"drive": "map"}
    desc = embed_descriptors(c, images[:6])
    assert desc.shape == (6, 32)
    np.testing.assert_allclose(np.linalg.norm(desc, axis=1), 1.0, rtol=1e-6)
    np.testing.assert_array_equal(desc, embed_descriptors(a, images[:6]))


def test_miner_takes_positives_and_negatives_from_database_views_only():
    # View 0 a camera view (not in the database), 1 and 2 LiDAR wedges at its place and 20 m off,
    # 3 another camera view 20 m off.
    xy = np.array([[0, 0], [0, 0], [20, 0], [20, 0]], float)
    turned = np.zeros(4, bool)
    database = np.array([False, True, True, False])
    dist = torch.cdist(*(2 * [torch.from_numpy(np.random.default_rng(1).normal(size=(4, 3)))]))
    a, p, n = metre_triplets(xy, turned, dist, 5.0, 7.0, database)
    assert [(int(i), int(j), int(k)) for i, j, k in zip(a, p, n)] == [(0, 1, 2), (3, 2, 1)]
    a, p, n = all_metre_triplets(xy, turned, 5.0, 7.0, database)
    assert [(int(i), int(j), int(k)) for i, j, k in zip(a, p, n)] == [(0, 1, 2), (3, 2, 1)]


def test_drive_views_read_each_kind_from_its_store_turned_where_asked():
    images, _ = _street_views(6)
    other = images[:, :, ::-1].copy()
    views = DriveViews((MemoryImages(images), MemoryImages(other)),
                       (ViewKind(0, database=False), ViewKind(1), ViewKind(1, turned=True, rot180=True)))
    got = views.images(np.array([4, 1, 2]), np.array([0, 1, 2]))
    np.testing.assert_array_equal(got[0], images[4])
    np.testing.assert_array_equal(got[1], other[1])
    np.testing.assert_array_equal(got[2], other[2][::-1, ::-1])


def test_cross_modal_training_runs_on_anchor_only_views():
    images, xy = _street_views(24)
    views = DriveViews((MemoryImages(images[:, :, ::-1].copy()), MemoryImages(images)),
                       (ViewKind(0, database=False), ViewKind(1), ViewKind(1, turned=True, rot180=True)))
    cfg = RetrievalConfig(dim=16, epochs=2, batch_size=12, shift_px=2, threads=1)
    _, curve = train_place_descriptor(views, xy, cfg)
    assert len(curve) == 2 * 24 // (12 // 3) and all(c["triplets"] > 0 for c in curve)


def test_cosine_schedule_changes_the_steps_not_the_start():
    images, xy = _street_views(24)
    base = RetrievalConfig(dim=16, epochs=2, batch_size=12, shift_px=2, threads=1)
    assert base.schedule == "cosine"
    _, cosine = train_place_descriptor(images, xy, base)
    _, constant = train_place_descriptor(images, xy, dataclasses.replace(base, schedule="constant"))
    assert constant[0] == cosine[0]  # the first step at the full rate either way
    assert [c["loss"] for c in constant] != [c["loss"] for c in cosine]
