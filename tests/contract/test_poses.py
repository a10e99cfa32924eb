"""The contract's numpy pose math gives SciPy's bits (the safety box's rotation limits moved off
SciPy without changing a command), and the numbers it spells out equal their sources'."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.contract.actions import ABSOLUTE_FROM, absolute_chunk
from motiontrans.contract.poses import (
    matrix_from_rotvec,
    pose_from_state,
    relative_states,
    rotvec_from_matrix,
    state_from_pose,
)
from motiontrans.contract.safety import INSPIRE_HAND_LOWER, INSPIRE_HAND_UPPER, SafetyConfig
from motiontrans.contract.types import HAND_JOINT_ORDER, STATE_DIM, STATE_NAMES
from motiontrans.interim import HAND_JOINT_ORDER as INTERIM_ORDER
from motiontrans.robots import params


def _rotations(n: int, seed: int) -> np.ndarray:
    big = Rotation.random(n, random_state=seed).as_matrix()
    small = Rotation.from_rotvec(np.random.default_rng(seed).normal(size=(n, 3)) * 5e-4).as_matrix()
    half_turns = Rotation.from_rotvec(np.pi * np.eye(3)).as_matrix()  # the angle's upper end
    return np.concatenate([big, small, half_turns, np.eye(3)[None]])


def test_rotvec_from_matrix_is_scipys_bit_for_bit() -> None:
    for R in _rotations(3000, 0):
        assert np.array_equal(rotvec_from_matrix(R), Rotation.from_matrix(R).as_rotvec())


def test_matrix_from_rotvec_is_scipys_bit_for_bit() -> None:
    rng = np.random.default_rng(1)
    vectors = np.concatenate(
        [rng.normal(size=(3000, 3)), rng.normal(size=(3000, 3)) * 4e-4, np.zeros((1, 3))]
    )
    for v in vectors:
        assert np.array_equal(matrix_from_rotvec(v), Rotation.from_rotvec(v).as_matrix())


def test_a_relative_chunk_decodes_to_the_absolute_one() -> None:
    rng = np.random.default_rng(2)
    T = np.tile(np.eye(4), (5, 1, 1))
    T[:, :3, :3] = Rotation.random(5, random_state=3).as_matrix()
    T[:, :3, 3] = rng.normal(size=(5, 3))
    hand = rng.uniform(0, 1, (5, 6))
    current = T[0]
    chunk = absolute_chunk("relative", current, relative_states(current, T[None], hand[None])[0])
    np.testing.assert_allclose(chunk.wrist_poses, T, atol=1e-12)
    np.testing.assert_array_equal(chunk.hand_joints, hand)
    np.testing.assert_array_equal(chunk.states[:, 9:], hand)
    absolute = absolute_chunk("absolute", current, state_from_pose(T, hand))
    np.testing.assert_array_equal(absolute.wrist_poses, pose_from_state(state_from_pose(T, hand)))
    assert ABSOLUTE_FROM.names() == ["absolute", "relative"]


def test_the_contract_spells_out_its_sources_numbers() -> None:
    assert HAND_JOINT_ORDER == params.HAND_JOINT_ORDER == INTERIM_ORDER
    assert (INSPIRE_HAND_LOWER, INSPIRE_HAND_UPPER) == (params.HAND_JOINT_LOWER, params.HAND_JOINT_UPPER)
    assert (SafetyConfig().hand_lower, SafetyConfig().hand_upper) == (INSPIRE_HAND_LOWER, INSPIRE_HAND_UPPER)
    assert STATE_DIM == len(STATE_NAMES) == 15
    assert STATE_NAMES[9:] == tuple(f"hand_{name}" for name in params.HAND_JOINT_ORDER)


def test_a_non_orthogonal_matrix_is_projected_as_scipy_does() -> None:
    R = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix() * (1 + 1e-6)
    np.testing.assert_allclose(rotvec_from_matrix(R), Rotation.from_matrix(R).as_rotvec(), atol=1e-12)
