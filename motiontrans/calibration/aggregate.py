"""Combining per-frame estimates of the fixed transform T_camera_headset into one.

Every usable frame i gives its own estimate (see :mod:`motiontrans.calibration.calibrate`)::

    X_i = inv(T_board_camera_i) @ T_board_world @ T_world_headset(t_i)

Variants are chosen by name from ``CalibrationConfig.aggregation``:

- ``median``: per-axis median of the translations and the geodesic (L1) median of the rotations;
  robust to a few bad frames.
- ``mean``: mean translation and chordal mean rotation.
- ``joint``: one least-squares fit of X to the reprojection residuals of all frames' corners at
  once, started from the median (uses the head motion between frames instead of averaging it out).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from motiontrans.calibration.numerics import chordal_mean_quat, matmul, norm, rotation_from_matrix
from motiontrans.geometry import FloatArray, invert
from motiontrans.registry import Registry

# Everything here is BLAS- and LAPACK-free, so that the result bits do not depend on the CPU (no
# ``@``, no ``np.linalg`` but element-wise norms, no ``Rotation.from_matrix`` / ``mean``): see
# :mod:`motiontrans.calibration.numerics`.


@dataclass(frozen=True)
class FrameObservation:
    """One usable frame, as the aggregators need it."""

    X: FloatArray  # this frame's estimate of T_camera_headset
    T_board_headset: FloatArray  # T_board_world @ T_world_headset(t_i): the headset in the board frame
    object_points: FloatArray  # (M, 3) board frame
    image_points: FloatArray  # (M, 2)


@dataclass(frozen=True)
class AggregationContext:
    K: FloatArray
    D: FloatArray


Aggregator = Callable[[Sequence[FrameObservation], AggregationContext], FloatArray]
AGGREGATORS: Registry[Aggregator] = Registry("calibration aggregation")


def pose_from_parts(R: FloatArray, t: FloatArray) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def rotation_distance_rad(R_a: FloatArray, R_b: FloatArray) -> FloatArray:
    """Geodesic angle(s) between rotation matrices (..., 3, 3)."""
    R_rel = matmul(np.swapaxes(R_a, -1, -2), R_b)
    cos = (R_rel[..., 0, 0] + R_rel[..., 1, 1] + R_rel[..., 2, 2] - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def geodesic_median_rotation(R: FloatArray, iterations: int = 50, tol: float = 1e-12) -> FloatArray:
    """Weiszfeld iteration for the rotation minimising the sum of geodesic distances (R: (N, 3, 3))."""
    rotations = rotation_from_matrix(R)
    current = Rotation.from_quat(chordal_mean_quat(rotations.as_quat()))
    for _ in range(iterations):
        residual = (current.inv() * rotations).as_rotvec()
        dist = np.sqrt(residual[:, 0] ** 2 + residual[:, 1] ** 2 + residual[:, 2] ** 2)
        weights = 1.0 / np.maximum(dist, 1e-9)
        step = (residual * weights[:, None]).sum(axis=0) / weights.sum()
        current = current * Rotation.from_rotvec(step)
        if norm(step) < tol:
            break
    return current.as_matrix()


def median_pose(X: FloatArray) -> FloatArray:
    """Robust centre of poses (N, 4, 4): per-axis median translation, geodesic median rotation."""
    return pose_from_parts(geodesic_median_rotation(X[:, :3, :3]), np.median(X[:, :3, 3], axis=0))


@AGGREGATORS.register("median")
def aggregate_median(frames: Sequence[FrameObservation], context: AggregationContext) -> FloatArray:
    return median_pose(np.stack([f.X for f in frames]))


@AGGREGATORS.register("mean")
def aggregate_mean(frames: Sequence[FrameObservation], context: AggregationContext) -> FloatArray:
    X = np.stack([f.X for f in frames])
    R = Rotation.from_quat(chordal_mean_quat(rotation_from_matrix(X[:, :3, :3]).as_quat())).as_matrix()
    return pose_from_parts(R, X[:, :3, 3].mean(axis=0))


@AGGREGATORS.register("joint")
def aggregate_joint(frames: Sequence[FrameObservation], context: AggregationContext) -> FloatArray:
    start = median_pose(np.stack([f.X for f in frames]))
    object_points = [np.ascontiguousarray(f.object_points.reshape(-1, 1, 3)) for f in frames]
    image_points = [f.image_points.reshape(-1, 2) for f in frames]
    T_headset_board = [invert(f.T_board_headset) for f in frames]

    def compose(params: FloatArray) -> FloatArray:
        delta = pose_from_parts(Rotation.from_rotvec(params[:3]).as_matrix(), params[3:])
        return matmul(start, delta)

    def residuals(params: FloatArray) -> FloatArray:
        X = compose(params)
        out = []
        for obj, img, T_hb in zip(object_points, image_points, T_headset_board, strict=True):
            T_camera_board = matmul(X, T_hb)
            rvec = cv2.Rodrigues(T_camera_board[:3, :3])[0]
            projected, _ = cv2.projectPoints(obj, rvec, T_camera_board[:3, 3].copy(), context.K, context.D)
            out.append((projected.reshape(-1, 2) - img).reshape(-1))
        return np.concatenate(out)

    solution = least_squares(residuals, np.zeros(6), method="lm", x_scale=np.array([1e-2] * 3 + [1e-2] * 3))
    return compose(solution.x)
