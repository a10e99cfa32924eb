"""Where the robot hand base goes on the human hand: on the wrist, or so that the grasp centres meet.

Upstream (and the paper's text) puts the robot hand base on the human wrist frame with a fixed
transform and nothing else. The two hands are not the same size, though: the Inspire hand's palm is
longer than a human's (finger roots 13.6 cm from the hand base against the human knuckles' 7.5 cm
from the wrist) and its fingers shorter, so a human grasp replayed with the wrists aligned puts the
robot's grasp centre 4.3 cm further along the fingers than the human's (the index tip of a press,
4.0 cm): at closing the robot grasps beyond the object (issue 25, measured 3.8-5.2 cm).

The fix keeps the fixed-transform rule and changes only which point of the hand it aligns: the
robot hand base is shifted, in its own frame, by ``share * (c_human * s - c_robot)`` where
``c_human`` is the centre of a human power grasp in the hand base frame of the reference hand,
``s`` the operator's size against that hand (the median wrist -> middle knuckle distance of the
session's keypoints over the reference one; the palm is rigid, so this is the skeleton scale) and
``c_robot`` the Inspire hand's grasp centre. ``share`` 0 is the wrist placement (upstream).

The keypoints the retargeting objective sees are unchanged: every method works on vectors from the
wrist keypoint, so a translation of the frame does not change the fitted hand joints.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.robots.portable import matmul

# The centre of the avatar's power grasp (what a demonstrator centres on an object) in the robot
# hand base frame put on its wrist (x palm normal, y index side, z fingers), for the reference
# skeleton (motiontrans.human.hand.DEFAULT_SKELETON, hand length 0.185 m). tests/retarget check it
# against the simulated demonstrator's grasp frame.
HUMAN_GRASP_CENTRE_M: tuple[float, float, float] = (0.036, 0.008, 0.092)
# Wrist -> middle finger knuckle (MANO keypoints 0 -> 9) of the reference skeleton: rigid in every
# pose, so it measures the operator's hand size from tracked keypoints alone.
REFERENCE_PALM_LENGTH_M = 0.08201
# The Inspire hand's grasp centre (a wide object against the palm) in its hand base frame.
ROBOT_GRASP_CENTRE_M: tuple[float, float, float] = (0.045, 0.0, 0.135)


def palm_length(keypoints: ArrayLike) -> float:
    """Median wrist -> middle knuckle distance (m) of MANO keypoints (N, 21, 3); the reference
    length when there are no frames."""
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.size == 0:
        return REFERENCE_PALM_LENGTH_M
    return float(np.median(np.linalg.norm(kp[:, 9] - kp[:, 0], axis=-1)))


def grasp_centre_offset(keypoints: ArrayLike, share: float = 1.0) -> FloatArray:
    """The hand base shift (3,) in its own frame that puts ``share`` of the way the robot's grasp
    centre onto the operator's (from the session's keypoints (N, 21, 3))."""
    scale = palm_length(keypoints) / REFERENCE_PALM_LENGTH_M
    human = np.asarray(HUMAN_GRASP_CENTRE_M) * scale
    return float(share) * (human - np.asarray(ROBOT_GRASP_CENTRE_M))


def shifted(T_camera_handbase: ArrayLike, offset: ArrayLike) -> FloatArray:
    """Hand base poses (N, 4, 4) moved by ``offset`` (3,) along their own axes."""
    T = np.array(T_camera_handbase, dtype=np.float64)
    T[..., :3, 3] += matmul(T[..., :3, :3], np.asarray(offset, dtype=np.float64))  # no BLAS gemv
    return T
