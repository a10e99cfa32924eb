"""The parameter source: published numbers, derived frames and the fixed transforms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motiontrans.robots import params as P


def test_dh_rows_are_the_published_table():
    assert [r.a for r in P.PANDA_DH] + [P.PANDA_FLANGE_DH.a] == [0, 0, 0, 0.0825, -0.0825, 0, 0.088, 0]
    assert [r.d for r in P.PANDA_DH] + [P.PANDA_FLANGE_DH.d] == [0.333, 0, 0.316, 0, 0.384, 0, 0, 0.107]
    h = math.pi / 2
    assert [r.alpha for r in P.PANDA_DH] + [P.PANDA_FLANGE_DH.alpha] == [0, -h, h, h, -h, h, h, 0]
    assert len(P.PANDA_JOINT_LOWER) == len(P.PANDA_JOINT_UPPER) == len(P.PANDA_VELOCITY_LIMIT) == 7
    assert all(lo < hi for lo, hi in zip(P.PANDA_JOINT_LOWER, P.PANDA_JOINT_UPPER, strict=True))
    assert all(
        lo <= q <= hi
        for lo, q, hi in zip(P.PANDA_JOINT_LOWER, P.PANDA_HOME_Q, P.PANDA_JOINT_UPPER, strict=True)
    )


def test_dh_origin_is_rx_then_tz():
    pos, R = P.DHRow(-0.0825, 0.384, -math.pi / 2).origin()
    assert pos == (-0.0825, 0.384, 0.0)
    np.testing.assert_array_equal(R, [[1, 0, 0], [0, 0, 1], [0, -1, 0]])


def test_canonical_hand_order_is_the_hardware_order():
    assert P.HAND_JOINT_ORDER == ("pinky", "ring", "middle", "index", "thumb_bend", "thumb_rotation")
    assert P.HAND_JOINT_NAMES[4] == "hand_thumb_proximal_pitch"
    assert P.HAND_JOINT_NAMES[5] == "hand_thumb_proximal_yaw"
    assert P.HAND_JOINT_UPPER == (1.47, 1.47, 1.47, 1.47, 0.6, 1.308)
    assert P.FINGERTIP_FRAMES == (
        "hand_thumb_tip",
        "hand_index_tip",
        "hand_middle_tip",
        "hand_ring_tip",
        "hand_pinky_tip",
    )


def test_finger_tips_at_zero_match_the_reference():
    tips = {f.name: f.tip_at_zero for f in P.FINGERS}
    np.testing.assert_allclose(tips["index"], (0.003, 0.029, 0.214), atol=1e-12)
    np.testing.assert_allclose(tips["middle"][2], 0.217, atol=1e-12)
    np.testing.assert_allclose(tips["pinky"], (0.003, -0.039, 0.204), atol=1e-12)
    assert P.THUMB.joint_points()[-1] == (0.044, 0.113, 0.119)
    for f in P.FINGERS:
        assert f.proximal_length == 0.032
        # The tilted tip offset has the finger's nominal length.
        assert math.isclose(float(np.linalg.norm(f.tip_offset)), f.tip_length, rel_tol=1e-12)


def test_mount_transform_is_a_frozen_rigid_transform():
    T = P.T_FLANGE_HANDBASE
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-15)
    assert T[2, 3] == P.MOUNT_OFFSET_Z
    with pytest.raises(ValueError):
        T[0, 0] = 2.0
    T_world_flange = np.eye(4)
    T_world_flange[:3, 3] = (0.1, 0.2, 0.3)
    np.testing.assert_allclose(
        P.flange_from_hand_base(P.hand_base_from_flange(T_world_flange)), T_world_flange, atol=1e-15
    )


def test_stabilised_wrist_to_hand_base_axes():
    R = P.T_STABWRIST_HANDBASE[:3, :3]
    assert np.linalg.det(R) == pytest.approx(1.0)
    # robot x (palm normal) = human y, robot y (towards index) = -human x, z shared.
    np.testing.assert_array_equal(R[:, 0], [0, 1, 0])
    np.testing.assert_array_equal(R[:, 1], [-1, 0, 0])
    np.testing.assert_array_equal(R[:, 2], [0, 0, 1])
    np.testing.assert_array_equal(P.T_STABWRIST_HANDBASE[:3, 3], [0, 0, 0])


def test_mimic_and_clip_helpers():
    assert P.finger_mimic(0.0) == P.FINGER_MIMIC_OFFSET
    assert P.finger_mimic(1.0) == pytest.approx(1.06399 - 0.04545)
    np.testing.assert_array_equal(P.clip_hand_q([-1, 2, 0.5, 0, 1, 2]), [0, 1.47, 0.5, 0, 0.6, 1.308])
