"""The safety box: workspace clamp in the robot base frame, speed limit, hand joint limits, turn
rate limit and orientation bound."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motiontrans.contract.safety import SafetyBox, SafetyConfig
from motiontrans.contract.types import RobotCommand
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


# -- orientation ---------------------------------------------------------------------------------
ROTATIONS = SafetyConfig(
    **{**BOX.__dict__, "max_rotation_speed_rad_s": 2.0, "max_rotation_from_reference_rad": 1.0}
)


def _turned(command: RobotCommand, rotvec: tuple[float, float, float]) -> RobotCommand:
    """``command`` with its wrist turned by ``rotvec`` (wrist frame)."""
    pose = command.wrist_pose.copy()
    pose[:3, :3] = pose[:3, :3] @ Rotation.from_rotvec(rotvec).as_matrix()
    return RobotCommand(pose, command.hand_joints)


def _angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return float(Rotation.from_matrix(R_a.T @ R_b).magnitude())


def test_rotation_rate_is_limited_to_the_exact_angle_along_the_geodesic() -> None:
    last = _command((0.4, 0.0, 0.2))
    turn = np.array([0.3, -0.4, 0.0])  # 0.5 rad in one tick; the limit is 2 rad/s / 20 Hz = 0.1 rad
    out = SafetyBox(ROTATIONS).clamp(_turned(last, tuple(turn)), T_BASE_CAMERA, last)
    assert out.reasons == ("rotation_speed",)
    R_last, R_out = last.wrist_pose[:3, :3], out.command.wrist_pose[:3, :3]
    step = Rotation.from_matrix(R_last.T @ R_out).as_rotvec()
    assert step == pytest.approx(turn * (0.1 / 0.5), abs=1e-12)  # 0.1 rad about the commanded axis
    assert np.array_equal(out.command.wrist_pose[:3, 3], last.wrist_pose[:3, 3])  # position kept bit for bit


def test_orientation_is_projected_onto_the_bound_around_the_start() -> None:
    start = _command((0.4, 0.0, 0.2))
    turn = np.array([0.0, 0.0, 1.6])  # 1.6 rad from the start; the bound is 1.0
    command = _turned(start, tuple(turn))
    box = SafetyBox(dataclasses.replace(ROTATIONS, max_rotation_speed_rad_s=None))
    out = box.clamp(command, T_BASE_CAMERA, command, start.wrist_pose)
    assert out.reasons == ("orientation",)
    R_start, R_out = start.wrist_pose[:3, :3], out.command.wrist_pose[:3, :3]
    assert Rotation.from_matrix(R_start.T @ R_out).as_rotvec() == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)
    # the nearest allowed orientation: on the geodesic, 0.6 rad short of the command
    assert _angle(R_out, command.wrist_pose[:3, :3]) == pytest.approx(0.6, abs=1e-12)


def test_both_rotation_limits_the_bound_first() -> None:
    start = _command((0.4, 0.0, 0.2))
    last = _turned(start, (0.8, 0.0, 0.0))
    command = _turned(start, (2.0, 0.0, 0.0))
    out = SafetyBox(ROTATIONS).clamp(command, T_BASE_CAMERA, last, start.wrist_pose)
    assert out.reasons == ("orientation", "rotation_speed")  # 2.0 -> 1.0 (bound), then 0.1 past 0.8
    R = out.command.wrist_pose[:3, :3]
    rotvec = Rotation.from_matrix(start.wrist_pose[:3, :3].T @ R).as_rotvec()
    assert rotvec == pytest.approx([0.9, 0.0, 0.0], abs=1e-12)


def test_a_command_within_the_rotation_limits_passes_bit_for_bit() -> None:
    start = _command((0.4, 0.0, 0.2))
    last = _turned(start, (0.0, 0.5, 0.0))
    command = _turned(start, (0.0, 0.59, 0.0))  # 0.09 rad from the last, 0.59 from the start
    out = SafetyBox(ROTATIONS).clamp(command, T_BASE_CAMERA, last, start.wrist_pose)
    assert out.command is command and out.reasons == ()


def test_a_position_clamp_keeps_the_commanded_orientation_bit_for_bit() -> None:
    start = _command((0.4, 0.0, 0.2))
    command = _turned(_command((0.9, 0.0, 0.2)), (0.2, 0.1, 0.0))
    out = SafetyBox(ROTATIONS).clamp(command, T_BASE_CAMERA, None, start.wrist_pose)
    assert out.reasons == ("workspace",)
    assert np.array_equal(out.command.wrist_pose[:3, :3], command.wrist_pose[:3, :3])


def test_rotation_config_checks() -> None:
    with pytest.raises(ValueError, match="max_rotation_speed_rad_s"):
        SafetyConfig(max_rotation_speed_rad_s=0.0)
    with pytest.raises(ValueError, match="max_rotation_from_reference_rad"):
        SafetyConfig(max_rotation_from_reference_rad=2.0)
    assert SafetyConfig(max_rotation_speed_rad_s=None, max_rotation_from_reference_rad=None)
