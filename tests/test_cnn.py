import copy

import numpy as np
import torch

from streetloc.cnn.network import (
    LocalizationCNN,
    TrainConfig,
    extract_features,
    load_model,
    save_model,
    train_cnn,
)


def test_activation_shapes_and_learnables_match_table_1():
    model = LocalizationCNN(4)
    x = torch.zeros(2, 3, 224, 224)
    shapes = []
    h = x
    for layer in model.features:
        h = layer(h)
        shapes.append(tuple(h.shape[1:]))
    assert shapes == [(16, 224, 224), (16, 224, 224), (16, 224, 224), (16, 56, 56),
                      (32, 56, 56), (32, 56, 56), (32, 56, 56), (32, 14, 14)]
    conv1, bn1, _, _, conv2, bn2, _, _ = model.features
    assert tuple(conv1.weight.shape) == (16, 3, 3, 3) and tuple(conv1.bias.shape) == (16,)
    assert conv1.stride == (1, 1) and conv1.padding == (1, 1)
    assert tuple(bn1.weight.shape) == (16,) and tuple(bn1.bias.shape) == (16,)
    assert tuple(conv2.weight.shape) == (32, 16, 3, 3) and tuple(conv2.bias.shape) == (32,)
    assert tuple(bn2.weight.shape) == (32,)
    assert tuple(model.fc.weight.shape) == (4, 6272) and tuple(model.fc.bias.shape) == (4,)
    assert model(x).shape == (2, 4) and model.pool2(x).shape == (2, 6272)
    learnables = sum(p.numel() for p in model.parameters())
    assert learnables == (3 * 3 * 3 * 16 + 16) + 2 * 16 + (3 * 3 * 16 * 32 + 32) + 2 * 32 + (4 * 6272 + 4)


def _toy(n: int = 48):
    rng = np.random.default_rng(0)
    labels = np.arange(n) % 2
    images = rng.integers(0, 40, (n, 224, 224, 3), dtype=np.uint8)
    images[labels == 1, :112] += 120  # class 1: bright top half
    return images, labels


def test_training_is_deterministic_and_learns(tmp_path):
    images, labels = _toy()
    cfg = TrainConfig(epochs=3, batch_size=16, learning_rate=0.01, momentum=0.9, seed=0, threads=1)
    a, curve_a = train_cnn(images, labels, 2, cfg)
    b, curve_b = train_cnn(images, labels, 2, cfg)
    assert curve_a == curve_b and len(curve_a) == 9
    for pa, pb in zip(a.state_dict().values(), b.state_dict().values()):
        assert torch.equal(pa, pb)
    assert curve_a[-1]["loss"] < curve_a[0]["loss"]
    torch.testing.assert_close(a.mean_image, torch.from_numpy(images).float().mean(0).permute(2, 0, 1) / 255)
    save_model(tmp_path / "m.pt", a, ["0", "1"], {"x": 1})
    c, classes, meta = load_model(tmp_path / "m.pt")
    assert classes == ["0", "1"] and meta == {"x": 1}
    np.testing.assert_array_equal(extract_features(a, images[:5]), extract_features(c, images[:5]))
    assert extract_features(c, images[:5], "fc").shape == (5, 2)


def _table_1_order_logits(model: LocalizationCNN, x: torch.Tensor) -> torch.Tensor:
    """The logits with the layers run in Table I's order (conv, BN, ReLU, max-pool)."""
    return model.fc(model.features(x - model.mean_image).flatten(1))


def test_training_forward_and_gradients_are_table_1_orders_bit_for_bit():
    """pool2 runs each max-pool before its ReLU; in training mode the logits and every
    gradient equal those of Table I's layer order exactly, on LiDAR-like images whose empty
    pixels make ties in nearly every pooling window."""
    torch.manual_seed(0)
    rng = np.random.default_rng(1)
    images = np.zeros((6, 224, 224, 3), np.uint8)
    occupied = rng.random((6, 224, 224)) < 0.08
    images[occupied] = rng.integers(1, 256, (int(occupied.sum()), 3), dtype=np.uint8)
    x = torch.from_numpy(images.transpose(0, 3, 1, 2).copy()).float() / 255.0
    y = torch.tensor([0, 1, 2, 3, 0, 1])
    model = LocalizationCNN(4, x.mean(0))
    reference = copy.deepcopy(model)
    model.train(), reference.train()
    logits, ref_logits = model(x), _table_1_order_logits(reference, x)
    assert torch.equal(logits, ref_logits)
    torch.nn.functional.cross_entropy(logits, y).backward()
    torch.nn.functional.cross_entropy(ref_logits, y).backward()
    for (name, p), q in zip(model.named_parameters(), reference.parameters()):
        assert torch.equal(p.grad, q.grad), name
    for a, b in zip(model.buffers(), reference.buffers()):  # batch norms' running statistics
        assert torch.equal(a, b)
