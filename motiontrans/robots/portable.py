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

from motiontrans.contract.types import FloatArray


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


class SparseRows:
    """``M @ X`` for a constant sparse matrix ``M`` (R, C) (selection/scatter matrices: a few
    nonzeros a row) and ``X`` (C, ...), CPU-independent: row i is ``c0 * X[j0] + c1 * X[j1] + ...``
    over its nonzeros in column order, each product rounded once. A dense ``M @ X`` goes to
    OpenBLAS's dgemm, whose kernel (chosen from the CPU) fixes the summation order and FMA use.
    Vectorised over the rows by term rank: pass k adds every row's k-th term."""

    def __init__(self, M: ArrayLike) -> None:
        M = np.asarray(M, dtype=np.float64)
        if M.ndim != 2:
            raise ValueError("SparseRows: M must be 2-D")
        self.shape = M.shape
        rows, cols = np.nonzero(M)  # row-major: each row's columns ascending
        rank = np.zeros(len(rows), dtype=np.intp)
        for k in range(1, len(rows)):
            rank[k] = rank[k - 1] + 1 if rows[k] == rows[k - 1] else 0
        self._passes = [
            (rows[rank == k], cols[rank == k], M[rows[rank == k], cols[rank == k]])
            for k in range(int(rank.max()) + 1 if len(rank) else 0)
        ]

    def __matmul__(self, X: ArrayLike) -> FloatArray:
        X = np.asarray(X, dtype=np.float64)
        if X.shape[0] != self.shape[1]:
            raise ValueError(f"SparseRows: {self.shape} @ {X.shape}")
        out = np.zeros((self.shape[0], *X.shape[1:]))
        extra = (slice(None),) + (None,) * (X.ndim - 1)
        for k, (r, c, v) in enumerate(self._passes):
            term = v[extra] * X[c]
            if k == 0:
                out[r] = term
            else:
                out[r] += term
        return out


def inv_spd_batched(H: ArrayLike) -> FloatArray:
    """Inverses (N, n, n) of symmetric positive definite matrices (N, n, n) by Gauss-Jordan
    elimination without pivoting (stable for SPD), element-wise over N in a fixed order (no LAPACK
    ``getrf``/``getri``, whose OpenBLAS kernels depend on the CPU)."""
    A = np.array(H, dtype=np.float64)
    n = A.shape[-1]
    Inv = np.broadcast_to(np.eye(n), A.shape).copy()
    for p in range(n):
        piv = A[:, p, p].copy()
        A[:, p, :] /= piv[:, None]
        Inv[:, p, :] /= piv[:, None]
        for r in range(n):
            if r != p:
                f = A[:, r, p].copy()
                A[:, r, :] -= f[:, None] * A[:, p, :]
                Inv[:, r, :] -= f[:, None] * Inv[:, p, :]
    return Inv


def is_positive_definite_batched(H: ArrayLike) -> np.ndarray:
    """(N,) bool: does each symmetric (n, n) matrix of H (N, n, n) have a Cholesky factor (all
    pivots > 0)? Element-wise over N (instead of LAPACK's ``eigvalsh(...).min() > 0``)."""
    A = np.asarray(H, dtype=np.float64)
    N, n = A.shape[0], A.shape[-1]
    L = np.zeros_like(A)
    ok = np.ones(N, dtype=bool)
    for i in range(n):
        for j in range(i + 1):
            s = A[:, i, j].copy()
            for k in range(j):
                s -= L[:, i, k] * L[:, j, k]
            if i == j:
                ok &= s > 0.0
                L[:, i, i] = np.sqrt(np.where(s > 0.0, s, 1.0))
            else:
                L[:, i, j] = s / L[:, j, j]
    return ok


def quat_from_matrix(R: ArrayLike) -> FloatArray:
    """Unit xyzw quaternion(s) (..., 4) of rotation matrices (..., 3, 3), element-wise.

    Markley's method (the one scipy uses for an orthogonal matrix): the largest of the four
    quaternion components is taken from the diagonal, the other three from sums and differences
    of the off-diagonal pairs, then normalised. A matrix a few ulps off orthogonal gives the
    rotation those ulps away, without the SVD that scipy's ``from_matrix`` would run on it."""
    M = np.asarray(R, dtype=np.float64)
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"quat_from_matrix: expected (..., 3, 3), got {M.shape}")
    m = [[M[..., i, j] for j in range(3)] for i in range(3)]
    trace = m[0][0] + m[1][1] + m[2][2]
    choice = np.argmax(np.stack([m[0][0], m[1][1], m[2][2], trace], axis=-1), axis=-1)
    candidates = [
        [1.0 - trace + 2.0 * m[0][0], m[1][0] + m[0][1], m[2][0] + m[0][2], m[2][1] - m[1][2]],
        [m[0][1] + m[1][0], 1.0 - trace + 2.0 * m[1][1], m[2][1] + m[1][2], m[0][2] - m[2][0]],
        [m[0][2] + m[2][0], m[1][2] + m[2][1], 1.0 - trace + 2.0 * m[2][2], m[1][0] - m[0][1]],
        [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1.0 + trace],
    ]
    q = np.zeros((*M.shape[:-2], 4))
    for c, values in enumerate(candidates):
        pick = choice == c
        for k in range(4):
            q[..., k] = np.where(pick, values[k], q[..., k])
    return _normalised_quat(q)


def _normalised_quat(q: FloatArray) -> FloatArray:
    # Sum of squares in a fixed order (no reduction whose order could vary), then a correctly
    # rounded sqrt and division.
    sq = q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3]
    return q / np.sqrt(sq)[..., None]
