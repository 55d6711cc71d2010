"""The memory-lean paths of localize (docs/scale_and_memory.md): slabbed PCA and projection,
blocked brute-force search, images embedded a chunk at a time, and imports kept out of
processes that do not use them. Each is the unchunked computation, bit for bit where it
stays within one product, to float rounding where it does not."""

from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pandas as pd
import pytest

import streetloc.place.knn as knn
import streetloc.place.localizer as localize
from streetloc.cnn.network import LocalizationCNN, extract_features
from streetloc.exact.exacttorch import torch
from tests.conftest import ROOT

try:
    from test_cnn_sparse import sparse_images
except ImportError:  # pragma: no cover
    from tests.test_cnn_sparse import sparse_images


def _features(n: int, d: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (np.maximum(rng.standard_normal((n, d)), 0) * rng.uniform(0.5, 2, d)).astype(np.float32)


def test_projection_within_one_product_is_unchanged_by_the_slab_limit(monkeypatch):
    """Up to DENSE_ROWS rows the fit and the projection are one product each: the bits do not
    depend on SLAB_ROWS."""
    data = _features(300, 64, 1)
    reference = knn.fit_projection(data, 8, seed=0)
    monkeypatch.setattr(knn, "SLAB_ROWS", 7)
    again = knn.fit_projection(data, 8, seed=0)
    np.testing.assert_array_equal(again.components, reference.components)
    np.testing.assert_array_equal(again.transform(data), reference.transform(data))


def test_slabbed_projection_is_the_dense_one_to_rounding(monkeypatch):
    data = _features(500, 64, 2)
    dense = knn.fit_projection(data, 8, seed=0)
    projected = dense.transform(data)
    monkeypatch.setattr(knn, "DENSE_ROWS", 100)
    monkeypatch.setattr(knn, "SLAB_ROWS", 64)  # 8 slabs, the last one short
    slabbed = knn.fit_projection(data, 8, seed=0)
    np.testing.assert_allclose(slabbed.mean, dense.mean, rtol=1e-6)
    # Leading components (well separated singular values) agree to rounding, signs included.
    np.testing.assert_allclose(slabbed.components[:4], dense.components[:4], atol=1e-4)
    atol = 1e-3 * np.abs(projected).max()
    np.testing.assert_allclose(slabbed.transform(data)[:, :4], projected[:, :4], atol=atol)


def test_brute_search_in_blocks_gives_the_same_bits(monkeypatch):
    db, queries = _features(700, 128, 3), _features(300, 128, 4)
    whole = knn.build_index(db, 5, 0).neighbours.kneighbors(queries)
    monkeypatch.setattr(knn, "QUERY_ROWS", 37)
    blocked = knn.build_index(db, 5, 0).neighbours.kneighbors(queries)
    np.testing.assert_array_equal(blocked[0], whole[0])
    np.testing.assert_array_equal(blocked[1], whole[1])


@pytest.mark.parametrize("flip", [False, True])
def test_images_embedded_in_chunks_give_the_bits_of_one_call(tmp_path, monkeypatch, flip):
    images = sparse_images(45, seed=7)
    (tmp_path / "lidar25d").mkdir()
    for i, img in enumerate(images):
        cv2.imwrite(str(tmp_path / "lidar25d" / f"{i:06d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    rows = pd.DataFrame({"frame": np.arange(45)})
    torch.manual_seed(0)
    model = LocalizationCNN(3).eval()

    def embed(imgs, kind):
        return extract_features(model, imgs, "pool2", 4, sparse_input=True)

    expected = embed(np.ascontiguousarray(images[:, ::-1, ::-1]) if flip else images, "lidar25d")
    monkeypatch.setattr(localize, "EMBED_IMAGES", 10)  # chunks of 8 images: 6 chunks, the last short
    got = localize.embed_images(embed, tmp_path, rows, "lidar25d", 4, flip=flip)
    np.testing.assert_array_equal(got, expected)


def test_localize_imports_neither_open3d_nor_scikit_learn():
    """Open3D (150 MB) loads when a cloud is first registered, scikit-learn (90 MB) for a
    KD-tree index only: a process that localizes by CNN features carries neither."""
    code = ("import sys, streetloc.place.localizer, streetloc.tracking.drive_tracking, "
            "streetloc.cnn.training\n"
            "print(sorted(m for m in ('open3d', 'sklearn') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"
