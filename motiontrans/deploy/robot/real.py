"""The real Franka + Inspire behind :class:`~motiontrans.deploy.robot.robot.RobotInterface`: a skeleton
that converts between the policy's frame/units and three drivers a lab wires in (no driver ships
here; ``docs/deployment.md`` says what each must do):

- :class:`ArmDriver` -- the Franka: measured joints and flange pose in the robot base, and a
  Cartesian set-point per control tick (e.g. ``franky``'s Cartesian impedance motion, or a ROS 2
  bridge to ``franka_ros2``'s Cartesian pose controller);
- :class:`HandDriver` -- the Inspire RH56 over its serial (RS-485/Modbus) protocol, in **servo
  units** (1000 open .. 0 closed, hardware order); the unit conversion is
  ``motiontrans.robots.hand_units``;
- :class:`CameraDriver` -- the ZED (or another camera): an RGB frame on request and its intrinsics.

What the adapter does: flange <-> hand base (``robots.params``: the mounting), robot base <->
camera (``T_base_camera``: the extrinsic from calibration), model joint radians <-> servo units
(clipped to 0..1000 on the way out; the safety box already clamps to the joint limits).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from motiontrans.contract.poses import invert
from motiontrans.contract.types import FloatArray, RobotCommand, RobotFrame
from motiontrans.deploy.robot.robot import CameraInfo, Clock
from motiontrans.recording.schema import INSPIRE_SERVO_MAX
from motiontrans.robots.hand_units import model_q_from_servo, servo_from_model_q
from motiontrans.robots.params import flange_from_hand_base, hand_base_from_flange


@dataclass(frozen=True)
class ArmState:
    q: FloatArray  # (7,) rad
    dq: FloatArray  # (7,) rad/s
    T_base_flange: FloatArray  # (4, 4)


class ArmDriver(Protocol):
    def read(self) -> ArmState: ...

    def move_to(self, T_base_flange: FloatArray) -> None:
        """Set the Cartesian target of this control tick (non-blocking)."""
        ...

    def home(self) -> None:
        """Move to the start pose of an episode (blocking); the operator has set the scene."""
        ...


class HandDriver(Protocol):
    def read_servo(self) -> FloatArray:
        """(6,) measured positions in servo units, hardware order."""
        ...

    def write_servo(self, servo: FloatArray) -> None:
        """(6,) target positions in servo units (0..1000), hardware order."""
        ...


class CameraDriver(Protocol):
    info: CameraInfo

    def grab(self) -> NDArray[np.uint8]:
        """The newest RGB frame (H, W, 3), at the calibrated resolution."""
        ...


class RealRobot:
    """:class:`RobotInterface` over the three drivers."""

    def __init__(
        self,
        arm: ArmDriver,
        hand: HandDriver,
        camera: CameraDriver,
        T_base_camera: FloatArray,
        clock: Clock,
    ) -> None:
        self.arm = arm
        self.hand = hand
        self.camera = camera
        self.T_base_camera = np.asarray(T_base_camera, dtype=np.float64)
        self.T_camera_base = invert(self.T_base_camera)
        self.clock = clock

    def reset(self, task: str, seed: int) -> RobotFrame:
        self.arm.home()
        return self.observe()

    def observe(self, *, image: bool = True) -> RobotFrame:
        state = self.arm.read()
        wrist = self.T_camera_base @ hand_base_from_flange(state.T_base_flange)
        hand = model_q_from_servo(self.hand.read_servo())
        frame = self.camera.grab() if image else None
        return RobotFrame(
            t=self.clock.now(),
            image=frame,
            wrist_pose=wrist,
            hand_joints=hand,
            T_base_camera=self.T_base_camera,
            arm_q=np.asarray(state.q, dtype=np.float64),
            arm_dq=np.asarray(state.dq, dtype=np.float64),
        )

    def command(self, command: RobotCommand) -> None:
        self.arm.move_to(flange_from_hand_base(self.T_base_camera @ np.asarray(command.wrist_pose)))
        servo = np.clip(servo_from_model_q(command.hand_joints), 0.0, INSPIRE_SERVO_MAX)
        self.hand.write_servo(servo)
