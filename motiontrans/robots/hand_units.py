"""Inspire hand joint values: hardware units <-> the model's joint angles.

Two conventions meet here, both in the canonical order (pinky, ring, middle, index, thumb_bend,
thumb_rotation):

- **hardware radians**, what the hand's driver reports and what robot recordings store on
  ``/inspire/joints`` and in ``/action``: the linear servo map of the recording format
  (``motiontrans.recording.schema.inspire_servo_to_rad``; servo 1000 = open, 0 = closed; e.g. an
  open finger reads 0.3377 rad);
- **model radians**, the joint angles of the hand model (MJCF/URDF, ``params``): 0 at the open
  hand, growing to the joint's upper limit when closed. Retargeting, the shards and the policy use
  these.

Both are linear in the servo position, so the map between them is linear and exact: servo 1000 is
the model's lower limit (open) and servo 0 its upper limit (closed).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.contract.types import FloatArray
from motiontrans.recording.schema import INSPIRE_SERVO_MAX, inspire_rad_to_servo, inspire_servo_to_rad
from motiontrans.robots.params import HAND_JOINT_LOWER, HAND_JOINT_UPPER

_LOWER = np.asarray(HAND_JOINT_LOWER)
_SPAN = np.asarray(HAND_JOINT_UPPER) - _LOWER


def servo_from_model_q(q: ArrayLike) -> FloatArray:
    """Model joint angles (..., 6) -> servo units (1000 open .. 0 closed), unclipped."""
    return INSPIRE_SERVO_MAX * (1.0 - (np.asarray(q, dtype=np.float64) - _LOWER) / _SPAN)


def model_q_from_servo(servo: ArrayLike) -> FloatArray:
    """Servo units (..., 6) -> model joint angles, unclipped."""
    return _LOWER + (1.0 - np.asarray(servo, dtype=np.float64) / INSPIRE_SERVO_MAX) * _SPAN


def hardware_rad_from_model_q(q: ArrayLike) -> FloatArray:
    """What the real hand would report for model joint angles ``q`` (what recorders write)."""
    return inspire_servo_to_rad(servo_from_model_q(q))


def model_q_from_hardware_rad(rad: ArrayLike) -> FloatArray:
    """Recorded hardware radians -> model joint angles (what retargeting outputs for robots)."""
    return model_q_from_servo(inspire_rad_to_servo(rad))
