"""The sparse-input feature path (``SparseInputNetwork``): the dense network's function, its
bytes independent of batching and of the CPU's SIMD level."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from streetloc.cnn.network import (
    SparseInputNetwork,
    TrainConfig,
    extract_features,
    images_to_tensor,
    inference_network,
    save_model,
    train_cnn,
)
from streetloc.exact.exacttorch import torch

try:  # the emulated CPUs of the exact-arithmetic probe (importable under pytest's default mode)
    from test_exactmath import EMULATED
except ImportError:  # pragma: no cover
    EMULATED = {"plain": {}, "avx2": {
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR", "MKL_ENABLE_INSTRUCTIONS": "AVX2",
        "ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"}}

# And a CPU without AVX2 at all (x86-64-v2: SSE4.2): numpy, MKL, ATen and oneDNN capped there.
X86_64_V2 = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR", "MKL_ENABLE_INSTRUCTIONS": "SSE4_2",
    "ATEN_CPU_CAPABILITY": "default", "ONEDNN_MAX_CPU_ISA": "SSE41"}
ROOT = Path(__file__).resolve().parents[1]


def sparse_images(n: int, seed: int, occupancy: float = 0.08) -> np.ndarray:
    """LiDAR-like 2.5D images: arcs of rings around the sensor, a wall, a few blobs and scattered
    returns (some on the borders), ~``occupancy`` of the pixels non-zero, 0 in all channels elsewhere."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:224, :224]
    out = np.zeros((n, 224, 224, 3), np.uint8)
    for img in out:
        cy, cx = rng.normal(112, 6, 2)
        r = np.hypot(yy - cy, xx - cx)
        occ = np.zeros((224, 224), bool)
        for radius in rng.uniform(8, 150, 10):
            occ |= np.abs(r - radius) < 0.6
        occ &= rng.random((224, 224)) < 0.8  # ring arcs with gaps
        wall = int(rng.integers(0, 224))
        occ[wall, rng.integers(0, 100):rng.integers(124, 224)] = True
        for _ in range(4):
            by, bx = rng.integers(0, 224, 2)
            occ |= np.hypot(yy - by, xx - bx) < rng.uniform(2, 7)
        occ |= rng.random((224, 224)) < occupancy / 4
        occ[0, 0] = occ[223, 223] = occ[0, 223] = occ[223, 0] = True  # the padding's corners
        values = rng.integers(0, 256, (224, 224, 3), dtype=np.uint8)
        values[..., 1] = np.maximum(values[..., 1], 1)  # every occupied pixel non-zero
        img[occ] = values[occ]
    return out


@pytest.fixture(scope="module")
def model():
    images = sparse_images(16, seed=1)
    cfg = TrainConfig(epochs=1, batch_size=8, learning_rate=0.01, momentum=0.9, seed=0, threads=1)
    trained, _ = train_cnn(images, np.arange(16) % 3, 3, cfg)
    return trained


@pytest.fixture(scope="module")
def images() -> np.ndarray:
    """Sparse images, an all-zero image and a fully dense random one."""
    rng = np.random.default_rng(5)
    dense = rng.integers(0, 256, (1, 224, 224, 3), dtype=np.uint8)
    return np.concatenate([sparse_images(5, seed=2), np.zeros((1, 224, 224, 3), np.uint8), dense])


def test_sparse_images_are_sparse():
    occupancy = (sparse_images(4, seed=2) != 0).any(-1).mean()
    assert 0.05 < occupancy < 0.15


@pytest.mark.parametrize("layer", ["pool2", "fc"])
def test_sparse_path_computes_the_dense_network(model, images, layer):
    dense = extract_features(model, images, layer)
    sparse = extract_features(model, images, layer, sparse_input=True)
    assert sparse.dtype == dense.dtype == np.float32 and sparse.shape == dense.shape
    np.testing.assert_allclose(sparse, dense, rtol=1e-4, atol=1e-5)
    with torch.inference_mode():  # and the unfused module of Table I itself
        x = images_to_tensor(images)
        module = (model.pool2(x) if layer == "pool2" else model(x)).numpy()
    np.testing.assert_allclose(sparse, module, rtol=1e-4, atol=1e-5)
    assert np.abs(sparse[:5]).max() > 0.1  # not vacuous


def test_sparse_path_is_deterministic_and_batch_independent(model, images):
    """The same bytes twice, and whatever the batches (fc too: a lone image's row goes through
    MKL as a GEMM, as in a batch)."""
    net = inference_network(model, sparse_input=True)
    assert isinstance(net, SparseInputNetwork)
    for layer in ("pool2", "fc"):
        ref = extract_features(model, images, layer, network=net, sparse_input=True)
        again = extract_features(model, images, layer, network=net, sparse_input=True)
        assert ref.tobytes() == again.tobytes()
        assert ref.tobytes() == extract_features(model, images, layer, sparse_input=True).tobytes()
        for batch_size in (1, 3):  # 3: batches of 3, 3 and 1 image
            got = extract_features(model, images, layer, batch_size, net, sparse_input=True)
            assert got.tobytes() == ref.tobytes(), (layer, batch_size)
        one = extract_features(model, images[2:3], layer, network=net, sparse_input=True)
        assert one.tobytes() == ref[2:3].tobytes()


def test_grouping_of_images_does_not_change_the_bytes(model):
    """Very sparse images are worked on several at a time (``pixel_budget``): per image the same."""
    rng = np.random.default_rng(3)
    few = np.zeros((6, 224, 224, 3), np.uint8)
    few[rng.random(few.shape[:3]) < 0.004] = rng.integers(1, 256, 3, dtype=np.uint8)
    net = inference_network(model, sparse_input=True)
    with torch.inference_mode():
        ref = net(few).numpy()
        for budget in (0, 500, 1 << 20):
            assert dataclasses.replace(net, pixel_budget=budget)(few).numpy().tobytes() == ref.tobytes()
    np.testing.assert_allclose(ref, extract_features(model, few), rtol=1e-4, atol=1e-5)


def test_conv2_recomputes_only_what_an_empty_image_would_not_give(model, images):
    """conv2 multiplied at every position gives the bytes of the path that multiplies only the
    positions near a changed max-pool-1 block (the rest from ``conv2_base``); and a position's
    row does not depend on which rows share its GEMM block."""
    from streetloc.cnn.network import CONV2_ROWS, _conv2_rows

    net = inference_network(model, sparse_input=True)
    pool1, touched = net._pool1_padded(images)
    assert 0 < touched[:5].mean() < 0.9 and not touched[5].any() and touched[6, 1:-1, 1:-1].all()
    every = np.zeros_like(touched)
    every[:, 1:-1, 1:-1] = True
    sparse = net.conv2_pool2(pool1, touched)
    assert sparse.tobytes() == net.conv2_pool2(pool1, every).tobytes()
    cells = np.flatnonzero(every[:3, 1:-1, 1:-1].reshape(3, -1).any(0))  # image 0's positions
    cells = (cells // 56) * 58 + cells % 56
    rows = _conv2_rows(pool1, cells, net.conv2_matrix, net.conv2_bias)
    order = np.random.default_rng(0).permutation(len(cells))[: 3 * CONV2_ROWS + 5]
    shuffled = _conv2_rows(pool1, cells[order], net.conv2_matrix, net.conv2_bias)
    assert shuffled.tobytes() == rows[order].tobytes()
    empty = net.conv2_pool2(*net._pool1_padded(np.zeros((1, 224, 224, 3), np.uint8)))
    np.testing.assert_array_equal(sparse[5], empty[0])


def test_network_kind_must_match_sparse_input(model, images):
    with pytest.raises(ValueError, match="sparse_input"):
        extract_features(model, images[:1], network=inference_network(model), sparse_input=True)
    with pytest.raises(ValueError, match="sparse_input"):
        extract_features(model, images[:1], network=inference_network(model, sparse_input=True))
    with pytest.raises(ValueError, match="uint8"):
        extract_features(model, images[:1].astype(np.float32), sparse_input=True)
    assert extract_features(model, images[:0], sparse_input=True).shape == (0, 6272)


PROBE = r"""
import hashlib, sys
import numpy as np
from streetloc.cnn.network import extract_features, load_model
model, _, _ = load_model(sys.argv[1])
images = np.load(sys.argv[2])
md5 = lambda a: hashlib.md5(np.ascontiguousarray(a).tobytes()).hexdigest()[:12]
out = {f"sparse_{layer}": md5(extract_features(model, images, layer, 4, sparse_input=True))
       for layer in ("pool2", "fc")}
out["dense_pool2"] = md5(extract_features(model, images, "pool2", 4))
out["numpy_exp"] = md5(np.exp(np.random.default_rng(0).uniform(-10, 10, 200_000)))  # the control
print(" ".join(f"{k}={v}" for k, v in out.items()))
"""


def _probe(extra_env: dict[str, str], model_file: Path, images_file: Path) -> dict[str, str]:
    env = {**os.environ, **extra_env, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", PROBE, str(model_file), str(images_file)], env=env,
                         capture_output=True, text=True, check=True, cwd=ROOT)
    return dict(item.split("=") for item in out.stdout.split())


def test_sparse_features_are_the_same_bits_on_emulated_cpus(model, images, tmp_path):
    save_model(tmp_path / "m.pt", model, ["a", "b", "c"], {})
    np.save(tmp_path / "x.npy", images)
    plain = _probe(EMULATED["plain"], tmp_path / "m.pt", tmp_path / "x.npy")
    avx2 = _probe(EMULATED["avx2"], tmp_path / "m.pt", tmp_path / "x.npy")
    v2 = _probe(X86_64_V2, tmp_path / "m.pt", tmp_path / "x.npy")
    for key in ("sparse_pool2", "sparse_fc"):
        assert plain[key] == avx2[key] == v2[key], key
    here = hashlib.md5(extract_features(model, images, "pool2", sparse_input=True).tobytes()).hexdigest()[:12]
    assert here == plain["sparse_pool2"]  # a loaded model gives the trained one's bytes
    from numpy._core._multiarray_umath import __cpu_features__ as features

    if features.get("AVX512_SKX"):  # the knobs took effect: numpy's own exp changed its bits
        assert plain["numpy_exp"] != avx2["numpy_exp"]
