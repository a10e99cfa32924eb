"""Frames of the retarget stage: VR world -> camera, keypoints -> robot hand base pose.

Human sessions (REFERENCE 1-3):

- A VR-world point reaches the camera at time t as
  ``p_cam = vr_to_camera @ inv(T_world_headset(t)) @ p_world`` (``vr_to_camera`` = T_camera_headset
  from the calibrate stage; the ZED is rigid on the headset).
- The 26 OpenXR joints map to the 21 MANO keypoints (``motiontrans.human.keypoints``).
- The stabilised wrist frame is built from the keypoints (``stabilised_wrist_frame``), and the robot
  hand base takes its place through the fixed mounting transform ``T_STABWRIST_HANDBASE`` of
  ``motiontrans.robots.params`` (+90 deg about z, same origin):
  ``T_camera_handbase = T_camera_stabwrist @ T_STABWRIST_HANDBASE @ R_align``, with the fixed hand
  alignment ``R_align`` of the ``retarget.alignment`` params (``motiontrans.retarget.alignment``:
  the stabilised frame is rolled ~11 deg about the fingers against the real palm; identity when
  disabled, upstream's rule).
- The retargeting objective sees the keypoints in that hand base frame.

Robot sessions: ``T_camera_handbase = inv(T_base_camera) @ T_base_flange @ T_FLANGE_HANDBASE``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray, invert, transform_points
from motiontrans.human.keypoints import as_mano, stabilised_wrist_frame
from motiontrans.robots import params as P
from motiontrans.robots.portable import matmul


def world_to_camera(vr_to_camera: ArrayLike, T_world_headset: ArrayLike) -> FloatArray:
    """T_camera_world(t) (N, 4, 4) = vr_to_camera @ inv(T_world_headset(t))."""
    return matmul(vr_to_camera, invert(T_world_headset))  # not `@`: dgemm's bits depend on the CPU


def hand_base_from_keypoints(keypoints_camera: ArrayLike, alignment: ArrayLike | None = None) -> FloatArray:
    """T_camera_handbase (N, 4, 4): the robot hand base placed on the human stabilised wrist frame,
    turned by the fixed hand ``alignment`` (3x3, on the right; ``None``: none, upstream's rule)."""
    T = P.hand_base_from_stabilised_wrist(stabilised_wrist_frame(keypoints_camera))
    if alignment is None:
        return T
    T_align = np.eye(4)
    T_align[:3, :3] = np.asarray(alignment, dtype=np.float64)
    return matmul(T, T_align)


def keypoints_in_hand_base(keypoints_camera: ArrayLike, T_camera_handbase: ArrayLike) -> FloatArray:
    """MANO keypoints (N, 21, 3) expressed in the robot hand base frame."""
    return transform_points(invert(T_camera_handbase), as_mano(keypoints_camera))


def human_hand_in_camera(
    joints_world: ArrayLike,
    T_world_headset: ArrayLike,
    vr_to_camera: ArrayLike,
    alignment: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """From OpenXR joints (N, 26, 3) in the VR world: MANO keypoints in the camera frame (N, 21, 3),
    T_camera_handbase (N, 4, 4) (with the hand ``alignment``, 3x3) and the keypoints in the hand
    base frame (N, 21, 3)."""
    kp_cam = as_mano(transform_points(world_to_camera(vr_to_camera, T_world_headset), joints_world))
    T_cam_hb = hand_base_from_keypoints(kp_cam, alignment)
    return kp_cam, T_cam_hb, keypoints_in_hand_base(kp_cam, T_cam_hb)


def robot_hand_base_in_camera(T_base_flange: ArrayLike, T_base_camera: ArrayLike) -> FloatArray:
    """T_camera_handbase (N, 4, 4) of a robot session: flange from the base into the camera frame
    through the recorded extrinsic, then the flange -> hand base mounting."""
    T_camera_flange = matmul(invert(np.asarray(T_base_camera, dtype=np.float64)), T_base_flange)
    return P.hand_base_from_flange(T_camera_flange)
