"""Arithmetic whose result bits do not depend on the x86-64 CPU that runs it.

Two parts of numpy give different bits on different CPUs:

* Matrix products (``@``, ``dot``, ``linalg``) go to OpenBLAS, which picks a
  kernel per CPU (Haswell, SkylakeX, …); each sums in its own order.
* On AVX-512 machines the float64 ``exp``, ``log``, ``tan``, ``arctan``,
  ``arctan2``, ``arccos``, ``arcsin``, ``power``… loops are SVML-derived
  vector code that differs by an ULP from the AVX2 and scalar loops, and the
  float32 ``sin``/``cos``/``exp``/``log`` loops differ between the baseline and
  AVX2 (``tests/test_exactmath.py`` measures both under
  ``NPY_DISABLE_CPU_FEATURES``).

A few ULPs in a ray direction become another ray hit, another control
decision and another drive, so every path whose result is stored or fed back
into the simulation uses the functions below instead. They rest on what is
exact everywhere: element-wise ``+ − × ÷`` and ``sqrt`` (correctly rounded
IEEE operations), numpy's float64 ``sin``/``cos`` (one implementation on every
dispatch level, checked by the same test) and reductions in a fixed order.
The transcendental functions are evaluated in ``numpy.longdouble`` (the x87
extended type on x86-64: scalar libm loops that numpy does not dispatch by
CPU) and rounded back, about 75 ns an element. Written here because no
library we use offers CPU-independent numpy arithmetic.
"""

from __future__ import annotations

import numpy as np

_LD = np.longdouble


def _float_dtype(x: np.ndarray) -> np.dtype:
    return x.dtype if x.dtype in (np.float32, np.float64) else np.dtype(np.float64)


def _via_longdouble(fn, *args):
    arrays = [np.asarray(a) for a in args]
    dtype = np.result_type(*[_float_dtype(a) for a in arrays])
    return fn(*[a.astype(_LD) for a in arrays]).astype(dtype)


def exp(x):
    return _via_longdouble(np.exp, x)


def log(x):
    return _via_longdouble(np.log, x)


def tan(x):
    return _via_longdouble(np.tan, x)


def arctan(x):
    return _via_longdouble(np.arctan, x)


def arccos(x):
    return _via_longdouble(np.arccos, x)


def arctan2(y, x):
    return _via_longdouble(np.arctan2, y, x)


def cos(x):
    """Cosine; float32 input is evaluated in float64 (whose loop is the same on every CPU)."""
    x = np.asarray(x)
    return np.cos(x.astype(np.float64)).astype(_float_dtype(x))


def sin(x):
    x = np.asarray(x)
    return np.sin(x.astype(np.float64)).astype(_float_dtype(x))


def wrap_angle(a):
    """Angles wrapped to (−π, π], as ``numpy.angle(exp(1j·a))`` gives them."""
    a = np.asarray(a, dtype=np.float64)
    return arctan2(np.sin(a), np.cos(a))


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for a small inner dimension (≤ a few dozen), summed in index order with
    element-wise operations: (…, k) @ (k,) → (…,), (…, k) @ (k, m) → (…, m)."""
    a, b = np.asarray(a), np.asarray(b)
    if b.ndim == 1:
        out = a[..., 0] * b[0]
        for j in range(1, b.shape[0]):
            out = out + a[..., j] * b[j]
        return out
    out = a[..., 0, None] * b[0]
    for j in range(1, b.shape[0]):
        out = out + a[..., j, None] * b[j]
    return out


def rotate(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Rows of ``points`` (…, 3) rotated by ``rotation`` (3×3): ``points @ rotation.T``."""
    return matmul(points, np.asarray(rotation).T)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """The dot product of two vectors, summed in index order."""
    return float(matmul(np.asarray(a, dtype=np.float64)[None], np.asarray(b, dtype=np.float64))[0])


def norm(v: np.ndarray) -> float:
    """The Euclidean length of a vector (``numpy.linalg.norm`` of a vector calls BLAS)."""
    v = np.asarray(v, dtype=np.float64).ravel()
    return float(np.sqrt(dot(v, v)))
