"""Frame chains of the retarget stage and the Franka reachability check."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.geometry import invert
from motiontrans.human.hand import hand_forward, preset
from motiontrans.human.keypoints import stabilised_wrist_frame
from motiontrans.retarget.config import ReachabilityConfig, look_at_base_camera
from motiontrans.retarget.frames import human_hand_in_camera, robot_hand_base_in_camera, world_to_camera
from motiontrans.retarget.reach import check_reachability
from motiontrans.robots import params as P
from motiontrans.robots.kinematics import FrankaKinematics


def _pose(rotvec, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = t
    return T


def test_world_to_camera_is_the_calibration_chain():
    head = np.stack([_pose([0.1, 0.2, -0.3], [0.0, 1.2, 0.1]), _pose([0.0, -0.4, 0.0], [0.1, 1.1, 0.0])])
    vr_to_camera = _pose([3.0, 0.1, 0.0], [0.06, 0.02, 0.09])
    p = np.array([0.05, 1.0, -0.4, 1.0])
    T = world_to_camera(vr_to_camera, head)
    for k in range(2):
        np.testing.assert_allclose(T[k] @ p, vr_to_camera @ np.linalg.inv(head[k]) @ p, atol=1e-12)


def test_human_hand_base_is_the_stabilised_wrist_turned_by_the_mount():
    T_world_wrist = _pose([0.2, -0.1, 0.3], [0.05, 1.0, -0.4])
    joints = hand_forward(preset("relaxed"), T_world_wrist).positions[None]
    head = _pose([0.0, 0.1, 0.0], [0.0, 1.2, 0.0])[None]
    vr_to_camera = _pose([np.pi, 0.0, 0.0], [0.0, 0.0, 0.0])
    kp_cam, T_cam_hb, kp_hb = human_hand_in_camera(joints, head, vr_to_camera)
    T_cam_world = vr_to_camera @ invert(head[0])
    expected = T_cam_world @ stabilised_wrist_frame(joints[0]) @ P.T_STABWRIST_HANDBASE
    np.testing.assert_allclose(T_cam_hb[0], expected, atol=1e-12)
    np.testing.assert_allclose(kp_cam[0, 0], (T_cam_world @ np.append(joints[0, 1], 1.0))[:3], atol=1e-12)
    np.testing.assert_allclose(kp_hb[0, 0], 0.0, atol=1e-12)  # the wrist is the hand base origin
    # Fingers point along the hand base +z, the index lies towards +y of the pinky.
    assert kp_hb[0, 12, 2] > 0.15 and kp_hb[0, 5, 1] > kp_hb[0, 17, 1]


def test_robot_hand_base_in_camera():
    T_bf = np.stack([_pose([0.0, np.pi, 0.0], [0.5, 0.0, 0.3]), _pose([0.1, 3.0, 0.0], [0.4, 0.1, 0.2])])
    T_bc = _pose([-2.0, 0.0, 0.5], [0.0, 0.3, 0.6])
    out = robot_hand_base_in_camera(T_bf, T_bc)
    for k in range(2):
        np.testing.assert_allclose(out[k], np.linalg.inv(T_bc) @ T_bf[k] @ P.T_FLANGE_HANDBASE, atol=1e-12)


def test_nominal_camera_looks_at_the_workspace():
    T = ReachabilityConfig().T_base_camera()
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) > 0
    assert R[2, 1] < 0  # image y (down) points down in the world
    target = np.asarray(ReachabilityConfig().camera_target)
    d = (target - T[:3, 3]) / np.linalg.norm(target - T[:3, 3])
    np.testing.assert_allclose(R[:, 2], d, atol=1e-12)
    np.testing.assert_allclose(look_at_base_camera((0, 0, 1), (1, 0, 1))[:3, 2], (1, 0, 0))


def test_reachability():
    kin = FrankaKinematics()
    rng = np.random.default_rng(0)
    q = np.array(P.PANDA_HOME_Q) + rng.normal(0.0, 0.2, size=(3, 7))
    poses = np.stack([kin.hand_base_pose(np.clip(qq, kin.lower, kin.upper)) for qq in q])
    far = poses[-1].copy()
    far[:3, 3] = (2.0, 0.0, 0.5)
    reach = check_reachability(
        np.concatenate([poses, far[None]]), np.eye(4), ReachabilityConfig(restarts=1), kin
    )
    np.testing.assert_array_equal(reach.reachable, [True, True, True, False])
    assert reach.unreachable_share == 0.25
    assert reach.position_error[:3].max() < 2e-3
