"""What the control loop needs of a robot (:class:`RobotInterface`) and of time (:class:`Clock`).
The frame and the command it exchanges are the contract's (``motiontrans.contract.types``).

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

from motiontrans.contract.types import FloatArray, RobotCommand, RobotFrame


@dataclass(frozen=True)
class CameraInfo:
    """The camera's intrinsics, as a calibration gives them (the real adapter and the recorder)."""

    K: FloatArray  # (3, 3)
    D: FloatArray  # (5,) plumb_bob
    width: int
    height: int
    serial: str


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
