from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans import geometry as g


def _random_poses(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return g.pose_matrix(rng.normal(size=(n, 3)), Rotation.random(n, random_state=seed).as_quat())


def test_invert_is_exact_inverse() -> None:
    T = _random_poses(5)
    np.testing.assert_allclose(g.invert(T) @ T, np.broadcast_to(np.eye(4), (5, 4, 4)), atol=1e-12)


def test_pos_quat_round_trip() -> None:
    T = _random_poses(4, seed=1)
    pos, quat = g.matrix_to_pos_quat(T)
    np.testing.assert_allclose(g.pose_matrix(pos, quat), T, atol=1e-12)


def test_rot6d_is_first_two_rows_and_round_trips() -> None:
    R = Rotation.from_euler("xyz", [0.1, -0.4, 1.2]).as_matrix()
    d6 = g.rot6d_from_matrix(R)
    np.testing.assert_array_equal(d6, np.concatenate([R[0], R[1]]))
    np.testing.assert_allclose(g.matrix_from_rot6d(d6), R, atol=1e-12)


def test_transform_points() -> None:
    T = g.pose_matrix([1.0, 2.0, 3.0], Rotation.from_euler("z", 90, degrees=True).as_quat())
    out = g.transform_points(T, np.array([[1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(out, [[1.0, 3.0, 3.0]], atol=1e-12)


def test_interpolate_poses_midpoint_and_clamp() -> None:
    T0 = g.pose_matrix([0.0, 0.0, 0.0], [0, 0, 0, 1])
    T1 = g.pose_matrix([2.0, 0.0, 0.0], Rotation.from_euler("z", 90, degrees=True).as_quat())
    out = g.interpolate_poses([0.0, 1.0], np.stack([T0, T1]), [0.5, 2.0])
    np.testing.assert_allclose(out[0, :3, 3], [1.0, 0.0, 0.0])
    angle = Rotation.from_matrix(out[0, :3, :3]).as_euler("xyz", degrees=True)[2]
    assert abs(angle - 45.0) < 1e-9
    np.testing.assert_allclose(out[1], T1, atol=1e-12)
