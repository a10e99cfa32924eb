"""Relative poses and rot6d: exact values on hand-made poses, and the round trip."""

from __future__ import annotations

import numpy as np

from motiontrans.dataset.poses import (
    PoseInputs,
    absolute,
    absolute_from_relative,
    chunk_relative,
    pose_from_state,
    relative_states,
    state_from_pose,
    window_indices,
)
from motiontrans.geometry import pose_matrix

# 90 degrees about z: x -> y, y -> -x
RZ90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def make_pose(R: np.ndarray, p: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def test_rot6d_is_the_first_two_rows() -> None:
    state = state_from_pose(make_pose(RZ90, [1, 2, 3]), np.arange(6.0))
    np.testing.assert_array_equal(state, [1, 2, 3, 0, -1, 0, 1, 0, 0, 0, 1, 2, 3, 4, 5])


def test_relative_pose_exact_values() -> None:
    T_ref = make_pose(RZ90, [1.0, 2.0, 3.0])
    # the target: 0.5 m further along the reference's own x axis (world +y), turned another 90 deg
    T_seq = make_pose(RZ90 @ RZ90, [1.0, 2.5, 3.0])[None]
    rel = relative_states(T_ref, T_seq, np.full((1, 6), 0.7))
    # in the reference frame: +0.5 along x, rotation 90 deg about z
    np.testing.assert_allclose(rel[0], [0.5, 0, 0, 0, -1, 0, 1, 0, 0, *[0.7] * 6], atol=1e-15)


def test_relative_round_trip_gives_the_absolute_states_back() -> None:
    rng = np.random.default_rng(3)
    quat = rng.normal(size=(5, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    T = pose_matrix(rng.normal(size=(5, 3)), quat)
    hand = rng.uniform(0, 1.4, size=(5, 6))
    rel = relative_states(T[0], T, hand)
    np.testing.assert_allclose(rel[0], [0, 0, 0, 1, 0, 0, 0, 1, 0, *hand[0]], atol=1e-12)  # identity
    back = absolute_from_relative(T[0], rel)
    np.testing.assert_allclose(back, state_from_pose(T, hand), atol=1e-12)
    np.testing.assert_allclose(pose_from_state(state_from_pose(T, hand)), T, atol=1e-12)


def test_representations_on_a_batch() -> None:
    T_cur = np.stack([make_pose(RZ90, [1, 0, 0]), np.eye(4)])
    T_hist = np.stack([T_cur, T_cur], axis=1)
    T_act = np.stack([np.stack([make_pose(np.eye(3), [1, 0, 0])] * 3)] * 2)
    hand_h, hand_a = np.zeros((2, 2, 6)), np.ones((2, 3, 6))
    inputs = PoseInputs(T_cur, T_hist, hand_h, T_act, hand_a)
    rel = chunk_relative(inputs)
    np.testing.assert_allclose(rel.proprio[..., :9], np.broadcast_to([0, 0, 0, 1, 0, 0, 0, 1, 0], (2, 2, 9)))
    # sample 0: target at the reference origin, rotated -90 deg relative to it
    np.testing.assert_allclose(rel.action[0, 0, :9], [0, 0, 0, 0, 1, 0, -1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(rel.action[1, 0, :9], [1, 0, 0, 1, 0, 0, 0, 1, 0])
    ab = absolute(inputs)
    np.testing.assert_allclose(ab.action[0, 0, :9], [1, 0, 0, 1, 0, 0, 0, 1, 0])
    np.testing.assert_allclose(ab.action[..., 9:], 1.0)


def test_window_indices_pad_at_both_edges() -> None:
    frames = np.array([10, 11, 14])
    start, end = np.full(3, 10), np.full(3, 15)  # episode rows 10..14
    rows, pad = window_indices(frames, start, end, np.array([-1, 0, 1, 2]))
    np.testing.assert_array_equal(rows, [[10, 10, 11, 12], [10, 11, 12, 13], [13, 14, 14, 14]])
    np.testing.assert_array_equal(pad, [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 1]])
