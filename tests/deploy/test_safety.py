"""The safety box: workspace clamp in the robot base frame, speed limit, hand joint limits."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.deploy.robot import RobotCommand
from motiontrans.deploy.safety import SafetyBox, SafetyConfig
from motiontrans.robots.params import HAND_JOINT_UPPER

# The camera 1 m above the base origin, looking down (camera z = base -z, camera x = base y).
T_BASE_CAMERA = np.array(
    [[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 1.0], [0.0, 0.0, 0.0, 1.0]]
)
BOX = SafetyConfig(workspace_min=(0.2, -0.3, 0.05), workspace_max=(0.7, 0.3, 0.5), max_speed_m_s=None)


def _command(p_base: tuple[float, float, float], hand: float = 0.5) -> RobotCommand:
    pose = np.eye(4)
    pose[:3, :3] = T_BASE_CAMERA[:3, :3].T
    pose[:3, 3] = T_BASE_CAMERA[:3, :3].T @ (np.asarray(p_base) - T_BASE_CAMERA[:3, 3])
    return RobotCommand(pose, np.full(6, hand))


def _base_position(command: RobotCommand) -> np.ndarray:
    return T_BASE_CAMERA[:3, :3] @ command.wrist_pose[:3, 3] + T_BASE_CAMERA[:3, 3]


def test_inside_the_box_passes_unchanged() -> None:
    command = _command((0.4, 0.0, 0.2))
    out = SafetyBox(BOX).clamp(command, T_BASE_CAMERA, None)
    assert out.command is command and out.reasons == ()


def test_positions_are_clamped_to_the_box_in_the_base_frame() -> None:
    out = SafetyBox(BOX).clamp(_command((0.9, -0.5, 0.0)), T_BASE_CAMERA, None)
    assert out.reasons == ("workspace",)
    assert _base_position(out.command) == pytest.approx([0.7, -0.3, 0.05], abs=1e-12)
    assert np.array_equal(out.command.wrist_pose[:3, :3], T_BASE_CAMERA[:3, :3].T)  # orientation kept


def test_hand_is_clamped_to_its_joint_limits() -> None:
    out = SafetyBox(BOX).clamp(_command((0.4, 0.0, 0.2), hand=5.0), T_BASE_CAMERA, None)
    assert out.reasons == ("hand_limits",)
    assert out.command.hand_joints.tolist() == list(HAND_JOINT_UPPER)
    low = SafetyBox(BOX).clamp(_command((0.4, 0.0, 0.2), hand=-1.0), T_BASE_CAMERA, None)
    assert low.command.hand_joints.tolist() == [0.0] * 6


def test_speed_limit_from_the_last_safe_command() -> None:
    box = SafetyBox(SafetyConfig(**{**BOX.__dict__, "max_speed_m_s": 0.5}))  # 2.5 cm a tick at 20 Hz
    last = _command((0.4, 0.0, 0.2))
    out = box.clamp(_command((0.5, 0.0, 0.2)), T_BASE_CAMERA, last)
    assert out.reasons == ("speed",)
    assert _base_position(out.command) == pytest.approx([0.425, 0.0, 0.2], abs=1e-12)


def test_non_finite_commands_hold_the_last_safe_one() -> None:
    last = _command((0.4, 0.0, 0.2))
    bad = RobotCommand(np.full((4, 4), np.nan), np.zeros(6))
    out = SafetyBox(BOX).clamp(bad, T_BASE_CAMERA, last)
    assert out.reasons == ("non-finite",) and out.command.hold
    assert np.array_equal(out.command.wrist_pose, last.wrist_pose)
    with pytest.raises(ValueError, match="no safe command"):
        SafetyBox(BOX).clamp(bad, T_BASE_CAMERA, None)


def test_config_checks() -> None:
    with pytest.raises(ValueError, match="below"):
        SafetyConfig(workspace_min=(1.0, 0.0, 0.0), workspace_max=(0.5, 1.0, 1.0))
