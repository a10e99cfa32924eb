"""A robot PC's whole program, importing only what ``motiontrans[robot]`` installs: connect to a
served policy, run the control loop on a robot that tracks its commands perfectly until one chunk
has been executed, and print what was commanded as JSON.

``tests/deploy/test_robot_venv.py`` runs it as a script in a venv without torch, mujoco or
pinocchio (``python robot_side.py URL``) and runs :func:`run` in-process on the same checkpoint,
then compares the two bit for bit (JSON floats round-trip exactly).
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from motiontrans.contract.poses import pose_from_state
from motiontrans.contract.types import RobotCommand, RobotFrame
from motiontrans.deploy.robot.client import PolicyLink, RemotePolicy
from motiontrans.deploy.robot.loop import ControlLoop, LoopConfig
from motiontrans.deploy.robot.robot import ManualClock

TASK = "place_box"
SEED = 3
# 16 ticks at 20 Hz are the 8 policy steps of one chunk (execute_steps 8): one plan, no re-plan.
TICKS = 16
START_STATE = np.array([0.4, 0.3, 0.2, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, *([0.1] * 6)])  # in the safety box


class TrackingRobot:
    """Each observed pose is the last command (or the start); a camera frame seeded by the tick."""

    def __init__(self, clock: ManualClock) -> None:
        self.clock = clock
        self.commands: list[RobotCommand] = []

    def reset(self, task: str, seed: int) -> RobotFrame:
        self.commands.clear()
        return self.observe()

    def observe(self, *, image: bool = True) -> RobotFrame:
        if self.commands:
            pose, hand = self.commands[-1].wrist_pose, self.commands[-1].hand_joints
        else:
            pose, hand = pose_from_state(START_STATE), START_STATE[9:].copy()
        rng = np.random.default_rng([SEED, len(self.commands)])
        frame = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8) if image else None
        return RobotFrame(self.clock.now(), frame, np.asarray(pose), np.asarray(hand), np.eye(4))

    def command(self, command: RobotCommand) -> None:
        self.commands.append(command)


def run(policy: PolicyLink) -> dict[str, Any]:
    """One chunk's worth of control ticks; the loop's plans, holds and every command sent."""
    clock = ManualClock()
    log = ControlLoop(TrackingRobot(clock), policy, clock, LoopConfig()).run(TASK, SEED, TICKS)
    return {
        "plans": [event.detail["obs_step"] for event in log.of_kind("plan")],
        "hold_ticks": log.hold_ticks,
        "commands": [[*c.wrist_pose.ravel().tolist(), *c.hand_joints.tolist()] for c in log.commands],
    }


def main(url: str) -> None:
    with RemotePolicy(url) as policy:
        result = run(policy)
    top = {name.split(".")[0] for name in sys.modules}
    result["heavy_loaded"] = sorted(top & {"torch", "mujoco", "pinocchio"})
    result["motiontrans_file"] = sys.modules["motiontrans"].__file__
    print(json.dumps(result))


if __name__ == "__main__":
    main(sys.argv[1])
