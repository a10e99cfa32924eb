"""The posable 26-joint OpenXR hand skeleton."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motiontrans.human.hand import (
    BONES,
    DEFAULT_SKELETON,
    MIRROR,
    NUM_HAND_ANGLES,
    PRESET_NAMES,
    angles_from,
    hand_forward,
    interpolate_angles,
    preset,
)
from motiontrans.human.keypoints import OPENXR_INDEX

TIPS = [5, 10, 15, 20, 25]


def random_wrist(seed: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = np.random.default_rng(seed).uniform(-1, 1, 3)
    return T


def random_angles(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-0.2, 1.5, NUM_HAND_ANGLES)


def bone_lengths(P: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(P[b] - P[a]) for a, b in BONES])


def test_shapes_and_unit_quaternions():
    pose = hand_forward(random_angles(0), random_wrist(0))
    assert pose.positions.shape == (26, 3) and pose.orientations.shape == (26, 4)
    np.testing.assert_allclose(np.linalg.norm(pose.orientations, axis=1), 1.0, atol=1e-12)
    assert pose.mano21().shape == (21, 3)
    np.testing.assert_array_equal(pose.joint("index_tip"), pose.positions[10])


@pytest.mark.parametrize("seed", range(5))
def test_bone_lengths_are_preserved(seed):
    pose = hand_forward(random_angles(seed), random_wrist(seed))
    np.testing.assert_allclose(bone_lengths(pose.positions), DEFAULT_SKELETON.bone_lengths(), atol=1e-12)


def test_hand_length_is_typical_adult():
    P = hand_forward().positions
    length = np.linalg.norm(P[OPENXR_INDEX["middle_tip"]] - P[OPENXR_INDEX["wrist"]])
    assert 0.17 < length < 0.20
    scaled = DEFAULT_SKELETON.scaled(0.9)
    np.testing.assert_allclose(scaled.bone_lengths(), 0.9 * DEFAULT_SKELETON.bone_lengths(), atol=1e-15)
    np.testing.assert_allclose(hand_forward(skeleton=scaled).positions, 0.9 * P, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_orientations_follow_the_bones(seed):
    T = random_wrist(seed)
    pose = hand_forward(random_angles(seed), T)
    R = pose.rotations()
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    for a, b in BONES:
        bone = pose.positions[b] - pose.positions[a]
        np.testing.assert_allclose(-R[a][:, 2], bone / np.linalg.norm(bone), atol=1e-12)
    for tip in TIPS:  # tips take their distal bone's orientation
        np.testing.assert_allclose(R[tip], R[tip - 1], atol=1e-12)
    np.testing.assert_allclose(R[1], T[:3, :3], atol=1e-12)  # wrist joint = the given wrist pose
    np.testing.assert_allclose(pose.positions[1], T[:3, 3], atol=1e-12)
    np.testing.assert_allclose(pose.positions[0], (pose.positions[11] + pose.positions[12]) / 2, atol=1e-12)


def test_open_hand_axes_follow_openxr():
    R = hand_forward().rotations()
    # +Y out of the back of the hand (the wrist's +Y) for every long-finger joint, -Z distal,
    # and X towards the little finger for a right hand.
    for j in range(6, 26):
        assert R[j][:, 1] @ np.array([0, 1, 0]) > 0.95
        assert -R[j][:, 2] @ np.array([0, 0, -1]) > 0.9
    P = hand_forward().positions
    assert P[OPENXR_INDEX["little_proximal"], 0] > P[OPENXR_INDEX["index_proximal"], 0]
    assert P[OPENXR_INDEX["thumb_tip"], 0] < P[OPENXR_INDEX["index_proximal"], 0]


def test_fist_closes_and_open_extends():
    open_pose = hand_forward(preset("open"))
    fist = hand_forward(preset("fist"))
    palm_o, palm_f = open_pose.positions[0], fist.positions[0]
    d_open = np.linalg.norm(open_pose.positions[TIPS[1:]] - palm_o, axis=1)
    d_fist = np.linalg.norm(fist.positions[TIPS[1:]] - palm_f, axis=1)
    assert np.all(d_open > 0.09) and np.all(d_fist < 0.05)
    # Fist fingertips are on the palm side (-Y of the wrist).
    assert np.all(fist.positions[TIPS[1:], 1] < -0.015)


def test_pinch_and_point_presets():
    pinch = hand_forward(preset("pinch")).positions
    assert np.linalg.norm(pinch[5] - pinch[10]) < 0.02
    point = hand_forward(preset("point")).positions
    assert np.linalg.norm(point[10] - point[0]) > 0.12
    assert np.linalg.norm(point[15] - point[0]) < 0.05
    for name in PRESET_NAMES:
        assert preset(name).shape == (NUM_HAND_ANGLES,)
    with pytest.raises(KeyError):
        preset("jazz_hands")


def test_left_is_the_mirror_of_right():
    angles = random_angles(7)
    right = hand_forward(angles, side="right")
    left = hand_forward(angles, side="left")
    np.testing.assert_allclose(left.positions, right.positions * [-1, 1, 1], atol=1e-15)
    R_l, R_r = left.rotations(), right.rotations()
    np.testing.assert_allclose(R_l, MIRROR @ R_r @ MIRROR, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R_l), 1.0, atol=1e-12)
    # Left X points to the thumb side: the index MCP has smaller x than the little MCP in its own X.
    P = hand_forward(side="left").positions
    assert P[OPENXR_INDEX["index_proximal"], 0] > P[OPENXR_INDEX["little_proximal"], 0]
    T = random_wrist(8)
    placed = hand_forward(angles, T, side="left")
    np.testing.assert_allclose(placed.positions, left.positions @ T[:3, :3].T + T[:3, 3], atol=1e-12)
    with pytest.raises(ValueError):
        hand_forward(side="middle")  # type: ignore[arg-type]


def test_interpolation_and_named_angles():
    a, b = preset("open"), preset("fist")
    np.testing.assert_array_equal(interpolate_angles(a, b, 0.0), a)
    np.testing.assert_array_equal(interpolate_angles(a, b, 1.0), b)
    np.testing.assert_allclose(interpolate_angles(a, b, 0.5), (a + b) / 2)
    assert interpolate_angles(a, b, [0.0, 0.25, 1.0]).shape == (3, NUM_HAND_ANGLES)
    v = angles_from({"index_pip_flex": 0.5})
    assert v.sum() == 0.5
    with pytest.raises(KeyError):
        angles_from({"index_knuckle": 1.0})
    with pytest.raises(ValueError):
        hand_forward(np.zeros(5))
