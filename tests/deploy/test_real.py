"""The real-robot adapter over fake drivers that record what they are sent: frames and units are
converted exactly, and the control loop + recorder run on it unchanged."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from motiontrans.contract.types import RobotCommand
from motiontrans.deploy.robot.loop import ControlLoop
from motiontrans.deploy.robot.real import ArmState, RealRobot
from motiontrans.deploy.robot.recording import RolloutFacts, RolloutRecorder
from motiontrans.deploy.robot.robot import CameraInfo, ManualClock
from motiontrans.geometry import invert
from motiontrans.recording import validate_file
from motiontrans.robots.params import HAND_JOINT_UPPER, T_FLANGE_HANDBASE
from tests.deploy.fakes import FakePolicy

# The camera behind and above the base, looking forward and down a little (a proper rotation).
_c, _s = np.cos(0.3), np.sin(0.3)
T_BASE_CAMERA = np.array(
    [[0.0, -_s, _c, -0.2], [-1.0, 0.0, 0.0, 0.4], [0.0, -_c, -_s, 0.5], [0.0, 0.0, 0.0, 1.0]]
)
FLANGE = np.array([[1.0, 0, 0, 0.45], [0, -1.0, 0, 0.1], [0, 0, -1.0, 0.3], [0, 0, 0, 1.0]])


class FakeArm:
    def __init__(self) -> None:
        self.pose = FLANGE.copy()
        self.targets: list[np.ndarray] = []
        self.homed = 0

    def read(self) -> ArmState:
        return ArmState(np.linspace(-1, 1, 7), np.zeros(7), self.pose.copy())

    def move_to(self, T_base_flange: np.ndarray) -> None:
        self.targets.append(np.asarray(T_base_flange).copy())
        self.pose = self.targets[-1]

    def home(self) -> None:
        self.homed += 1
        self.pose = FLANGE.copy()


class FakeHand:
    def __init__(self) -> None:
        self.servo = np.full(6, 1000.0)
        self.writes: list[np.ndarray] = []

    def read_servo(self) -> np.ndarray:
        return self.servo.copy()

    def write_servo(self, servo: np.ndarray) -> None:
        self.writes.append(np.asarray(servo).copy())
        self.servo = self.writes[-1]


class FakeCamera:
    info = CameraInfo(np.array([[60.0, 0, 32], [0, 60.0, 24], [0, 0, 1]]), np.zeros(5), 64, 48, "ZED-FAKE")

    def __init__(self) -> None:
        self.grabs = 0

    def grab(self) -> np.ndarray:
        self.grabs += 1
        return np.full((48, 64, 3), self.grabs % 256, dtype=np.uint8)


def _robot() -> tuple[RealRobot, FakeArm, FakeHand, FakeCamera]:
    arm, hand, camera = FakeArm(), FakeHand(), FakeCamera()
    return RealRobot(arm, hand, camera, T_BASE_CAMERA, ManualClock()), arm, hand, camera


def test_observe_reports_the_wrist_in_the_camera_frame_and_model_radians() -> None:
    robot, _, hand, camera = _robot()
    hand.servo = np.array([1000.0, 0.0, 500.0, 1000.0, 0.0, 250.0])
    frame = robot.observe()
    want = invert(T_BASE_CAMERA) @ FLANGE @ T_FLANGE_HANDBASE
    assert np.allclose(frame.wrist_pose, want, atol=1e-12, rtol=0)
    upper = np.asarray(HAND_JOINT_UPPER)
    assert np.allclose(frame.hand_joints, [0.0, upper[1], upper[2] / 2, 0.0, upper[4], 0.75 * upper[5]])
    assert frame.image is not None and camera.grabs == 1
    assert robot.observe(image=False).image is None and camera.grabs == 1
    assert np.array_equal(frame.arm_q, np.linspace(-1, 1, 7))


def test_command_sends_the_flange_target_and_servo_units() -> None:
    robot, arm, hand, _ = _robot()
    frame = robot.observe()
    robot.command(RobotCommand(frame.wrist_pose, np.asarray(HAND_JOINT_UPPER) / 2))
    assert np.allclose(arm.targets[-1], FLANGE, atol=1e-12, rtol=0)  # observe -> command is identity
    assert np.allclose(hand.writes[-1], np.full(6, 500.0))
    robot.command(RobotCommand(frame.wrist_pose, np.full(6, 9.0)))  # beyond the servo range
    assert hand.writes[-1].tolist() == [0.0] * 6


def test_reset_homes_the_arm() -> None:
    robot, arm, _, _ = _robot()
    robot.reset("push_cube", 0)
    assert arm.homed == 1


def test_the_loop_and_recorder_run_on_the_adapter(tmp_path: Path) -> None:
    robot, arm, hand, camera = _robot()
    clock = robot.clock
    assert isinstance(clock, ManualClock)
    facts = RolloutFacts(
        "real-push_cube-001", "push_cube", "push the cube", 1, "sha256:x", "lab", "FR3", "RH56"
    )
    recorder = RolloutRecorder(tmp_path, facts, camera.info)
    # The fake policy's chunks (x = 100 c + i, in the camera frame) leave the box: every command is
    # clamped, and the speed limit keeps each tick's wrist step under 2.5 cm in the base frame.
    log = ControlLoop(robot, FakePolicy(clock), clock).run("push_cube", seed=0, ticks=10, sink=recorder)
    path = recorder.finish(log)
    assert len(arm.targets) == len(hand.writes) == 10
    wrist = [(T @ T_FLANGE_HANDBASE)[:3, 3] for T in [FLANGE, *arm.targets]]  # the hand base moves
    steps = np.linalg.norm(np.diff(wrist, axis=0), axis=1)
    assert steps.max() <= 0.025 + 1e-9
    assert validate_file(path).ok, validate_file(path).one_line()


def test_frames_must_carry_the_arm_joints_for_recording(tmp_path: Path) -> None:
    facts = RolloutFacts("r-1", "push_cube", "", 1, "p", "lab", "FR3", "RH56")
    recorder = RolloutRecorder(tmp_path, facts, FakeCamera.info)
    robot, *_ = _robot()
    frame = robot.observe()
    with pytest.raises(ValueError, match="arm's measured joints"):
        recorder.on_tick(0, replace(frame, arm_q=None), RobotCommand(frame.wrist_pose, frame.hand_joints))
