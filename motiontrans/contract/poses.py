"""Rigid poses, rot6d and states in numpy: the one implementation the loader, the policy's outputs,
label replay, the chunk executor and the safety box share.

Conventions: a pose is a 4x4 homogeneous matrix ``T_a_b`` that maps points in frame ``b`` to frame
``a``; rot6d is the first two **rows** of the rotation matrix, flattened (6 values); quaternions are
``xyzw``.

Relative ("chunk-relative") states, as in the reference implementation: action step j of the chunk
for current step t is ``inv(T_t) @ T_j`` (T_t the last observed pose), hand joints stay absolute.

The rotation-vector maps (:func:`rotvec_from_matrix`, :func:`matrix_from_rotvec`) follow SciPy's
``Rotation`` (Markley's matrix -> quaternion, its Taylor branches below 1e-3 rad) operation for
operation in scalar float arithmetic, so they give SciPy's bits (``tests/contract/test_poses.py``
holds them equal) without SciPy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.contract.types import HAND_SLICE, POSITION_SLICE, ROT6D_SLICE, STATE_DIM, FloatArray

_SMALL_ANGLE = 1e-3  # SciPy's switch to the Taylor series of the rotation-vector maps


def invert(T: ArrayLike) -> FloatArray:
    """Inverse of rigid pose(s) (..., 4, 4) without a general matrix inverse."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def rot6d_from_matrix(R: ArrayLike) -> FloatArray:
    """First two rows of rotation matrix/matrices (..., 3, 3) -> (..., 6)."""
    R = np.asarray(R, dtype=np.float64)
    return R[..., :2, :].reshape(*R.shape[:-2], 6)


def matrix_from_rot6d(d6: ArrayLike) -> FloatArray:
    """Inverse of :func:`rot6d_from_matrix` with Gram-Schmidt, so noisy inputs give a rotation."""
    d6 = np.asarray(d6, dtype=np.float64)
    r1 = d6[..., 0:3]
    r1 = r1 / np.linalg.norm(r1, axis=-1, keepdims=True)
    r2 = d6[..., 3:6]
    r2 = r2 - np.sum(r1 * r2, axis=-1, keepdims=True) * r1
    r2 = r2 / np.linalg.norm(r2, axis=-1, keepdims=True)
    r3 = np.cross(r1, r2)
    return np.stack([r1, r2, r3], axis=-2)


def state_from_pose(T: FloatArray, hand: FloatArray) -> FloatArray:
    """Pose(s) (..., 4, 4) + hand joints (..., 6) -> states (..., 15)."""
    T = np.asarray(T, dtype=np.float64)
    out = np.empty((*T.shape[:-2], STATE_DIM))
    out[..., POSITION_SLICE] = T[..., :3, 3]
    out[..., ROT6D_SLICE] = rot6d_from_matrix(T[..., :3, :3])
    out[..., HAND_SLICE] = hand
    return out


def pose_from_state(state: FloatArray) -> FloatArray:
    """States (..., 15) -> poses (..., 4, 4) (rot6d re-orthonormalised by Gram-Schmidt)."""
    state = np.asarray(state, dtype=np.float64)
    T = np.zeros((*state.shape[:-1], 4, 4))
    T[..., :3, :3] = matrix_from_rot6d(state[..., ROT6D_SLICE])
    T[..., :3, 3] = state[..., POSITION_SLICE]
    T[..., 3, 3] = 1.0
    return T


def relative_states(T_ref: FloatArray, T_seq: FloatArray, hand_seq: FloatArray) -> FloatArray:
    """``inv(T_ref) @ T_seq`` as states; T_ref (..., 4, 4), T_seq (..., S, 4, 4), hand (..., S, 6)."""
    rel = np.einsum("...ij,...sjk->...sik", invert(T_ref), T_seq)
    return state_from_pose(rel, hand_seq)


def absolute_from_relative(T_ref: FloatArray, relative: FloatArray) -> FloatArray:
    """Undo :func:`relative_states`: relative states (..., S, 15) back to absolute states."""
    T_rel = pose_from_state(relative)
    T_abs = np.einsum("...ij,...sjk->...sik", np.asarray(T_ref, dtype=np.float64), T_rel)
    return state_from_pose(T_abs, np.asarray(relative)[..., HAND_SLICE])


# -- rotation vectors (one 3x3 rotation at a time: the safety box's per-tick use) -------------------
def _orthogonal(R: FloatArray) -> FloatArray:
    # SciPy projects a matrix that is not orthogonal (its Gram matrix off the identity) onto the
    # nearest rotation before converting it, and refuses a left-handed one.
    if np.linalg.det(R) <= 0:
        raise ValueError(f"not a rotation (non-positive determinant): {R.tolist()}")
    if np.all(np.isclose(R @ R.T, np.eye(3), atol=1e-12)):
        return R
    U, _, Vt = np.linalg.svd(R)
    return np.asarray(U @ Vt, dtype=np.float64)


def _quat_from_matrix(R: FloatArray) -> list[float]:
    m = [[float(v) for v in row] for row in _orthogonal(np.asarray(R, dtype=np.float64))]
    trace = m[0][0] + m[1][1] + m[2][2]
    decision = [m[0][0], m[1][1], m[2][2], trace]
    choice = decision.index(max(decision))  # the first of equal maxima, as numpy's argmax
    if choice == 3:
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1 + trace]
    else:
        i = choice
        j = (i + 1) % 3
        k = (j + 1) % 3
        q = [0.0, 0.0, 0.0, 0.0]
        q[i] = 1 - trace + 2 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return [v / norm for v in q]


def rotvec_from_matrix(R: ArrayLike) -> FloatArray:
    """Rotation vector (3,) (axis times angle, angle in [0, pi]) of one rotation matrix (3, 3)."""
    q = _quat_from_matrix(np.asarray(R, dtype=np.float64))
    if q[3] < 0:  # the canonical quaternion: w >= 0, so the angle is at most pi
        q = [-v for v in q]
    axis_norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    angle = 2 * math.atan2(axis_norm, q[3])
    if angle <= _SMALL_ANGLE:
        angle2 = angle * angle
        scale = 2 + angle2 / 12 + 7 * angle2 * angle2 / 2880
    else:
        scale = angle / math.sin(angle / 2)
    return np.array([scale * q[0], scale * q[1], scale * q[2]], dtype=np.float64)


def matrix_from_rotvec(rotvec: ArrayLike) -> FloatArray:
    """Rotation matrix (3, 3) of one rotation vector (3,)."""
    v = [float(x) for x in np.asarray(rotvec, dtype=np.float64).reshape(3)]
    angle = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if angle <= _SMALL_ANGLE:
        angle2 = angle * angle
        scale = 0.5 - angle2 / 48 + angle2 * angle2 / 3840
    else:
        scale = math.sin(angle / 2) / angle
    x, y, z, w = v[0] * scale, v[1] * scale, v[2] * scale, math.cos(angle / 2)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.array(
        [
            [x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)],
            [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)],
            [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2],
        ],
        dtype=np.float64,
    )
