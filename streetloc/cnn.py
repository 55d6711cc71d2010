"""The 12-layer localization CNN of the paper's Table I, its training and its features.

Layers (Table I): 1 image input 224×224×3 with zero-centre normalisation
(the training set's mean image is subtracted); 2 conv 16 × 3×3, stride 1,
padding 1; 3 batch norm; 4 ReLU; 5 max-pool 4×4 stride 4 (→ 56×56×16); 6 conv
32 × 3×3, padding 1; 7 batch norm; 8 ReLU; 9 max-pool 4×4 stride 4
(→ 14×14×32 = 6272); 10 fully connected n_classes × 6272; 11 softmax; 12 class
output (cross-entropy on the logits, which applies the softmax). Trained with
SGD with momentum, deterministically on the CPU, with kernels whose results do not
depend on which x86-64 CPU runs them (``streetloc.exacttorch``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from streetloc.exacttorch import torch

FEATURE_LAYERS = ("pool2", "fc")


class LocalizationCNN(nn.Module):
    def __init__(self, n_classes: int, mean_image: torch.Tensor | None = None) -> None:
        super().__init__()
        self.register_buffer("mean_image", torch.zeros(3, 224, 224) if mean_image is None else mean_image)
        self.features = nn.Sequential(
            nn.Conv2d(3, 16, 3, stride=1, padding=1), nn.BatchNorm2d(16), nn.ReLU(),
            nn.MaxPool2d(4, stride=4),
            nn.Conv2d(16, 32, 3, stride=1, padding=1), nn.BatchNorm2d(32), nn.ReLU(),
            nn.MaxPool2d(4, stride=4),
        )
        self.fc = nn.Linear(32 * 14 * 14, n_classes)

    def pool2(self, x: torch.Tensor) -> torch.Tensor:
        """The 6272-d output of the second max-pool (flattened)."""
        return self.features(x - self.mean_image).flatten(1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Class logits; the softmax of layer 11 is applied by the loss or by the caller."""
        return self.fc(self.pool2(x))


def images_to_tensor(images: np.ndarray) -> torch.Tensor:
    """(n, 224, 224, 3) uint8 → (n, 3, 224, 224) float32 in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(images.transpose(0, 3, 1, 2))).float().div_(255.0)


@dataclass(frozen=True)
class TrainConfig:
    epochs: int
    batch_size: int
    learning_rate: float
    momentum: float
    seed: int
    threads: int


def set_deterministic(seed: int, threads: int) -> None:
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)


def train_cnn(images: np.ndarray, labels: np.ndarray, n_classes: int, cfg: TrainConfig
              ) -> tuple[LocalizationCNN, list[dict]]:
    """Train on (n, 224, 224, 3) uint8 images; returns the model and the per-iteration curve."""
    set_deterministic(cfg.seed, cfg.threads)
    x = images_to_tensor(images)
    y = torch.from_numpy(labels.astype(np.int64))
    # Channels-last memory: ATen's im2col convolutions read it a little faster.
    model = LocalizationCNN(n_classes, x.mean(dim=0)).to(memory_format=torch.channels_last)
    opt = torch.optim.SGD(model.parameters(), lr=cfg.learning_rate, momentum=cfg.momentum)
    gen = torch.Generator().manual_seed(cfg.seed)
    curve, iteration = [], 0
    model.train()
    for epoch in range(cfg.epochs):
        order = torch.randperm(len(x), generator=gen)
        for start in range(0, len(x), cfg.batch_size):
            idx = order[start:start + cfg.batch_size]
            opt.zero_grad()
            logits = model(x[idx].contiguous(memory_format=torch.channels_last))
            loss = nn.functional.cross_entropy(logits, y[idx])
            loss.backward()
            opt.step()
            iteration += 1
            acc = (logits.argmax(1) == y[idx]).float().mean().item()
            curve.append({"iteration": iteration, "epoch": epoch + 1, "loss": round(loss.item(), 6),
                          "accuracy": round(acc, 6)})
    model.eval()
    return model, curve


def inference_network(model: LocalizationCNN) -> nn.Sequential:
    """The evaluation-mode feature layers with each batch norm folded into its
    convolution and channels-last memory: the same function, faster on the CPU."""
    f = copy.deepcopy(model.features).eval()
    fused = nn.Sequential(fuse_conv_bn_eval(f[0], f[1]), f[2], f[3],
                          fuse_conv_bn_eval(f[4], f[5]), f[6], f[7])
    return fused.to(memory_format=torch.channels_last)


@torch.inference_mode()
def extract_features(model: LocalizationCNN, images: np.ndarray, layer: str = "pool2",
                     batch_size: int = 64, network: nn.Sequential | None = None) -> np.ndarray:
    """Features of (n, 224, 224, 3) uint8 images from ``pool2`` (6272-d) or ``fc`` (n_classes).

    Pass ``network`` (from :func:`inference_network`) to reuse it across calls.
    """
    if layer not in FEATURE_LAYERS:
        raise ValueError(f"layer must be one of {FEATURE_LAYERS}, got {layer!r}")
    model.eval()
    net = inference_network(model) if network is None else network
    out = []
    for start in range(0, len(images), batch_size):
        x = (images_to_tensor(images[start:start + batch_size]) - model.mean_image).contiguous(
            memory_format=torch.channels_last)
        feats = net(x).flatten(1)
        out.append((feats if layer == "pool2" else model.fc(feats)).numpy())
    return np.concatenate(out) if out else np.zeros((0, 6272 if layer == "pool2" else model.fc.out_features))


def save_model(path, model: LocalizationCNN, classes: list, meta: dict) -> None:
    torch.save({"state_dict": model.state_dict(), "classes": classes, "meta": meta}, path)


def load_model(path) -> tuple[LocalizationCNN, list, dict]:
    blob = torch.load(path, map_location="cpu", weights_only=False)
    model = LocalizationCNN(len(blob["classes"]))
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model, blob["classes"], blob["meta"]
