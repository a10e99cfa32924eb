"""Hand fingertip FK/Jacobians and arm FK/IK (pinocchio)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motiontrans.robots import params as P

from .conftest import random_arm_q, random_hand_q


def test_fingertips_at_zero_are_the_reference_positions(hand_kin):
    tips = hand_kin.fingertip_positions(np.zeros(6))
    np.testing.assert_allclose(tips[0], (0.044, 0.113, 0.119), atol=1e-12)
    np.testing.assert_allclose(tips[1], (0.003, 0.029, 0.214), atol=1e-12)
    assert tips[2, 2] == pytest.approx(0.217, abs=1e-12)
    np.testing.assert_allclose(tips[4], (0.003, -0.039, 0.204), atol=1e-12)


def test_canonical_order_drives_the_right_finger(hand_kin):
    base = hand_kin.fingertip_positions(np.zeros(6))
    # index_proximal is canonical slot 3: only the index tip moves, towards the palm side (+x).
    moved = hand_kin.fingertip_positions([0, 0, 0, 0.8, 0, 0])
    changed = np.linalg.norm(moved - base, axis=1) > 1e-9
    assert changed.tolist() == [False, True, False, False, False]
    assert moved[1, 0] > base[1, 0] + 0.03
    # thumb rotation (slot 5) swings the thumb tip to the palm side and towards the pinky.
    thumb = hand_kin.fingertip_positions([0, 0, 0, 0, 0, 1.0])[0]
    assert thumb[0] > base[0, 0] and thumb[1] < base[0, 1]


def test_closed_hand_curls_towards_the_palm(hand_kin):
    closed = hand_kin.fingertip_positions(P.HAND_JOINT_UPPER)
    open_ = hand_kin.fingertip_positions(P.HAND_OPEN_Q)
    assert np.all(closed[1:, 2] < open_[1:, 2] - 0.09)
    assert np.all(closed[1:, 0] > 0.03)


def test_thumb_can_pinch_the_index(hand_kin):
    tips = hand_kin.fingertip_positions([0.0, 0.0, 0.0, 0.81, 0.35, 0.83])
    assert np.linalg.norm(tips[0] - tips[1]) < 0.01


def test_jacobians_match_finite_differences(hand_kin):
    rng = np.random.default_rng(0)
    eps = 1e-6
    for q in random_hand_q(rng, 5):
        pos, J = hand_kin.fingertip_jacobians(q)
        np.testing.assert_allclose(pos, hand_kin.fingertip_positions(q), atol=1e-15)
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = eps
            fd = (hand_kin.fingertip_positions(q + dq) - hand_kin.fingertip_positions(q - dq)) / (2 * eps)
            np.testing.assert_allclose(J[:, :, i], fd, atol=1e-8)


def test_batch_equals_single_calls(hand_kin):
    Q = random_hand_q(np.random.default_rng(1), 7)
    batch = hand_kin.fingertip_positions_batch(Q)
    assert batch.shape == (7, 5, 3)
    for q, tips in zip(Q, batch, strict=True):
        np.testing.assert_array_equal(tips, hand_kin.fingertip_positions(q))
    assert hand_kin.fingertip_positions_batch(np.zeros((0, 6))).shape == (0, 5, 3)


def test_arm_zero_pose_flange_is_the_known_one(arm_kin):
    T = arm_kin.flange_pose(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], (0.088, 0.0, 0.926), atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    q = random_arm_q(np.random.default_rng(2), 1)[0]
    np.testing.assert_allclose(
        arm_kin.hand_base_pose(q), arm_kin.flange_pose(q) @ P.T_FLANGE_HANDBASE, atol=1e-12
    )


def test_ik_reaches_random_reachable_poses(arm_kin):
    rng = np.random.default_rng(3)
    for k, q_true in enumerate(random_arm_q(rng, 20)):
        target = arm_kin.hand_base_pose(q_true)
        res = arm_kin.ik(target, seed=k)
        assert res.success, (k, res)
        reached = arm_kin.hand_base_pose(res.q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-3
        cos = (np.trace(reached[:3, :3].T @ target[:3, :3]) - 1) / 2
        assert math.degrees(math.acos(min(1.0, cos))) < 0.5
        assert np.all(res.q >= arm_kin.lower) and np.all(res.q <= arm_kin.upper)
        assert res.position_error < 1e-3 and res.rotation_error < math.radians(0.5)


def test_ik_flange_target_and_warm_start(arm_kin):
    q_true = np.array(P.PANDA_HOME_Q) + 0.2
    target = arm_kin.flange_pose(q_true)
    res = arm_kin.ik(target, q0=q_true + 0.01, frame=P.FLANGE_FRAME)
    assert res.success and res.iterations < 10
    q, success, pos_err, rot_err = res
    assert success and q is res.q and pos_err == res.position_error and rot_err == res.rotation_error
    np.testing.assert_allclose(arm_kin.flange_pose(res.q)[:3, 3], target[:3, 3], atol=1e-4)


def test_ik_unreachable_target_fails_inside_limits(arm_kin):
    target = np.eye(4)
    target[:3, 3] = (2.0, 0.0, 0.5)  # far outside the ~0.9 m reach
    res = arm_kin.ik(target, restarts=1, max_iters=60)
    assert not res.success
    assert res.position_error > 0.5
    assert np.all(res.q >= arm_kin.lower) and np.all(res.q <= arm_kin.upper)


def test_arm_jacobian_matches_finite_differences(arm_kin):
    q = np.array(P.PANDA_HOME_Q)
    J = arm_kin.jacobian(q)
    eps = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = eps
        fd = (arm_kin.hand_base_pose(q + dq)[:3, 3] - arm_kin.hand_base_pose(q - dq)[:3, 3]) / (2 * eps)
        np.testing.assert_allclose(J[:3, i], fd, atol=1e-8)
