"""A policy's represented chunk back to absolute actions: the inverse of each pose representation
of the loader (``motiontrans.dataset.poses.POSE_REPRESENTATIONS``), used by the policy's ``act``
and by anything that replays represented chunks.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from motiontrans.contract.poses import absolute_from_relative, pose_from_state
from motiontrans.contract.types import HAND_SLICE, ActionChunk, FloatArray
from motiontrans.registry import Registry


def _absolute(T_current: FloatArray, states: FloatArray) -> FloatArray:
    return np.asarray(states, dtype=np.float64)


# Inverse of each pose representation: (current pose (B, 4, 4), represented chunk (B, T, 15)) ->
# absolute states (B, T, 15).
ABSOLUTE_FROM: Registry[Callable[[FloatArray, FloatArray], FloatArray]] = Registry("pose representation")
ABSOLUTE_FROM.add("relative", absolute_from_relative)
ABSOLUTE_FROM.add("absolute", _absolute)


def chunk_from_states(states: FloatArray) -> ActionChunk:
    """Absolute states (T_A, 15) -> the chunk's wrist poses, hand joints and states."""
    states = np.asarray(states, dtype=np.float64)
    return ActionChunk(
        wrist_poses=pose_from_state(states), hand_joints=states[:, HAND_SLICE].copy(), states=states
    )


def absolute_chunk(pose: str, current_pose: FloatArray, represented: FloatArray) -> ActionChunk:
    """One represented chunk (T_A, 15), in representation ``pose``, relative to the current wrist
    pose (4, 4) -> the absolute chunk."""
    current = np.asarray(current_pose, dtype=np.float64)[None]
    states = ABSOLUTE_FROM.get(pose)(current, np.asarray(represented, dtype=np.float64)[None])[0]
    return chunk_from_states(states)
