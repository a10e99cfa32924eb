"""Rotation and pose arithmetic for the calibration whose result bits do not depend on the CPU.

Measured on the embedded default's five calibration sessions (issue 26: ``press_stapler-c00.json``
came out one byte longer on an AMD Zen 4 machine): the OpenCV half of the calibration (ChArUco
detection, IPPE + LM PnP, Rodrigues, projectPoints) gave the same bits with its AVX-512 dispatch
off (``OPENCV_CPU_DISABLE=AVX512F,AVX512-COMMON,AVX512-SKX,AVX512-CLX``: an AVX2 machine), with 1,
2 or 8 OpenCV threads, with IPP off or capped (``OPENCV_IPP``), and with NumPy's SIMD dispatch off
(``NPY_DISABLE_CPU_FEATURES``). OpenCV's AVX2 dispatch off as well (an SSE-only machine, or
``cv2.setUseOptimized(False)``) moves the ChArUco corners by up to 2e-6 px: AVX2 with FMA stays the
minimum, as for torch (:mod:`motiontrans.policy.kernels`), and no OpenCV switch is pinned. Only
the OpenBLAS kernel changed the bits on AVX2 machines: ``OPENBLAS_CORETYPE=Haswell``
(or ``Zen``) instead of this machine's SkylakeX made ``press_stapler-c00.json`` 2,136 -> 2,137 bytes
(``vr_to_camera``, ``spread_deg``, ``chain_reprojection_error_px``; up to 4e-12 apart), exactly the
report, and ``Prescott`` changed all five files. OpenBLAS picks its kernels from the CPU at run
time: NumPy's ``@`` (dgemm), ``np.linalg.norm`` of a vector (ddot), ``np.linalg.svd`` /
``eigh``, and through them scipy's ``Rotation.from_matrix`` (an SVD whenever the matrix is not
orthogonal to the last bit) and ``Rotation.mean`` (``dot`` + ``eigh``).

So the pose arithmetic after the per-frame PnP avoids BLAS and LAPACK: products through
:func:`motiontrans.robots.portable.matmul` (element-wise ufuncs in a fixed order, as the robot
simulation does), quaternions from matrices by Markley's element-wise formula, the rotation mean by
a fixed number of power iterations. Rounding the written numbers instead would not do: a value a
last bit apart still crosses a rounding boundary now and then. What stays CPU-dependent is
glibc's libm (``acos``, ``sin`` ... in scipy's rotation code), which picks FMA variants at run
time: the same on every x86-64 CPU with FMA (x86-64-v3, the project's stated minimum).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.robots.portable import compose, matmul, norm, quat_from_matrix

__all__ = ["chordal_mean_quat", "compose", "matmul", "norm", "quat_from_matrix", "rotation_from_matrix"]


def _normalised(q: FloatArray) -> FloatArray:
    # Sum of squares in a fixed order (no reduction whose order could vary), then a correctly
    # rounded sqrt and division.
    sq = q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1] + q[..., 2] * q[..., 2] + q[..., 3] * q[..., 3]
    return q / np.sqrt(sq)[..., None]


def rotation_from_matrix(R: ArrayLike) -> Rotation:
    """scipy ``Rotation`` of matrices (..., 3, 3) through :func:`quat_from_matrix` (no SVD).
    scipy's quaternion algebra (``inv``, ``*``, ``as_rotvec``, ``from_rotvec``, ``as_matrix``,
    ``Slerp``) is compiled scalar code that calls no BLAS."""
    return Rotation.from_quat(quat_from_matrix(R))


def chordal_mean_quat(q: ArrayLike, iterations: int = 8) -> FloatArray:
    """The chordal L2 mean of unit quaternions (N, 4): the top eigenvector of ``sum q q^T``.

    Power iteration from the sign-aligned average instead of LAPACK's ``eigh``: the quaternions of
    a calibration cluster within a few degrees, so the second eigenvalue is tiny against the first
    and a fixed number of iterations reaches the eigenvector to rounding, in a fixed order."""
    Q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    signs = [1.0 if _dot4(row, Q[0]) >= 0.0 else -1.0 for row in Q]
    Q = Q * np.asarray(signs)[:, None]
    K = np.zeros((4, 4))
    for row in Q:  # frames added in order
        K += row[:, None] * row[None, :]
    v = Q[0].copy()
    for row in Q[1:]:
        v += row
    v = _normalised(v)
    for _ in range(int(iterations)):
        v = _normalised(matmul(K, v))
    return v


def _dot4(a: FloatArray, b: FloatArray) -> float:
    return math.fsum(float(x) * float(y) for x, y in zip(a, b, strict=True))
