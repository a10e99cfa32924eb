"""What the control loop needs of a robot (:class:`RobotInterface`) and of time (:class:`Clock`).

The simulated robot of the evaluation and the real Franka + Inspire implement the same three
calls, so the loop that runs on the lab's robot is the loop the sim evaluation tests. Poses are in
the policy's frame, the camera's (OpenCV optical); hand joints in model radians
(``motiontrans.robots.params``: 0 = open, hardware order); each frame carries the camera's pose in
the robot base, which the safety box needs.

Time is injected: a loop never reads the wall clock itself. :class:`ManualClock` is virtual time
(simulation, tests: ``sleep_until`` jumps), :class:`MonotonicClock` is the real one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from motiontrans.geometry import FloatArray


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


class RobotInterface(Protocol):
    def reset(self, task: str, seed: int) -> RobotFrame:
        """Start an episode (sim: the seeded arrangement; real: the operator has set the scene)."""
        ...

    def observe(self, *, image: bool = True) -> RobotFrame:
        """The current state; ``image=False`` lets a robot skip rendering/grabbing a frame."""
        ...

    def command(self, command: RobotCommand) -> None:
        """Send one set-point (sim: also advances physics by one control tick)."""
        ...


class Clock(Protocol):
    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


class ManualClock:
    """Virtual time: ``sleep_until`` jumps forward, ``advance`` models time spent elsewhere."""

    def __init__(self, start: float = 0.0) -> None:
        self.t = float(start)

    def now(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, float(t))

    def advance(self, dt: float) -> None:
        if dt < 0:
            raise ValueError("time does not run backwards")
        self.t += float(dt)


class MonotonicClock:
    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
