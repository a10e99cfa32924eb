"""Small float64 linear algebra whose result bits do not depend on the CPU.

NumPy hands ``@``/``np.dot``/``np.linalg.norm`` on 1-D vectors and matrix-vector products to
OpenBLAS, and ``np.linalg.inv``/``solve`` to its LAPACK. OpenBLAS picks its kernels at run time from
the CPU (``DYNAMIC_ARCH``): the AVX-512 (SkylakeX) ``ddot`` fuses the products into FMAs, the
AVX2 (Haswell) one rounds each product, the ``dgemv_t`` and ``dgetrf`` kernels differ the same way,
so the same episode gave other last bits on another machine, and the robot simulation (IK -> servo
targets -> contact dynamics) grows them into different recordings.

Everything here is built from element-wise ufuncs (each element is rounded once, whatever the SIMD
width) and Python float arithmetic, with a fixed operation order, so the bits are the same on every
x86-64 CPU. The robot path (IK, control loop, grasp assist, trajectory) uses these helpers instead
of BLAS/LAPACK; ``tests/robots/test_portable.py`` pins their exact bits.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray


def dot(a: ArrayLike, b: ArrayLike) -> float:
    """Inner product of two 1-D vectors, summed left to right."""
    xs = np.asarray(a, dtype=np.float64).tolist()
    ys = np.asarray(b, dtype=np.float64).tolist()
    total = 0.0
    for x, y in zip(xs, ys, strict=True):
        total += x * y
    return total


def norm(v: ArrayLike) -> float:
    """Euclidean norm of a vector (``math.sqrt`` is correctly rounded everywhere)."""
    flat = np.asarray(v, dtype=np.float64).ravel()
    return math.sqrt(dot(flat, flat))


def matmul(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``a @ b`` for ``a`` (..., n, k) and ``b`` (..., k, m) or (k,), broadcast over the leading
    axes like ``np.matmul``: the k products are added in order, element by element."""
    A = np.asarray(a, dtype=np.float64)
    B = np.asarray(b, dtype=np.float64)
    if A.ndim < 2 or B.ndim < 1 or A.shape[-1] != B.shape[-2 if B.ndim > 1 else 0]:
        raise ValueError(f"matmul: shapes {A.shape} and {B.shape} do not chain")
    if B.ndim == 1:
        out = A[..., 0] * B[0]
        for k in range(1, A.shape[-1]):
            out += A[..., k] * B[k]
        return out
    out = A[..., :, 0:1] * B[..., 0:1, :]
    for k in range(1, A.shape[-1]):
        out += A[..., :, k : k + 1] * B[..., k : k + 1, :]
    return out


def compose(*matrices: ArrayLike) -> FloatArray:
    """Left-to-right product of matrices (e.g. 4x4 poses): ``m0 @ m1 @ ...``."""
    if not matrices:
        raise ValueError("compose: no matrices")
    out = np.asarray(matrices[0], dtype=np.float64)
    for m in matrices[1:]:
        out = matmul(out, m)
    return out


def gram(a: ArrayLike, damping: float = 0.0) -> FloatArray:
    """``a @ a.T + damping * I`` for a 2-D ``a`` (n, k), exactly symmetric."""
    A = np.asarray(a, dtype=np.float64)
    G = matmul(A, A.T)  # symmetric bit for bit: G[i, j] and G[j, i] add the same products in order
    if damping:
        G[np.diag_indices_from(G)] += damping
    return G


def solve_spd(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """x with ``a @ x = b`` for a symmetric positive definite ``a`` (n, n) and ``b`` (n,):
    Cholesky factorisation and two triangular solves in Python floats (n is small: IK's 6)."""
    A = np.asarray(a, dtype=np.float64).tolist()
    y = np.asarray(b, dtype=np.float64).tolist()
    n = len(A)
    if len(y) != n or any(len(row) != n for row in A):
        raise ValueError("solve_spd: a must be (n, n) and b (n,)")
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        Li = L[i]
        for j in range(i + 1):
            Lj = L[j]
            s = A[i][j]
            for k in range(j):
                s -= Li[k] * Lj[k]
            if i == j:
                if not s > 0.0:
                    raise np.linalg.LinAlgError("solve_spd: matrix is not positive definite")
                Li[i] = math.sqrt(s)
            else:
                Li[j] = s / Lj[j]
    for i in range(n):  # L z = b
        s = y[i]
        Li = L[i]
        for k in range(i):
            s -= Li[k] * y[k]
        y[i] = s / Li[i]
    for i in range(n - 1, -1, -1):  # L^T x = z
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k][i] * y[k]
        y[i] = s / L[i][i]
    return np.array(y)
