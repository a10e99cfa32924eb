"""Rigid-body helpers shared by every stage.

Conventions (used everywhere in the project):
- quaternions are ``xyzw`` (OpenXR, Foxglove, scipy), unit norm;
- a pose is a 4x4 homogeneous matrix ``T_a_b`` that maps points in frame ``b`` to frame ``a``;
- rot6d is the first two **rows** of the rotation matrix, flattened (6 values).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation, Slerp

# The numpy-only primitives live in the contract (the robot side has no SciPy); one implementation.
from motiontrans.contract.poses import invert as invert
from motiontrans.contract.poses import matrix_from_rot6d as matrix_from_rot6d
from motiontrans.contract.poses import rot6d_from_matrix as rot6d_from_matrix
from motiontrans.contract.types import FloatArray as FloatArray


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


def transform_points(T: ArrayLike, points: ArrayLike) -> FloatArray:
    """Apply pose(s) T (..., 4, 4) to points (..., N, 3)."""
    T = np.asarray(T, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    return np.einsum("...ij,...nj->...ni", T[..., :3, :3], points) + T[..., None, :3, 3]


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
