"""The 12-layer localization CNN of the paper's Table I, its training and its features.

Layers (Table I): 1 image input 224×224×3 with zero-centre normalisation
(the training set's mean image is subtracted); 2 conv 16 × 3×3, stride 1,
padding 1; 3 batch norm; 4 ReLU; 5 max-pool 4×4 stride 4 (→ 56×56×16); 6 conv
32 × 3×3, padding 1; 7 batch norm; 8 ReLU; 9 max-pool 4×4 stride 4
(→ 14×14×32 = 6272); 10 fully connected n_classes × 6272; 11 softmax; 12 class
output (cross-entropy on the logits, which applies the softmax). Trained with
SGD with momentum, deterministically on the CPU, with kernels whose results do not
depend on which x86-64 CPU runs them (``streetloc.exact.exacttorch``); with ``micro_batch`` a
step runs a few images at a time, batch norm over the whole mini-batch
(``streetloc.cnn.microbatch``), and the images may come from a scratch file
(``streetloc.cnn.training_images``), for memory.

Features (:func:`extract_features`) come from the evaluation-mode layers with the batch norms
folded in, either densely (torch convolutions) or, for LiDAR 2.5D images whose pixels are
mostly 0, with the first convolution evaluated over the non-zero pixels only and the
second over the positions those pixels reach (:class:`SparseInputNetwork`,
``sparse_input=True``): the same function to float rounding, several times faster on such
images (``benchmarks/bench_cnn.py``).
"""

from __future__ import annotations

import copy
import ctypes
from dataclasses import dataclass

import numpy as np
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from streetloc.cnn.microbatch import micro_batch_step
from streetloc.cnn.training_images import ImageStore, MemoryImages
from streetloc.exact.exacttorch import torch

FEATURE_LAYERS = ("pool2", "fc")
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD, M_MMAP_MAX = -1, -3, -4  # glibc's mallopt parameters (malloc.h)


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
        """The 6272-d output of the second max-pool (flattened).

        Each block runs conv → batch norm → max-pool → ReLU: max and ReLU commute (ReLU is
        monotone), so this is Table I's conv → batch norm → ReLU → max-pool with the ReLU, its
        gradient and its saved activation on 16× fewer values; values and gradients are
        Table I order's bit for bit (a pooled value > 0 passes its gradient to the same window
        element either way, one ≤ 0 passes none)."""
        f = self.features
        h = x - self.mean_image
        for conv, bn, relu, pool in ((f[0], f[1], f[2], f[3]), (f[4], f[5], f[6], f[7])):
            h = relu(pool(bn(conv(h))))
        return h.flatten(1)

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
    micro_batch: int = 0  # > 0: each step this many images at a time (streetloc.cnn.microbatch)


# Rows of the mean image computed at a time: the mean over the images is a reduction over
# the outermost axis, whose additions per pixel depend on the image count only, so slabs of
# rows give the whole array's bits (tests/test_microbatch.py) without its float32 copy.
MEAN_SLAB_ROWS = 16


def mean_image(images: ImageStore) -> torch.Tensor:
    """The (3, 224, 224) float32 mean of the images in [0, 1] (Table I's zero-centre
    normalisation), bit for bit ``images_to_tensor(all).mean(dim=0)``."""
    out = torch.empty(3, 224, 224)
    for start in range(0, 224, MEAN_SLAB_ROWS):
        stop = min(start + MEAN_SLAB_ROWS, 224)
        out[:, start:stop] = images_to_tensor(images.rows(start, stop)).mean(dim=0)
    return out


def keep_freed_memory() -> None:
    """Keep freed memory in the process's heap instead of returning it to the system: a
    training step allocates and frees several 400 MB tensors (16 × 224² activations of a
    batch of 128), and glibc maps each afresh, so the kernel zeroes and faults in every page
    again — a third of a step's time (``benchmarks/bench_cnn.py``). Results are unchanged:
    only where the memory comes from. glibc only (``mallopt``); elsewhere a no-op."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(M_MMAP_MAX, 0)  # no mmap'ed blocks: big tensors come from the heap too
        libc.mallopt(M_TRIM_THRESHOLD, 1 << 30)  # and stay there when freed (up to 1 GiB spare)
    except (OSError, AttributeError):
        pass


def return_freed_memory() -> None:
    """The opposite choice, for ``train.micro_batch``, whose point is a small peak: every
    block over 1 MiB is mapped on its own and returned when freed. glibc's default raises
    that threshold to the largest block freed so far, and then tensors of a few tens of MB
    come from the heap, whose freed holes stay in the process (measured: half of a
    micro-batched step's peak RSS). glibc only; elsewhere a no-op."""
    try:
        ctypes.CDLL("libc.so.6").mallopt(M_MMAP_THRESHOLD, 1 << 20)
    except (OSError, AttributeError):
        pass


def set_deterministic(seed: int, threads: int) -> None:
    """Seeded, fixed thread count, deterministic kernels. Deterministic mode also fills every
    new tensor's memory with NaN by default, in case an operation reads memory it did not
    write; none of ours does (outputs are whole), and the fill of ATen's im2col buffers (a
    GB per step at batch 128) took half of a training step's time (``benchmarks/bench_cnn.py``:
    ``pinned`` against ``pinned_filled``, same weights), so it is off. The reproduction tests
    (forced re-run, serial against parallel) would catch an operation that read unwritten
    memory."""
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    torch.utils.deterministic.fill_uninitialized_memory = False


def train_cnn(images: np.ndarray | ImageStore, labels: np.ndarray, n_classes: int, cfg: TrainConfig
              ) -> tuple[LocalizationCNN, list[dict]]:
    """Train on (n, 224, 224, 3) uint8 images (an array or an :class:`ImageStore`, read a
    mini-batch at a time); returns the model and the per-iteration curve."""
    set_deterministic(cfg.seed, cfg.threads)
    if cfg.micro_batch:
        return_freed_memory()
    else:
        keep_freed_memory()
    store = MemoryImages(images) if isinstance(images, np.ndarray) else images
    n = len(store)
    y = torch.from_numpy(labels.astype(np.int64))
    # Contiguous (N, C, H, W) memory: with the heap kept, ATen's im2col convolutions, batch
    # norms and pools step faster on it than on channels-last (benchmarks/bench_cnn.py).
    model = LocalizationCNN(n_classes, mean_image(store))
    opt = torch.optim.SGD(model.parameters(), lr=cfg.learning_rate, momentum=cfg.momentum)
    gen = torch.Generator().manual_seed(cfg.seed)
    curve, iteration = [], 0
    model.train()
    for epoch in range(cfg.epochs):
        order = torch.randperm(n, generator=gen)
        for start in range(0, n, cfg.batch_size):
            idx = order[start:start + cfg.batch_size]
            batch = store.take(idx.numpy())
            opt.zero_grad()
            if cfg.micro_batch:  # the float32 batch made a piece at a time as well
                logits, loss = micro_batch_step(model, lambda piece, b=batch: images_to_tensor(b[piece]),
                                                len(batch), y[idx], cfg.micro_batch)
            else:
                logits = model(images_to_tensor(batch))
                loss = nn.functional.cross_entropy(logits, y[idx])
                loss.backward()
            opt.step()
            iteration += 1
            acc = (logits.argmax(1) == y[idx]).float().mean().item()
            curve.append({"iteration": iteration, "epoch": epoch + 1, "loss": round(loss.item(), 6),
                          "accuracy": round(acc, 6)})
    model.eval()
    return model, curve


class _PoolReLU(nn.Module):
    """Max-pool 4×4 / 4 then ReLU: max and ReLU commute (ReLU is monotone), so the ReLU runs on
    16× fewer values than in Table I's order, with the same result. ``+ 0.0`` after it turns a
    −0 into +0 (IEEE: −0 + +0 = +0), so the sign of a zero does not depend on which operand a
    CPU's vector max returns for ±0."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.is_contiguous():
            n, c, h, w = x.shape
            # Two one-axis maxima over views: faster than max_pool2d on contiguous (N, C, H, W).
            x = x.view(n, c, h, w // 4, 4).amax(4).view(n, c, h // 4, 4, w // 4).amax(3)
        else:
            x = nn.functional.max_pool2d(x, 4, 4)
        return torch.relu_(x).add_(0.0)


def _fused_layers(model: LocalizationCNN) -> tuple[nn.Conv2d, nn.Conv2d]:
    """conv1 and conv2 with their (evaluation-mode) batch norms folded in, contiguous weights:
    a freshly trained model holds channels-last weights and a loaded one contiguous ones, and
    the im2col convolutions' bits depend on the layout, so it is fixed here for both."""
    f = copy.deepcopy(model.features).eval()
    fused = fuse_conv_bn_eval(f[0], f[1]), fuse_conv_bn_eval(f[4], f[5])
    return tuple(c.to(memory_format=torch.contiguous_format) for c in fused)


def _tail(conv2: nn.Conv2d) -> nn.Sequential:
    """conv2 (+ folded BN) → max-pool → ReLU, contiguous memory: ATen's im2col conv2 and the
    pool read (N, C, H, W) faster than channels-last here (``benchmarks/bench_cnn.py``)."""
    return nn.Sequential(conv2, _PoolReLU())


# Padded block grid of the sparse path: conv1's output pixel q (−1 … 224 before the bounds
# check) lies at q + 4 in a 232×232 grid of 58×58 blocks of 4×4 pixels, so every tap's target
# falls in some block without a bounds test; blocks 0 and 57 of each axis are margins whose
# values are discarded, blocks 1…56 are max-pool 1's 56×56 windows.
_SIDE = 224
_GRID = 58
_PAD = 4 * _GRID  # 232
_BLOCKS = _GRID * _GRID
_yy, _xx = np.divmod(np.arange(_PAD * _PAD), _PAD)
_PIXEL_BLOCK = (_yy >> 2) * _GRID + (_xx >> 2)  # padded pixel → its block
_PIXEL_WITHIN = (_yy & 3) * 4 + (_xx & 3)  # padded pixel → its place in the block
# Tap (ky, kx) takes input p to output q = p − (ky − 1, kx − 1): an offset in the padded grid.
_TAP_OFFSET = np.array([(ky - 1) * _PAD + (kx - 1) for ky in range(3) for kx in range(3)])
_ROW = np.dtype((np.void, 64))  # 16 float32 as one item: numpy puts those faster than 2-D rows
del _yy, _xx


# conv2's recomputed output positions are multiplied CONV2_ROWS at a time, the last block
# zero-padded: MKL's GEMM rounds a row otherwise at another row count (measured: from 2 rows
# up), and with one fixed shape a row's result depends on that row only, not on how many
# positions an image changed nor on which others share its block (tests/test_cnn_sparse.py).
CONV2_ROWS = 128
# Padded conv2 input cell (3×3 patch's top-left) → the patch's cells, as (ky, kx) row-major.
_PATCH_OFFSET = np.array([ky * _GRID + kx for ky in range(3) for kx in range(3)])


@dataclass(frozen=True, eq=False)
class SparseInputNetwork:
    """The evaluation-mode feature layers (BN folded) for images that are mostly zero pixels.

    conv1 is linear, and zero padding pads x − m with zeros exactly where it pads x and −m, so
    conv1(x − m) + b = [conv1(−m) + b] + conv1(x). The bracket, ``base``, depends on the model
    only and is computed once, densely (torch conv, MKL pinned). conv1(x) is a sum over the 9
    taps of each non-zero pixel's term x[p,0]·w[:,0,tap] + x[p,1]·w[:,1,tap] + x[p,2]·w[:,2,tap]
    on the output pixel that the tap takes it to; zero pixels add nothing. The terms are added
    onto ``base`` tap after tap in a fixed order, with element-wise IEEE operations only (no
    BLAS, no reductions whose order depends on the SIMD width), so the bits are the same on
    every x86-64 CPU. Max-pool 1 only changes in the 4×4 blocks that some tap reaches; the
    others keep the precomputed ``pool(relu(base))``.

    conv2 (+ BN) is evaluated the same way one level up: each output position is its 3×3×16
    input patch times the (144, 32) weight matrix (one GEMM row, MKL pinned, in blocks of a
    fixed :data:`CONV2_ROWS` rows) plus the bias. A position whose patch holds no changed
    max-pool-1 block has the patch of an empty image, so its value is ``conv2_base``'s,
    precomputed with that same arithmetic; only the others are multiplied (about a tenth of
    the max-pool-1 blocks change on a LiDAR 2.5D image, a quarter of conv2's positions then).
    Max-pool 2 and its ReLU follow element-wise. So every feature is a function of the image
    alone, the same on every x86-64 CPU, and the dense network's to float rounding.
    """

    tap_table: np.ndarray  # (9, 3, 256, 16): [tap, c, v] = (v/255 in float32) · w[:, c, tap]
    base_pixel_major: np.ndarray  # (16, 58·58, 16): base in the padded block grid, [4·iy + ix, block, o]
    base_pooled: np.ndarray  # (58·58, 16): relu(max over each block of base), zeros +0, margins 0
    conv2_matrix: torch.Tensor  # (144, 32): conv2's weights, rows (ky, kx, input channel)
    conv2_bias: np.ndarray  # (32,)
    conv2_base: np.ndarray  # (56·56, 32): conv2 of an empty image's max-pool 1, bias included
    pixel_budget: int = 1 << 12  # non-zero pixels per group of images: keeps the work in cache

    @classmethod
    def from_model(cls, model: LocalizationCNN) -> SparseInputNetwork:
        conv1, conv2 = _fused_layers(model)
        with torch.inference_mode():
            base = conv1(-model.mean_image[None].contiguous())[0]  # (16, 224, 224), bias included
            # x as images_to_tensor makes it (float32 divide), for each of the 256 byte values.
            levels = images_to_tensor(np.arange(256, dtype=np.uint8).reshape(1, 1, 256, 1))[0, 0, 0].numpy()
        w = np.ascontiguousarray(conv1.weight.detach().numpy())  # (16, 3, 3, 3) = [o, c, ky, kx]
        taps = w.reshape(16, 3, 9).transpose(2, 1, 0)[:, :, None, :]  # (9, 3, 1, 16)
        tap_table = np.ascontiguousarray(levels[:, None] * taps)  # one IEEE product per entry
        padded = np.zeros((16, _PAD, _PAD), np.float32)
        padded[:, 4:4 + _SIDE, 4:4 + _SIDE] = base.numpy()
        pixel_major = np.ascontiguousarray(
            padded.reshape(16, _GRID, 4, _GRID, 4).transpose(2, 4, 1, 3, 0).reshape(16, _BLOCKS, 16))
        pooled = _pool_relu(pixel_major)
        _zero_margins(pooled.reshape(1, _GRID, _GRID, 16))  # conv2's zero padding
        w2 = conv2.weight.detach().numpy()  # (32, 16, 3, 3) = [o, c, ky, kx]
        matrix = torch.from_numpy(np.ascontiguousarray(w2.transpose(2, 3, 1, 0).reshape(144, 32)))
        bias = conv2.bias.detach().numpy().copy()
        every = (np.arange(_SIDE // 4)[:, None] * _GRID + np.arange(_SIDE // 4)).reshape(-1)
        conv2_base = _conv2_rows(pooled, every, matrix, bias)
        return cls(tap_table, pixel_major, pooled, matrix, bias, conv2_base)

    def pool1(self, images: np.ndarray) -> np.ndarray:
        """relu(maxpool(conv1(x − m) + b)) of (n, 224, 224, 3) uint8 images, as (n, 56, 56, 16)."""
        return self._pool1_padded(images)[0][:, 1:_GRID - 1, 1:_GRID - 1]

    def _pool1_padded(self, images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Max-pool 1 (after its ReLU) of the images zero-padded by one block, (n, 58, 58, 16)
        (conv2's input), and which blocks differ from an empty image's (n, 58, 58) bool."""
        if images.dtype != np.uint8 or images.shape[1:] != (_SIDE, _SIDE, 3):
            raise ValueError(f"expected (n, 224, 224, 3) uint8 images, got {images.shape} {images.dtype}")
        images = np.ascontiguousarray(images)
        n = len(images)
        out = np.empty((n, _BLOCKS, 16), np.float32)
        out[:] = self.base_pooled
        touched = np.zeros((n, _GRID, _GRID), bool)
        occupied = (images[..., 0] | images[..., 1] | images[..., 2]) != 0
        counts = occupied.reshape(n, -1).sum(1)
        start = 0
        while start < n:  # groups of whole images of at most pixel_budget pixels (or one image)
            stop, total = start + 1, counts[start]
            while stop < n and total + counts[stop] <= self.pixel_budget:
                total += counts[stop]
                stop += 1
            self._add_pixels(images[start:stop], occupied[start:stop], out[start:stop], touched[start:stop])
            start = stop
        out = out.reshape(n, _GRID, _GRID, 16)
        _zero_margins(out)  # taps reach conv1 pixels −1 and 224, outside the image: not pooled
        touched[:, [0, -1]] = False
        touched[:, :, [0, -1]] = False
        return out, touched

    def _add_pixels(self, images: np.ndarray, occupied: np.ndarray, out: np.ndarray,
                    touched_out: np.ndarray) -> None:
        """Rewrite, in ``out`` (g, 58·58, 16), the blocks that the images' non-zero pixels reach
        (marked in ``touched_out``, (g, 58, 58))."""
        g = len(images)
        flat = np.flatnonzero(occupied)
        if not len(flat):
            return
        image, pixel = np.divmod(flat, _SIDE * _SIDE)
        py, px = np.divmod(pixel, _SIDE)
        local = (py + 4) * _PAD + (px + 4)  # in the image's padded grid
        padded = image * (_PAD * _PAD) + local  # in the group's padded grids
        v0, v1, v2 = np.take(images.reshape(-1, 3), flat, axis=0).T.astype(np.intp, order="C")
        # Output pixels reached by some tap: the occupancy dilated by the 3×3 kernel; its blocks.
        occupied_padded = np.zeros((g, _PAD, _PAD), bool)
        occupied_padded.reshape(-1)[padded] = True
        reach = _dilate_3x3(occupied_padded)
        rows4 = reach.view(np.uint32).reshape(g, _GRID, 4, _GRID) != 0  # any of 4 pixels in a row
        touched = rows4[:, :, 0] | rows4[:, :, 1] | rows4[:, :, 2] | rows4[:, :, 3]
        touched_out[:] = touched
        blocks = np.flatnonzero(touched)
        n_blocks = len(blocks)
        slot = np.zeros(g * _BLOCKS, np.intp)
        slot[blocks] = np.arange(n_blocks)
        # acc holds the touched blocks pixel-major, (16 places in a block, block, channel), so that
        # the pool's maxima run over contiguous halves. Each tap's target pixel → its row of acc:
        target = local[None] - _TAP_OFFSET[:, None]  # (9, P) in the image's padded grid
        tap_rows = np.take(slot, (image * _BLOCKS)[None] + np.take(_PIXEL_BLOCK, target))
        tap_rows += np.take(_PIXEL_WITHIN, target) * n_blocks
        acc = np.take(self.base_pixel_major, blocks % _BLOCKS, axis=1)  # base of the touched blocks
        rows = acc.reshape(-1, 16)
        rows_void = rows.view(_ROW).reshape(-1)  # one 16-float row as one item: a fast put
        for tap, row in enumerate(tap_rows):  # fixed order; for one tap p → q is injective, so
            table = self.tap_table[tap]       # each update is exact whatever the order
            term = np.take(table[0], v0, axis=0)  # x0·w0 + x1·w1 + x2·w2, left to right
            term += np.take(table[1], v1, axis=0)
            term += np.take(table[2], v2, axis=0)
            value = np.take(rows, row, axis=0)
            value += term
            np.put(rows_void, row, value.view(_ROW).reshape(-1))
        np.put(out.reshape(-1, 16).view(_ROW).reshape(-1), blocks, _pool_relu(acc).view(_ROW).reshape(-1))

    def conv2_pool2(self, pool1: np.ndarray, touched: np.ndarray) -> np.ndarray:
        """relu(maxpool(conv2(pool1) + b)) as (n, 14, 14, 32), from ``_pool1_padded``'s output."""
        n = len(pool1)
        side = _SIDE // 4
        # Positions whose 3×3 patch (padded cells y…y+2, x…x+2) holds a changed block.
        image, y, x = np.nonzero(_dilate_3x3(touched)[:, 1:_GRID - 1, 1:_GRID - 1])
        out = np.empty((n, side * side, 32), np.float32)
        out[:] = self.conv2_base
        if len(image):
            cells = image * _BLOCKS + y * _GRID + x  # each patch's top-left cell
            values = _conv2_rows(pool1.reshape(-1, 16), cells, self.conv2_matrix, self.conv2_bias)
            out.reshape(-1, 32)[image * (side * side) + y * side + x] = values
        # Max-pool 2 as maxima of contiguous slices (max is exact in any order): over the 4 rows
        # of each window, then over its 4 columns.
        rows = out.reshape(n, side // 4, 4, side * 32)
        r = [rows[:, :, i] for i in range(4)]
        h = np.maximum(np.maximum(r[0], r[1]), np.maximum(r[2], r[3]))
        c = [h.reshape(n, side // 4, side // 4, 4, 32)[:, :, :, i] for i in range(4)]
        h = np.maximum(np.maximum(c[0], c[1]), np.maximum(c[2], c[3]))
        np.maximum(h, np.float32(0), out=h)
        h += np.float32(0)  # every zero +0 (a vector max may return either zero)
        return h

    def __call__(self, images: np.ndarray) -> torch.Tensor:
        """pool2 features (n, 6272) of (n, 224, 224, 3) uint8 images, in torch's (C, H, W) order."""
        pooled = self.conv2_pool2(*self._pool1_padded(images))
        return torch.from_numpy(np.ascontiguousarray(pooled.transpose(0, 3, 1, 2))).flatten(1)


def _dilate_3x3(mask: np.ndarray) -> np.ndarray:
    """(…, h, w) bool masks dilated by a 3×3 square (no wrap-around), as a new array."""
    wide = mask.copy()
    wide[..., 1:] |= mask[..., :-1]
    wide[..., :-1] |= mask[..., 1:]
    out = wide.copy()
    out[..., 1:, :] |= wide[..., :-1, :]
    out[..., :-1, :] |= wide[..., 1:, :]
    return out


def _zero_margins(grid: np.ndarray) -> None:
    """Zero the outer ring of blocks of (n, 58, 58, c) grids, in place."""
    grid[:, [0, -1]] = 0.0
    grid[:, :, [0, -1]] = 0.0


def _conv2_rows(cells_padded: np.ndarray, cells: np.ndarray, matrix: torch.Tensor,
                bias: np.ndarray) -> np.ndarray:
    """conv2 + bias at the positions whose 3×3 patches start at ``cells`` of the padded
    (…·58·58, 16) max-pool-1 rows: (len(cells), 32), multiplied :data:`CONV2_ROWS` at a time."""
    flat = cells_padded.reshape(-1, 16)
    n = len(cells)
    blocks = -(-n // CONV2_ROWS)
    patches = np.zeros((blocks * CONV2_ROWS, 144), np.float32)
    rows16 = np.ascontiguousarray(flat).view(_ROW).reshape(-1)  # a 16-float row as one item: a fast take
    patches[:n] = np.take(rows16, cells[:, None] + _PATCH_OFFSET).view(np.float32).reshape(n, 144)
    rows = torch.from_numpy(patches)
    out = torch.empty(blocks * CONV2_ROWS, 32)
    for b in range(blocks):
        block = slice(b * CONV2_ROWS, (b + 1) * CONV2_ROWS)
        torch.mm(rows[block], matrix, out=out[block])
    values = out[:n].numpy()
    values += bias  # element-wise, after the product (MKL's fused bias would round otherwise)
    return values


def _pool_relu(pixel_major: np.ndarray) -> np.ndarray:
    """relu(max over axis 0) of blocks stored (16 places, B, 16 channels). Max is exact in any
    order (here a halving tree over contiguous operands); + 0 makes every zero +0, so that the
    result does not hang on how a CPU's vector max treats ±0."""
    m = np.maximum(pixel_major[:8], pixel_major[8:])
    m = np.maximum(m[:4], m[4:])
    m = np.maximum(m[:2], m[2:])
    pooled = np.maximum(m[0], m[1])
    np.maximum(pooled, np.float32(0), out=pooled)
    pooled += np.float32(0)
    return pooled


def inference_network(model: LocalizationCNN, sparse_input: bool = False
                      ) -> nn.Sequential | SparseInputNetwork:
    """The evaluation-mode feature layers with each batch norm folded into its convolution,
    the ReLUs after the pools (they commute) and contiguous memory: the same function, faster
    on the CPU (ATen's im2col conv1 reads (N, C, H, W) about 1.5× faster than channels-last).
    ``sparse_input``: the :class:`SparseInputNetwork` of the model instead."""
    if sparse_input:
        return SparseInputNetwork.from_model(model)
    conv1, conv2 = _fused_layers(model)
    return nn.Sequential(conv1, _PoolReLU(), *_tail(conv2))


def _fc(fc: nn.Linear, feats: torch.Tensor) -> torch.Tensor:
    """``fc`` of a batch of pool2 rows. A single row goes through as two (itself twice): MKL
    rounds a one-row product (its GEMV kernel) otherwise than a GEMM, and an image's logits
    should not depend on how many images came with it."""
    return fc(feats.repeat(2, 1))[:1] if len(feats) == 1 else fc(feats)


@torch.inference_mode()
def extract_features(model: LocalizationCNN, images: np.ndarray, layer: str = "pool2",
                     batch_size: int = 64, network: nn.Sequential | SparseInputNetwork | None = None,
                     sparse_input: bool = False) -> np.ndarray:
    """Features of (n, 224, 224, 3) uint8 images from ``pool2`` (6272-d) or ``fc`` (n_classes).

    Pass ``network`` (from :func:`inference_network`, with the same ``sparse_input``) to reuse
    it across calls. ``sparse_input=True`` evaluates conv1 over the non-zero pixels only and
    conv2 where they reach (:class:`SparseInputNetwork`): the same features to float rounding
    (not the dense path's bits), bit for bit the same on every x86-64 CPU and whatever the
    batch; several times faster on LiDAR 2.5D images (1–10 % of the pixels non-zero), slower
    than the dense path beyond ~30 %.
    """
    if layer not in FEATURE_LAYERS:
        raise ValueError(f"layer must be one of {FEATURE_LAYERS}, got {layer!r}")
    if network is not None and isinstance(network, SparseInputNetwork) != sparse_input:
        raise ValueError(f"network is a {type(network).__name__}, but sparse_input={sparse_input}")
    if any(m.training for m in model.modules()):  # eval() walks every module: only when needed
        model.eval()
    net = inference_network(model, sparse_input) if network is None else network
    out = []
    for start in range(0, len(images), batch_size):
        batch = images[start:start + batch_size]
        feats = net(batch) if sparse_input else net(images_to_tensor(batch) - model.mean_image).flatten(1)
        out.append((feats if layer == "pool2" else _fc(model.fc, feats)).numpy())
    return np.concatenate(out) if out else np.zeros((0, 6272 if layer == "pool2" else model.fc.out_features))


def save_model(path, model: LocalizationCNN, classes: list, meta: dict) -> None:
    torch.save({"state_dict": model.state_dict(), "classes": classes, "meta": meta}, path)


def load_model(path) -> tuple[LocalizationCNN, list, dict]:
    blob = torch.load(path, map_location="cpu", weights_only=False)
    model = LocalizationCNN(len(blob["classes"]))
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model, blob["classes"], blob["meta"]
