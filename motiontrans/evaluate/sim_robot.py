"""The simulated Franka + Inspire as a :class:`~motiontrans.deploy.robot.RobotInterface`, so that the
sim evaluation drives it with the deployment's control loop (``motiontrans.deploy.robot.loop``): the
code that runs on the lab's robot is the code the evaluation tests.

- ``reset(task, seed)``: ``MotionTransEnv.reset`` of evaluation arrangement ``seed`` (with the
  ``options`` given to :meth:`SimRobot.prepare`: a replay's scene, a time limit);
- ``observe``: the measured hand base in the camera frame, the measured hand joints, the arm's
  joints, the camera in the robot base; the camera frame is rendered only when asked for (rendering
  is most of a step's cost, and a pure function of the state, so when it happens changes nothing);
- ``command``: one ``env.step`` (one 20 Hz control tick of physics). The episode ends when the env
  says so (success, time limit, an unreachable command with ``on_unreachable: stop``):
  :attr:`SimRobot.done`, and the last step's ``info`` in :attr:`SimRobot.info`.

A :class:`RolloutSink` (recordings, contact sheets) sees the state after the reset and after every
tick, as the robot's own recorder would.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from motiontrans.contract.types import RobotCommand, RobotFrame
from motiontrans.dataset.poses import state_from_pose
from motiontrans.errors import ConfigError
from motiontrans.evaluate.metrics import RolloutOutcome
from motiontrans.geometry import invert
from motiontrans.sim.env import MotionTransEnv
from motiontrans.sim.robot_demo import ROBOT_HZ


class UnreachableStartError(Exception):
    """The episode's start pose is out of the arm's reach (a replayed human session can start
    there): the rollout fails before its first tick."""


class RolloutSink(Protocol):
    """Sees every control tick (tick 0 is the state after reset): recordings, contact sheets.
    ``every_frame``: it needs a freshly rendered image at every tick (else the image may be the
    last one rendered, up to one re-planning interval old)."""

    @property
    def every_frame(self) -> bool: ...

    def start(self, env: MotionTransEnv) -> None: ...

    def tick(self, env: MotionTransEnv, image: np.ndarray) -> None: ...

    def end(self, env: MotionTransEnv, outcome: RolloutOutcome) -> None: ...


class SimRobot:
    """``MotionTransEnv`` behind the robot protocol (one robot per env; one episode at a time)."""

    def __init__(self, env: MotionTransEnv, sink: RolloutSink | None = None) -> None:
        self.env = env
        self.sink = sink
        self.options: dict[str, Any] = {}
        self.done = False
        self.info: dict[str, Any] = {}
        self.T_base_camera = np.eye(4)

    def prepare(self, options: Mapping[str, Any] | None = None, sink: RolloutSink | None = None) -> None:
        """What the next ``reset`` uses: ``MotionTransEnv.reset`` options and the sink."""
        self.options = dict(options or {})
        self.sink = sink

    @property
    def elapsed_s(self) -> float:
        """Simulated time since the reset (control ticks done / 20 Hz)."""
        return (len(self.env.ticks) - 1) / ROBOT_HZ

    def reset(self, task: str, seed: int) -> RobotFrame:
        env = self.env
        if task != env.task.name:
            raise ConfigError(f"this simulated robot is set up for task {env.task.name!r}, not {task!r}")
        try:
            obs, _ = env.reset(seed=seed, options=self.options)
        except ValueError as exc:  # the controller cannot reach the start pose
            raise UnreachableStartError(str(exc)) from exc
        assert env.episode is not None
        self.T_base_camera = invert(env.world.T_world_base) @ env.episode.T_world_camera
        self.done, self.info = False, {}
        if self.sink is not None:
            self.sink.start(env)
            self.sink.tick(env, obs["image"])
        return self.observe()

    def observe(self, *, image: bool = True) -> RobotFrame:
        env = self.env
        tick = env.ticks[-1]
        return RobotFrame(
            t=self.elapsed_s,
            image=env.fresh_frame() if image else None,
            wrist_pose=env.wrist_pose(),
            hand_joints=np.asarray(tick.hand_q, dtype=np.float64).copy(),
            T_base_camera=self.T_base_camera,
            arm_q=np.asarray(tick.q, dtype=np.float64),
            arm_dq=np.asarray(tick.dq, dtype=np.float64),
            commanded_wrist_pose=env.commanded_wrist_pose(),
        )

    def command(self, command: RobotCommand) -> None:
        if self.done:
            raise RuntimeError("the simulated episode has ended: reset first")
        env = self.env
        # Render in the step only for a sink that looks at every tick; the loop's observations
        # render what they need.
        env.skip_render = not (self.sink is not None and self.sink.every_frame)
        state = state_from_pose(np.asarray(command.wrist_pose), np.asarray(command.hand_joints))
        obs, _, terminated, truncated, info = env.step(state)
        if self.sink is not None:
            self.sink.tick(env, obs["image"])
        if terminated or truncated:
            self.done, self.info = True, info

    def should_stop(self, tick: int, frame: RobotFrame) -> bool:
        """For ``ControlLoop.run``: the env ended the episode."""
        return self.done
