"""torch with kernels whose results do not depend on the CPU (``cnn`` and ``knn`` import torch
from here).

oneMKL, torch's BLAS and LAPACK on x86-64, picks its kernels per CPU (AVX2, AVX-512) unless
its conditional numerical reproducibility (CNR) mode pins one code branch. Of its branches
only ``COMPATIBLE`` (SSE2) holds on every x86-64 CPU, Intel's and others' (the AVX2 and
AVX-512 branches exist on Intel CPUs only; elsewhere MKL silently falls back to its
CPU-dependent choice), so that is the one pinned, at a cost in speed that
``benchmarks/bench_cnn.py --part kernels`` measures (docs/benchmarks.md). CNR also wants a fixed
thread count (``train.threads``) and aligned arrays (torch allocates 64-byte-aligned;
``knn`` copies numpy arrays into torch tensors). MKL reads ``MKL_CBWR`` at its first call,
so it is set here, before any torch operation runs (``tests/test_exactmath.py``: an AVX-512
machine capped at AVX2 by ``MKL_ENABLE_INSTRUCTIONS`` gives other GEMM bits without it, the
same with it).
oneDNN (mkldnn) and NNPACK choose kernels and blockings by CPU and have no such mode, so
they are switched off (the pins' cost per stage: ``benchmarks/bench_pins.py``):
convolutions run as ATen's im2col + MKL GEMM, and ATen's own vectorised loops give the
same bits at every ``ATEN_CPU_CAPABILITY``.
"""

from __future__ import annotations

import os

os.environ["MKL_CBWR"] = "COMPATIBLE"

import torch  # noqa: E402  (after MKL_CBWR)

torch.backends.mkldnn.enabled = False
torch.backends.nnpack.set_flags(False)

__all__ = ["torch"]
