"""Rigid-body helpers shared by every stage.

Conventions (used everywhere in the project):
- quaternions are ``xyzw`` (OpenXR, Foxglove, scipy), unit norm;
- a pose is a 4x4 homogeneous matrix ``T_a_b`` that maps points in frame ``b`` to frame ``a``;
- rot6d is the first two **rows** of the rotation matrix, flattened (6 values).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

FloatArray = NDArray[np.float64]


def pose_matrix(position: ArrayLike, quat_xyzw: ArrayLike) -> FloatArray:
    """4x4 pose(s) from position(s) (..., 3) and xyzw quaternion(s) (..., 4)."""
    position = np.asarray(position, dtype=np.float64)
    quat = np.asarray(quat_xyzw, dtype=np.float64)
    batch = position.shape[:-1]
    out = np.zeros((*batch, 4, 4))
    out[..., :3, :3] = Rotation.from_quat(quat.reshape(-1, 4)).as_matrix().reshape(*batch, 3, 3)
    out[..., :3, 3] = position
    out[..., 3, 3] = 1.0
    return out


def matrix_to_pos_quat(T: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Split pose(s) (..., 4, 4) into position (..., 3) and xyzw quaternion (..., 4)."""
    T = np.asarray(T, dtype=np.float64)
    batch = T.shape[:-2]
    quat = Rotation.from_matrix(T[..., :3, :3].reshape(-1, 3, 3)).as_quat().reshape(*batch, 4)
    return T[..., :3, 3].copy(), quat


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


def transform_points(T: ArrayLike, points: ArrayLike) -> FloatArray:
    """Apply pose(s) T (..., 4, 4) to points (..., N, 3)."""
    T = np.asarray(T, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    return np.einsum("...ij,...nj->...ni", T[..., :3, :3], points) + T[..., None, :3, 3]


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


def interpolate_poses(times: ArrayLike, poses: ArrayLike, query: ArrayLike) -> FloatArray:
    """Poses (N, 4, 4) sampled at increasing ``times`` evaluated at ``query`` times.

    Positions are interpolated linearly and rotations by SLERP; queries outside the sampled range
    are clamped to the end poses.
    """
    times = np.asarray(times, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    query = np.clip(np.asarray(query, dtype=np.float64), times[0], times[-1])
    out = np.zeros((len(query), 4, 4))
    for axis in range(3):
        out[:, axis, 3] = np.interp(query, times, poses[:, axis, 3])
    if len(times) == 1:
        out[:, :3, :3] = poses[0, :3, :3]
    else:
        slerp = Slerp(times, Rotation.from_matrix(poses[:, :3, :3]))
        out[:, :3, :3] = slerp(query).as_matrix()
    out[:, 3, 3] = 1.0
    return out
