"""One rollout: a policy drives ``MotionTrans-v0`` through the chunk executor until success,
an unreachable command or the time limit, and the task's rubric scores the trace.

The policy's view of the robot's pose (``ExecutionConfig.anchor``): ``measured`` (the paper's
robot) gives it the measured hand-base pose and hand joints, so chunk-relative actions start from
where the arm is; ``commanded`` gives it the last command. They differ in contact: the position
servos stop at a surface the command goes into and the fingers stop at a grasped object, so
relative steps from the measured pose lose the commanded penetration (pressing, pushing) and
closure (the grasp rule reads the commanded closure).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from motiontrans.dataset.poses import pose_from_state
from motiontrans.dataset.schema import HAND_SLICE
from motiontrans.evaluate.executor import ChunkExecutor, ExecutionConfig
from motiontrans.evaluate.metrics import RolloutOutcome
from motiontrans.evaluate.policies import RolloutPolicy
from motiontrans.policy.transforms import Observation
from motiontrans.sim.env import MotionTransEnv
from motiontrans.sim.progress import ProgressReport, score

FAILURE_UNREACHABLE_START = "unreachable_start"


class RolloutSink(Protocol):
    """Sees every control tick (tick 0 is the state after reset): recordings, contact sheets.
    ``every_frame``: it needs a freshly rendered image at every tick (else the image may be the
    last one rendered, up to one re-planning interval old)."""

    @property
    def every_frame(self) -> bool: ...

    def start(self, env: MotionTransEnv) -> None: ...

    def tick(self, env: MotionTransEnv, image: np.ndarray) -> None: ...

    def end(self, env: MotionTransEnv, outcome: RolloutOutcome) -> None: ...


@dataclass(frozen=True)
class RolloutResult:
    outcome: RolloutOutcome
    steps: int
    plans: int
    wall_s: float
    seconds: Mapping[str, float] = field(default_factory=dict)  # render, physics, ik, trace, policy


def _history(items: list[np.ndarray], count: int, every: int) -> np.ndarray:
    """``count`` items ``every`` ticks apart ending at the newest, oldest first (the first tick
    repeated before the start, as the loader pads an episode's start)."""
    n = len(items) - 1
    return np.stack([items[max(0, n - every * i)] for i in range(count - 1, -1, -1)])


def _policy_observation(
    task: str, states: list[np.ndarray], frames: list[np.ndarray], every: int, proprio: int, images: int
) -> Observation:
    """The policy's view now: T_P states and T_I frames at the policy rate."""
    hist = _history(states, proprio, every)
    shown = _history(frames, images, every)
    return Observation(
        image=shown[0] if images == 1 else shown,
        wrist_poses=pose_from_state(hist),
        hand_joints=hist[:, HAND_SLICE],
        task=task,
        embodiment="robot",
    )


def run_rollout(
    env: MotionTransEnv,
    policy: RolloutPolicy,
    config: ExecutionConfig,
    index: int,
    *,
    policy_seed: int = 0,
    options: dict[str, Any] | None = None,
    sink: RolloutSink | None = None,
    label: str = "",
) -> RolloutResult:
    """Roll ``policy`` out on evaluation arrangement ``index`` (``options``: see ``env.draw``)."""
    started = time.perf_counter()
    task = env.task
    try:
        obs, _ = env.reset(seed=index, options=options)
    except ValueError as exc:  # the start pose is out of the arm's reach
        nothing = score(task.rubric, {}, False)
        extra = {"detail": str(exc), **({"label": label} if label else {})}
        outcome = RolloutOutcome(task.name, index, nothing, FAILURE_UNREACHABLE_START, extra)
        return RolloutResult(outcome, 0, 0, time.perf_counter() - started)
    assert env.episode is not None
    policy.reset(env.episode, policy_seed)
    if sink is not None:
        sink.start(env)
        sink.tick(env, obs["image"])
    executor = ChunkExecutor(config)
    measured = config.anchor == "measured"
    lazy = not (sink is not None and sink.every_frame)
    proprio_horizon = int(getattr(policy, "proprio_horizon", config.proprio_horizon))
    states = [env.wrist_state()]
    keep = config.ticks_per_step * max(proprio_horizon, policy.image_history) + 1
    frames = [obs["image"]]
    command = states[0]
    policy_s = 0.0
    tick = 0
    info: dict[str, Any] = {}
    while True:
        if executor.due(tick):
            view = _policy_observation(
                task.name, states, frames, config.ticks_per_step, proprio_horizon, policy.image_history
            )
            t0 = time.perf_counter()
            chunk = policy.act(view, tick / config.control_hz)
            policy_s += time.perf_counter() - t0
            executor.add(tick, command, chunk)
        command = executor.command(tick + 1)
        # Render only what is looked at: every tick for a recording, else the ticks a plan sees.
        env.skip_render = lazy and not executor.due(tick + 1)
        obs, _, terminated, truncated, info = env.step(command)
        tick += 1
        states.append(env.wrist_state() if measured else command)
        frames.append(obs["image"])
        del states[:-keep], frames[:-keep]
        if sink is not None:
            sink.tick(env, obs["image"])
        if terminated or truncated:
            break
    final: ProgressReport = info["report"]
    outcome = RolloutOutcome(task.name, index, final, info["failure"], {"label": label} if label else {})
    seconds = {**env.seconds, "policy": policy_s}
    env.skip_render = False
    if sink is not None:
        sink.end(env, outcome)
    return RolloutResult(outcome, tick, executor.plans, time.perf_counter() - started, seconds)
