"""Test doubles of the robot side: a robot that tracks its commands perfectly, and a policy that
answers hand-made chunks (optionally spending virtual time, or failing)."""

from __future__ import annotations

from typing import Any

import numpy as np

from motiontrans.contract.protocol import ActionSpec, ObservationSpec
from motiontrans.contract.types import ActionChunk, Observation, RobotCommand, RobotFrame
from motiontrans.dataset.poses import pose_from_state
from motiontrans.dataset.schema import STATE_DIM
from motiontrans.deploy.robot.client import Plan, PolicyServerError
from motiontrans.deploy.robot.robot import ManualClock

IDENTITY_ROT6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
START = np.array([0.4, 0.3, 0.2])  # in the box of the default safety config (T_base_camera = I)


def state(x: float, *, y: float = START[1], z: float = START[2], hand: float = 0.1) -> np.ndarray:
    return np.array([x, y, z, *IDENTITY_ROT6D, *([hand] * 6)], dtype=np.float64)


def chunk_states(values: np.ndarray, **kwargs: float) -> np.ndarray:
    """A (T, 15) chunk whose x positions are ``values`` (identity rotation, fixed y, z, hand)."""
    return np.stack([state(float(v), **kwargs) for v in values])


class FakeRobot:
    """Perfect tracking: each observed wrist pose is the last command's (or the start pose)."""

    def __init__(self, clock: ManualClock | None = None, image_size: tuple[int, int] = (48, 64)) -> None:
        self.clock = clock
        self.image_size = image_size
        self.commands: list[RobotCommand] = []
        self.observed: list[bool] = []
        self.resets: list[tuple[str, int]] = []
        self._seed = 0

    def reset(self, task: str, seed: int) -> RobotFrame:
        self.resets.append((task, seed))
        self._seed = seed
        self.commands.clear()
        return self.observe()

    def observe(self, *, image: bool = True) -> RobotFrame:
        self.observed.append(image)
        if self.commands:
            pose, hand = self.commands[-1].wrist_pose, self.commands[-1].hand_joints
        else:
            pose, hand = pose_from_state(state(float(START[0]))), np.full(6, 0.1)
        rng = np.random.default_rng([self._seed, len(self.commands)])
        frame = rng.integers(0, 256, (*self.image_size, 3), dtype=np.uint8) if image else None
        t = self.clock.now() if self.clock else 0.0
        q = np.linspace(-0.5, 0.5, 7) + 0.01 * len(self.commands)  # a plausible arm, for recordings
        return RobotFrame(t, frame, np.asarray(pose), np.asarray(hand), np.eye(4), q, np.zeros(7))

    def command(self, command: RobotCommand) -> None:
        self.commands.append(command)


class FakePolicy:
    """Chunk ``c`` (the c-th answered request) has x = ``100 c + i`` for action ``i``."""

    def __init__(
        self,
        clock: ManualClock | None = None,
        *,
        latency_s: float = 0.0,
        fail_from: int | None = None,
        horizon: int = 16,
        start: int = 1,
    ) -> None:
        self.clock = clock
        self.latency_s = latency_s
        self.fail_from = fail_from
        self.calls = 0
        self.observations: list[Observation] = []
        self.seeds: list[int] = []
        spec = ObservationSpec(
            proprio_horizon=2, image_history=1, tasks=("place_box",), embodiments=("robot",)
        )
        self.metadata: dict[str, Any] = {
            "observation": spec.to_wire(),
            "action": ActionSpec(horizon, start).to_wire(),
        }
        self.horizon = horizon

    @property
    def action_spec(self) -> ActionSpec:
        return ActionSpec.from_wire(self.metadata["action"])

    def reset(self, seed: int) -> None:
        self.seeds.append(seed)

    def infer(self, obs: Observation) -> Plan:
        call, self.calls = self.calls, self.calls + 1
        self.observations.append(obs)
        if self.clock is not None and self.latency_s:
            self.clock.advance(self.latency_s)
        if self.fail_from is not None and call >= self.fail_from:
            raise PolicyServerError("server.internal", "the model fell over")
        states = chunk_states(100.0 * call + np.arange(self.horizon))
        assert states.shape == (self.horizon, STATE_DIM)
        return Plan(ActionChunk(pose_from_state(states), states[:, 9:].copy(), states), {"infer_ms": 1.0})

    def close(self) -> None:
        pass
