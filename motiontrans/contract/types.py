"""The records that cross the policy socket and the robot interface, and the state layout.

A **state** is 15 values (:data:`STATE_NAMES`): wrist (hand base) position in the camera frame (3),
rot6d (6: the first two ROWS of the rotation matrix) and the 6 hand joints in model radians, in the
canonical order :data:`HAND_JOINT_ORDER`. The dataset's schema, the loader and the wire protocol's
``state_names`` all take the layout from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

# Canonical (hardware) order of the Inspire hand's 6 actuated joints.
HAND_JOINT_ORDER: tuple[str, ...] = (
    "pinky",
    "ring",
    "middle",
    "index",
    "thumb_bend",
    "thumb_rotation",
)
# Embodiment codes of the loader (``embodiment`` tensor) and of the normaliser statistics' keys.
EMBODIMENTS: tuple[str, ...] = ("human", "robot")

POSITION_NAMES: tuple[str, ...] = ("x", "y", "z")
ROT6D_NAMES: tuple[str, ...] = ("r11", "r12", "r13", "r21", "r22", "r23")
HAND_NAMES: tuple[str, ...] = tuple(f"hand_{name}" for name in HAND_JOINT_ORDER)
STATE_NAMES: tuple[str, ...] = POSITION_NAMES + ROT6D_NAMES + HAND_NAMES
STATE_DIM = len(STATE_NAMES)  # 15
POSITION_SLICE = slice(0, 3)
ROT6D_SLICE = slice(3, 9)
HAND_SLICE = slice(9, 15)


@dataclass(frozen=True)
class Observation:
    """What a robot has at run time.

    ``image``: the raw camera frame, RGB uint8 (H, W, 3), any size (the crop scales with it), or
    (T_I, H, W, 3) oldest first when the policy uses an image history. ``wrist_poses``: the
    wrist (hand base) pose in the camera frame, (T_P, 4, 4) oldest first, the last one current.
    ``hand_joints``: the 6 hand joints (radians) at the same steps, (T_P, 6).
    """

    image: NDArray[np.uint8]
    wrist_poses: FloatArray
    hand_joints: FloatArray
    task: str
    embodiment: str = "robot"


@dataclass(frozen=True)
class ActionChunk:
    wrist_poses: FloatArray  # (T_A, 4, 4), camera frame, absolute
    hand_joints: FloatArray  # (T_A, 6)
    states: FloatArray  # (T_A, 15): position, rot6d, hand


@dataclass(frozen=True)
class RobotFrame:
    """One sample of the robot: ``image`` (RGB uint8 (H, W, 3), or None when not asked for),
    ``wrist_pose`` (4, 4) hand base in the camera frame, ``hand_joints`` (6,) model radians,
    ``T_base_camera`` (4, 4) the camera in the robot base, ``t`` the robot clock (s); the arm's
    measured joints ``arm_q`` / ``arm_dq`` (7,) where the robot reports them (recordings need them).
    ``commanded_wrist_pose`` (4, 4): the set-point the arm is servoing to, as the robot accepted it
    (its own reach limits applied; a Franka reports it as ``O_T_EE_c``), where the robot reports it:
    the ``commanded`` anchor reads it, so an out-of-reach command that the robot clamped is not
    built upon (None: the last command sent stands for it)."""

    t: float
    image: NDArray[np.uint8] | None
    wrist_pose: FloatArray
    hand_joints: FloatArray
    T_base_camera: FloatArray
    arm_q: FloatArray | None = None
    arm_dq: FloatArray | None = None
    commanded_wrist_pose: FloatArray | None = None


@dataclass(frozen=True)
class RobotCommand:
    """A set-point for one control tick, in the frame of :class:`RobotFrame`. ``hold``: the
    watchdog's command (the last safe one repeated, no fresh action was available)."""

    wrist_pose: FloatArray
    hand_joints: FloatArray
    hold: bool = False
