"""CPU-independent arithmetic: the same bits whichever SIMD level numpy and MKL dispatch to.

The probe runs in subprocesses with numpy's AVX-512 (and AVX2) loops disabled and MKL
capped at AVX2, as an AVX2-only machine would run it, and must print the same hashes."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from streetloc.exact import exactmath

PROBE = r"""
import hashlib
import numpy as np
from streetloc.exact import exactmath
from streetloc.exact.exacttorch import torch
from streetloc.place.knn import build_index, query_index

rng = np.random.default_rng(0)
x, p, u = rng.uniform(-10, 10, 200_000), rng.uniform(1e-3, 100, 200_000), rng.uniform(-1, 1, 200_000)
rot = np.array([[0.36, 0.48, -0.8], [-0.8, 0.6, 0.0], [0.48, 0.64, 0.6]])
out = {
    "exp": exactmath.exp(x), "log": exactmath.log(p), "tan": exactmath.tan(x),
    "arctan": exactmath.arctan(x), "arccos": exactmath.arccos(u), "arctan2": exactmath.arctan2(x, p),
    "exp32": exactmath.exp(x.astype(np.float32)), "arccos32": exactmath.arccos(u.astype(np.float32)),
    "cos32": exactmath.cos(x.astype(np.float32)), "sin": np.sin(x), "cos": np.cos(x), "sqrt": np.sqrt(p),
    "wrap": exactmath.wrap_angle(x), "rotate": exactmath.rotate(x.reshape(-1, 4)[:, :3], rot),
    "sum": np.array([x.sum()]), "norm": np.array([exactmath.norm(x[:3])]),
}
feats = rng.standard_normal((300, 700)).astype(np.float32)
index = build_index(feats, 3, 32)
dist, idx = query_index(index, feats[:50] + 0.1)
out["pca"], out["knn"] = index.data, np.concatenate([dist.ravel(), idx.ravel().astype(np.float32)])
a, b = torch.from_numpy(rng.standard_normal((300, 700))), torch.from_numpy(rng.standard_normal((700, 128)))
out["gemm"] = (a @ b).numpy()
digest = {k: hashlib.md5(np.ascontiguousarray(v).tobytes()).hexdigest()[:12] for k, v in out.items()}
print(" ".join(f"{k}={v}" for k, v in digest.items()))
"""

EMULATED = {
    "plain": {},
    "avx2": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR", "MKL_ENABLE_INSTRUCTIONS": "AVX2",
             "ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"},
}


def _probe(extra_env: dict[str, str]) -> dict[str, str]:
    env = {**os.environ, **extra_env}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return dict(item.split("=") for item in out.stdout.split())


def test_same_bits_on_an_emulated_avx2_cpu():
    plain, avx2 = _probe(EMULATED["plain"]), _probe(EMULATED["avx2"])
    differing = sorted(k for k in plain if plain[k] != avx2[k])
    assert not differing, f"CPU-dependent results: {differing}"


def test_numpy_itself_differs_by_cpu_where_we_avoid_it():
    """The premise: on an AVX-512 machine numpy's own float64 exp loop gives other bits than
    its AVX2 loop (if this machine has no AVX-512 there is nothing to compare)."""
    code = ("import hashlib, numpy as np; x = np.random.default_rng(0).uniform(-10, 10, 200_000); "
            "print(hashlib.md5(np.exp(x).tobytes()).hexdigest())")
    run = lambda env: subprocess.run([sys.executable, "-c", code], env={**os.environ, **env},  # noqa: E731
                                     capture_output=True, text=True, check=True).stdout
    from numpy._core._multiarray_umath import __cpu_features__ as features

    if not features.get("AVX512_SKX"):
        pytest.skip("no AVX-512 on this CPU")
    assert run({}) != run(EMULATED["avx2"])


@pytest.mark.parametrize("fn,ref", [(exactmath.exp, np.exp), (exactmath.log, np.log), (exactmath.tan, np.tan),
                                    (exactmath.arctan, np.arctan), (exactmath.cos, np.cos)])
def test_functions_agree_with_numpy_to_an_ulp(fn, ref):
    x = np.random.default_rng(1).uniform(0.01, 3.0, 10_000)
    for dtype in (np.float64, np.float32):
        got, want = fn(x.astype(dtype)), ref(x.astype(dtype))
        assert got.dtype == dtype
        np.testing.assert_allclose(got, want, rtol=4 * np.finfo(dtype).eps)


def test_arccos_arctan2_wrap_and_products():
    u = np.linspace(-1, 1, 101)
    np.testing.assert_allclose(exactmath.arccos(u), np.arccos(u), atol=1e-15)
    y, x = np.meshgrid(np.linspace(-2, 2, 9), np.linspace(-2, 2, 9))
    np.testing.assert_allclose(exactmath.arctan2(y, x), np.arctan2(y, x), atol=1e-15)
    a = np.array([-3 * np.pi, -np.pi, 0.5, np.pi, 4.0])
    np.testing.assert_allclose(exactmath.wrap_angle(a), np.angle(np.exp(1j * a)), atol=1e-12)
    rng = np.random.default_rng(2)
    m, pts = rng.standard_normal((3, 3)), rng.standard_normal((50, 3))
    np.testing.assert_allclose(exactmath.rotate(pts, m), pts @ m.T, atol=1e-14)
    np.testing.assert_allclose(exactmath.matmul(m, pts[0]), m @ pts[0], atol=1e-14)
    assert exactmath.dot([1, 2, 3], [4, 5, 6]) == 32.0
    assert exactmath.norm([3.0, 4.0]) == 5.0
