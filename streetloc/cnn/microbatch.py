"""A training step of the Table I CNN that holds only a few images' activations at a time
(``train.micro_batch``), for memory: at the paper's mini-batch of 128 at 224², conv1's
output alone is 411 MB and a whole-batch step peaks at about 3 GiB.

The step computes what the whole-batch step computes — the same loss, gradients and
running statistics, to float rounding (``tests/test_microbatch.py``) — not an accumulation
of smaller batches: batch norm normalises with the whole mini-batch's statistics (Ioffe &
Szegedy 2015, Alg. 1), and its backward pass couples every image of it (their §3). So each
block (conv → batch norm → ReLU → max-pool 4×4 / 4) runs in passes over pieces of
``micro_batch`` images, as synchronised batch norm does over devices:

1. statistics: each piece's convolution, its per-channel sum and sum of squares (float64);
2. output: each piece again, normalised with the whole batch's mean and biased variance,
   ReLU, max-pool, keeping the pooled values, the pool's argmax and x̂ there;
3. backward, from the pooled gradient g alone: dy (the gradient at the batch norm's output)
   is non-zero only at the argmax of a window whose pooled value is positive, so the two
   per-channel sums batch norm's backward needs, Σdy and Σdy·x̂, come from pooled-size
   arrays; then each piece's convolution once more, its output gradient
   dz = γ/σ · (dy − Σdy/N − x̂·Σ(dy·x̂)/N), and autograd from there to the convolution's
   weights and its input.

conv1 runs three times per step instead of once (the time this costs:
``benchmarks/bench_cnn.py --part micro``). Per-channel sums are two "vertical" reductions
(the summed axis outermost), whose order of additions depends on the array's shape only,
not on the CPU's vector width. Written here because torch's synchronised batch norm runs
on CUDA process groups only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from torch import nn

from streetloc.exact.exacttorch import torch


def channel_sums(t: torch.Tensor) -> torch.Tensor:
    """(n, C, H, W) → the (C,) float64 sums over n, H and W, in an order fixed by the shape:
    over the few images in float32, then over the pixels in float64."""
    per_pixel = t.sum(dim=0).to(torch.float64)  # (C, H, W), the summed axis outermost
    return per_pixel.reshape(per_pixel.shape[0], -1).T.contiguous().sum(dim=0)


@dataclass
class _BlockForward:
    """What a block's forward pass leaves for its backward pass (all pooled-size)."""

    pooled: torch.Tensor  # (B, C, h, w) ReLU(max-pool(BN(conv(u))))
    argmax: torch.Tensor  # (B, C, h, w) int32: flat index within the (H, W) plane
    xhat_at: torch.Tensor  # (B, C, h, w) the normalised conv output at the argmax
    mean: torch.Tensor  # (C,) float32
    invstd: torch.Tensor  # (C,) float32
    count: int  # B·H·W


Inputs = Callable[[slice], torch.Tensor]  # a piece of the block's input, made when needed


class BatchNormBlock:
    """conv → batch norm (training mode) → ReLU → max-pool, in pieces of ``micro_batch`` images."""

    def __init__(self, conv: nn.Conv2d, bn: nn.BatchNorm2d, pool: int, micro_batch: int) -> None:
        self.conv, self.bn, self.pool, self.micro_batch = conv, bn, pool, micro_batch

    def _pieces(self, n: int) -> list[slice]:
        return [slice(s, min(s + self.micro_batch, n)) for s in range(0, n, self.micro_batch)]

    @torch.no_grad()
    def forward(self, inputs: Inputs, n: int) -> _BlockForward:
        conv, bn = self.conv, self.bn
        sums = sq_sums = None
        for piece in self._pieces(n):
            z = conv(inputs(piece))
            s, q = channel_sums(z), channel_sums(z.mul_(z))
            sums, sq_sums = (s, q) if sums is None else (sums + s, sq_sums + q)
            h, w = z.shape[2:]
        count = n * h * w
        mean64 = sums / count
        var64 = torch.clamp(sq_sums / count - mean64 * mean64, min=0.0)  # biased: normalisation
        # Running statistics as nn.BatchNorm2d keeps them (unbiased variance, momentum).
        m = bn.momentum
        bn.running_mean.mul_(1.0 - m).add_((m * mean64).to(torch.float32))
        bn.running_var.mul_(1.0 - m).add_((m * var64 * count / max(count - 1, 1)).to(torch.float32))
        bn.num_batches_tracked.add_(1)
        mean = mean64.to(torch.float32)
        invstd = (1.0 / torch.sqrt(var64 + bn.eps)).to(torch.float32)
        scale = (bn.weight * invstd)[:, None, None]
        shift = (bn.bias - mean * bn.weight * invstd)[:, None, None]
        shape = (n, conv.out_channels, h // self.pool, w // self.pool)
        fwd = _BlockForward(torch.empty(shape), torch.empty(shape, dtype=torch.int32), torch.empty(shape),
                            mean, invstd, count)
        for piece in self._pieces(n):
            z = conv(inputs(piece))
            y = torch.relu_(torch.mul(z, scale).add_(shift))
            o, idx = nn.functional.max_pool2d(y, self.pool, self.pool, return_indices=True)
            del y
            z_at = z.flatten(2).gather(2, idx.flatten(2)).view_as(o)
            fwd.pooled[piece] = o
            fwd.argmax[piece] = idx
            fwd.xhat_at[piece] = (z_at - mean[:, None, None]) * invstd[:, None, None]
        return fwd

    def backward(self, inputs: Inputs, fwd: _BlockForward, grad_pooled: torch.Tensor,
                 input_grad: bool) -> torch.Tensor | None:
        """Accumulate the block's parameter gradients from the pooled output's gradient;
        returns the input's gradient when ``input_grad``."""
        bn = self.bn
        dy_at = grad_pooled * (fwd.pooled > 0)  # ReLU passes where its output is positive
        sum_dy, sum_dy_xhat = channel_sums(dy_at), channel_sums(dy_at * fwd.xhat_at)
        for param, grad in ((bn.weight, sum_dy_xhat), (bn.bias, sum_dy)):
            grad = grad.to(torch.float32)
            param.grad = grad if param.grad is None else param.grad + grad
        coef = (bn.weight.detach() * fwd.invstd)[:, None, None]
        mean_dy = (sum_dy / fwd.count).to(torch.float32)[:, None, None]
        mean_dy_xhat = (sum_dy_xhat / fwd.count).to(torch.float32)[:, None, None]
        grad_input = None
        for piece in self._pieces(len(dy_at)):
            u = inputs(piece).detach().requires_grad_(input_grad)
            z = self.conv(u)
            with torch.no_grad():
                n, c, h, w = z.shape
                dz = torch.zeros(n, c, h * w).scatter_(2, fwd.argmax[piece].flatten(2).long(),
                                                       dy_at[piece].flatten(2)).view(n, c, h, w)
                xhat = (z - fwd.mean[:, None, None]).mul_(fwd.invstd[:, None, None])
                dz.sub_(mean_dy).sub_(xhat.mul_(mean_dy_xhat)).mul_(coef)
                del xhat
            z.backward(dz)
            if input_grad:
                if grad_input is None:
                    grad_input = torch.empty((len(dy_at), *u.shape[1:]))
                grad_input[piece] = u.grad
        return grad_input


def micro_batch_step(model: nn.Module, images: Inputs, n: int, y: torch.Tensor, micro_batch: int
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """One training step's forward and backward pass of a ``LocalizationCNN`` in training
    mode on a mini-batch of ``n`` images, ``images(piece)`` giving a piece of it as the
    (m, 3, 224, 224) float32 tensor ``model`` reads, ``micro_batch`` images at a time:
    gradients accumulate in the parameters' ``.grad`` as ``loss.backward()`` would leave
    them, the batch norms' running statistics are updated. Returns (logits, loss)."""
    f = model.features
    block1 = BatchNormBlock(f[0], f[1], f[3].kernel_size, micro_batch)
    block2 = BatchNormBlock(f[4], f[5], f[7].kernel_size, micro_batch)

    def centred(piece: slice) -> torch.Tensor:
        return images(piece) - model.mean_image

    out1 = block1.forward(centred, n)
    out2 = block2.forward(lambda piece: out1.pooled[piece], n)
    pool2 = out2.pooled.flatten(1).requires_grad_(True)
    logits = model.fc(pool2)
    loss = nn.functional.cross_entropy(logits, y)
    loss.backward()
    grad_pool1 = block2.backward(lambda piece: out1.pooled[piece], out2, pool2.grad.view_as(out2.pooled),
                                 input_grad=True)
    block1.backward(centred, out1, grad_pool1, input_grad=False)
    return logits.detach(), loss.detach()
