"""The micro-batched training step (``train.micro_batch``) and the streamed training images
(``train.stream_images``): the whole-batch step's function, its bytes independent of the CPU."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from torch import nn

from streetloc.cnn.microbatch import channel_sums, micro_batch_step
from streetloc.cnn.network import (
    LocalizationCNN,
    TrainConfig,
    images_to_tensor,
    mean_image,
    set_deterministic,
    train_cnn,
)
from streetloc.cnn.training_images import MemoryImages, ScratchFileImages
from streetloc.exact.exacttorch import torch

try:
    from test_cnn_sparse import sparse_images
    from test_exactmath import EMULATED
except ImportError:  # pragma: no cover
    from tests.test_cnn_sparse import sparse_images
    from tests.test_exactmath import EMULATED

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def batch() -> tuple[np.ndarray, np.ndarray]:
    """Ten LiDAR-like images and a dense one. Without the dense one a third of the pixels are
    empty in every image; there the centred input is 0, conv1's output its bias, which is
    the batch's mean (the centred images sum to 0), and ReLU's decision is rounding's — an
    exact tie that either step may break either way."""
    rng = np.random.default_rng(3)
    dense = rng.integers(0, 256, (1, 224, 224, 3), dtype=np.uint8)
    return np.concatenate([sparse_images(10, seed=4), dense]), rng.integers(0, 3, 11)


def _whole_and_micro(images: np.ndarray, labels: np.ndarray, micro: int):
    set_deterministic(0, 1)
    x, y = images_to_tensor(images), torch.from_numpy(labels.astype(np.int64))
    whole = LocalizationCNN(3, x.mean(dim=0))
    whole.train()
    micro_model = copy.deepcopy(whole)
    logits_w = whole(x)
    loss_w = nn.functional.cross_entropy(logits_w, y)
    loss_w.backward()
    logits_m, loss_m = micro_batch_step(micro_model, lambda piece: x[piece], len(x), y, micro)
    return (whole, logits_w.detach(), loss_w.detach()), (micro_model, logits_m, loss_m)


@pytest.mark.parametrize("micro", [1, 4, 11, 32])
def test_micro_batch_step_is_the_whole_batch_step(batch, micro):
    """Loss, logits, every gradient and the batch norms' running statistics as the whole-batch
    step leaves them, to float rounding, whatever the pieces (uneven, one image, all)."""
    (whole, logits_w, loss_w), (micro_model, logits_m, loss_m) = _whole_and_micro(*batch, micro)
    torch.testing.assert_close(logits_m, logits_w, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(loss_m, loss_w, rtol=1e-6, atol=1e-6)
    grads_w = dict(whole.named_parameters())
    for (name, pw), pm in zip(grads_w.items(), micro_model.parameters()):
        if name in ("features.0.bias", "features.4.bias"):
            # A conv bias before a batch norm has a zero gradient in exact arithmetic: both
            # sides are rounding, far below the conv weights' gradient.
            floor = 1e-4 * grads_w[name.replace("bias", "weight")].grad.abs().max().item()
            assert pm.grad.abs().max().item() < floor and pw.grad.abs().max().item() < floor, name
            continue
        atol = 1e-5 * pw.grad.abs().max().item()
        torch.testing.assert_close(pm.grad, pw.grad, rtol=1e-4, atol=atol, msg=name)
    for (name, bw), bm in zip(whole.named_buffers(), micro_model.buffers()):
        torch.testing.assert_close(bm, bw, rtol=1e-5, atol=1e-7, msg=name)


def test_micro_batch_step_catches_a_wrong_batch_norm(batch):
    """The comparison above can fail: per-piece statistics (plain gradient accumulation over
    pieces) are not the whole batch's step."""
    images, labels = batch
    set_deterministic(0, 1)
    x, y = images_to_tensor(images), torch.from_numpy(labels.astype(np.int64))
    whole = LocalizationCNN(3, x.mean(dim=0))
    whole.train()
    pieces = copy.deepcopy(whole)
    nn.functional.cross_entropy(whole(x), y).backward()
    for part in (slice(0, 4), slice(4, 11)):
        (nn.functional.cross_entropy(pieces(x[part]), y[part]) * (part.stop - part.start) / len(x)).backward()
    grad_w, grad_p = whole.features[0].weight.grad, pieces.features[0].weight.grad
    assert not torch.allclose(grad_p, grad_w, rtol=1e-4, atol=1e-5 * grad_w.abs().max().item())


def test_channel_sums():
    t = torch.arange(2 * 3 * 4 * 5, dtype=torch.float32).reshape(2, 3, 4, 5)
    assert channel_sums(t).dtype == torch.float64
    np.testing.assert_array_equal(channel_sums(t).numpy(), t.double().sum(dim=(0, 2, 3)).numpy())


def test_training_with_micro_batches_follows_whole_batch_training(batch):
    """Two epochs: the weights stay within float rounding's drift of the whole-batch run's."""
    images, labels = batch
    cfg = TrainConfig(epochs=2, batch_size=8, learning_rate=0.01, momentum=0.9, seed=0, threads=1)
    whole, curve_w = train_cnn(images, labels, 3, cfg)
    micro, curve_m = train_cnn(images, labels, 3, TrainConfig(**{**cfg.__dict__, "micro_batch": 3}))
    for a, b in zip(curve_w, curve_m):
        assert a["loss"] == pytest.approx(b["loss"], abs=1e-4)
    for (name, a), b in zip(whole.state_dict().items(), micro.state_dict().values()):
        torch.testing.assert_close(b.float(), a.float(), rtol=1e-3, atol=1e-5, msg=name)


def test_mean_image_is_the_whole_arrays_mean(batch):
    images, _ = batch
    many = np.concatenate([images] * 23)  # 253 images: not a multiple of anything
    expected = images_to_tensor(many).mean(dim=0)
    assert torch.equal(mean_image(MemoryImages(many)), expected)


def test_streamed_images_give_the_same_bytes_and_weights(batch, tmp_path):
    images, labels = batch
    store = ScratchFileImages.write(tmp_path / "images.u8", iter(images))
    assert len(store) == len(images)
    order = np.array([10, 0, 3, 3, 7])
    np.testing.assert_array_equal(store.take(order), images[order])
    np.testing.assert_array_equal(store.rows(5, 21), images[:, 5:21])
    cfg = TrainConfig(epochs=2, batch_size=4, learning_rate=0.01, momentum=0.9, seed=0, threads=1)
    a, curve_a = train_cnn(images, labels, 3, cfg)
    b, curve_b = train_cnn(store, labels, 3, cfg)
    assert curve_a == curve_b
    for x, y in zip(a.state_dict().values(), b.state_dict().values()):
        assert torch.equal(x, y)


def test_scratch_file_checks_its_size(tmp_path):
    path = tmp_path / "bad.u8"
    path.write_bytes(b"\0" * 1000)
    with pytest.raises(ValueError, match="bad.u8: 1000 bytes"):
        ScratchFileImages(path, 1)
    with pytest.raises(ValueError, match="image 0"):
        ScratchFileImages.write(tmp_path / "x.u8", iter([np.zeros((224, 224), np.uint8)]))


PROBE = r"""
import hashlib, sys, numpy as np
from streetloc.cnn.network import TrainConfig, train_cnn
images, labels = np.load(sys.argv[1]), np.load(sys.argv[2])
model, _ = train_cnn(images, labels, 3, TrainConfig(2, 8, 0.01, 0.9, 0, 2, micro_batch=3))
print(hashlib.sha256(b"".join(v.numpy().tobytes() for v in model.state_dict().values())).hexdigest())
"""


def test_micro_batch_weights_are_the_same_bits_on_emulated_cpus(batch, tmp_path):
    images, labels = batch
    np.save(tmp_path / "x.npy", images)
    np.save(tmp_path / "y.npy", labels)
    digests = {}
    for name, overrides in EMULATED.items():
        env = {**os.environ, "PYTHONPATH": str(ROOT), **overrides}
        out = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "x.npy"), str(tmp_path / "y.npy")],
                             env=env, capture_output=True, text=True, check=True, cwd=ROOT)
        digests[name] = out.stdout.strip().splitlines()[-1]
    assert len(set(digests.values())) == 1, digests


def test_train_source_streams_the_same_cnn(batch, tmp_path):
    """``train.stream_images`` (the scratch file written from the PNGs) trains the CNN that
    the images held in memory train, bit for bit."""
    import cv2
    import pandas as pd

    from streetloc.cnn.training import train_source
    from streetloc.config.params import TrainParams

    images, labels = batch
    (tmp_path / "lidar25d").mkdir()
    for i, img in enumerate(images):
        cv2.imwrite(str(tmp_path / "lidar25d" / f"{i:06d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    rows = pd.DataFrame({"frame": np.arange(len(images))})
    base = TrainParams(epochs=1, batch_size=4, threads=1)
    held, _ = train_source(base, tmp_path, rows, "lidar25d", labels, 3)
    streamed, _ = train_source(base.model_copy(update={"stream_images": True}), tmp_path, rows, "lidar25d",
                               labels, 3)
    for a, b in zip(held.state_dict().values(), streamed.state_dict().values()):
        assert torch.equal(a, b)
