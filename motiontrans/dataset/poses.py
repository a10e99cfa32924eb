"""State vectors and the pose representations of proprio and actions.

A state is 15 values (``schema.STATE_NAMES``): wrist position (3) + rot6d (6, the first two ROWS of
the rotation matrix) + hand joints (6). Wrist poses are the robot hand base in the camera frame.

Relative ("chunk-relative") representation, as in the reference implementation:
- action step j of the chunk for current step t: ``inv(T_t) @ T_j`` (T_t is the last observed
  pose), hand joints stay absolute;
- proprio history step h: ``inv(T_t) @ T_h``, so the current step is the identity
  (position 0, rot6d (1, 0, 0, 0, 1, 0)).
Absolute representation (the "w/ Abs Pose" ablation): the states themselves. The inverse of each
representation (a policy's chunk back to absolute actions) is ``motiontrans.contract.actions``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

# States and relative <-> absolute are the contract's (the policy's outputs and the robot side use
# the same functions); re-exported for the loader's users.
from motiontrans.contract.poses import absolute_from_relative as absolute_from_relative
from motiontrans.contract.poses import pose_from_state as pose_from_state
from motiontrans.contract.poses import relative_states as relative_states
from motiontrans.contract.poses import state_from_pose as state_from_pose
from motiontrans.contract.types import FloatArray
from motiontrans.registry import Registry


class PoseInputs(NamedTuple):
    """Poses gathered for a batch: current (B, 4, 4), history (B, T_P, ...), chunk (B, T_A, ...)."""

    T_current: FloatArray
    T_history: FloatArray
    hand_history: FloatArray
    T_action: FloatArray
    hand_action: FloatArray


class Represented(NamedTuple):
    proprio: FloatArray  # (B, T_P, 15)
    action: FloatArray  # (B, T_A, 15)


Representation = Callable[[PoseInputs], Represented]

# Pose representations, chosen by ``LoaderConfig.pose``; each names the stats features it uses.
POSE_REPRESENTATIONS: Registry[Representation] = Registry("pose representation")
STATS_KEYS: dict[str, tuple[str, str]] = {
    "relative": ("proprio_relative", "action_relative"),
    "absolute": ("state", "action_absolute"),
}


@POSE_REPRESENTATIONS.register("relative")
def chunk_relative(inputs: PoseInputs) -> Represented:
    """Proprio and actions relative to the current (last observed) wrist pose."""
    return Represented(
        proprio=relative_states(inputs.T_current, inputs.T_history, inputs.hand_history),
        action=relative_states(inputs.T_current, inputs.T_action, inputs.hand_action),
    )


@POSE_REPRESENTATIONS.register("absolute")
def absolute(inputs: PoseInputs) -> Represented:
    """Proprio and actions as absolute camera-frame states (the "w/ Abs Pose" ablation)."""
    return Represented(
        proprio=state_from_pose(inputs.T_history, inputs.hand_history),
        action=state_from_pose(inputs.T_action, inputs.hand_action),
    )


def window_indices(
    frame: NDArray[np.int64],
    episode_start: NDArray[np.int64],
    episode_end: NDArray[np.int64],
    offsets: NDArray,
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Global rows ``frame + offsets`` clamped into each frame's episode, and the padding mask.

    ``episode_end`` is one past the last row. Padded steps repeat the edge frame (as LeRobot does)
    and are flagged True in the mask.
    """
    raw = frame[:, None] + np.asarray(offsets, dtype=np.int64)[None, :]
    lo = episode_start[:, None]
    hi = episode_end[:, None] - 1
    return np.clip(raw, lo, hi), (raw < lo) | (raw > hi)


def history_offsets(proprio_horizon: int) -> NDArray[np.int64]:
    """Offsets of the proprio history: -(T_P - 1) .. 0."""
    return np.arange(-(proprio_horizon - 1), 1, dtype=np.int64)


def action_offsets(action_horizon: int, action_start: int) -> NDArray[np.int64]:
    """Offsets of the action chunk: action_start .. action_start + T_A - 1."""
    return np.arange(action_start, action_start + action_horizon, dtype=np.int64)
