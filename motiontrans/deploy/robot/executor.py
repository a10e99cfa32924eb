"""Chunked execution: which set-point the robot gets at each control tick. Pure (no clock, no
threads, no robot), so every rule has an exact-value test.

Time is counted in **control ticks** ``n`` (20 Hz) and **policy steps** ``k`` (10 Hz, the rate of
the data and of the chunk's actions); ``r = control_hz / policy_hz`` ticks make a step (2). An
observation taken at step ``k_obs`` (on a step boundary, tick ``k_obs * r``) gives a chunk of
``T_A`` states whose action ``i`` is the target for step ``k_obs + start + i`` (``start`` from the
checkpoint's chunking, 1: the next pose).

- **Re-planning**: a new observation is due every ``execute_steps`` steps (8) after the last one;
  the first right away.
- **Temporal ensembling** (switch ``ensemble``): the target at step ``k`` is the weighted mean of
  the actions for ``k`` of the newest ``ensemble_chunks`` (4) chunks that cover ``k``, with weights
  ``exp(-ensemble_decay * i)``, ``i = 0`` for the oldest of them (ACT's convention: the earliest
  prediction weighs most, which keeps the motion smooth). Off: the newest covering chunk alone.
  States are averaged as 15-vectors (position, rot6d, hand); rot6d is re-orthonormalised when the
  pose is built.
- **Latency compensation** (switch ``latency_compensation``): a chunk keeps the anchor of its
  observation, and the actions for steps that went by while the request was in flight (steps before
  the current one) are dropped. Off: the chunk is executed as if it had been observed on arrival
  (its first action at the next step), i.e. late.
- **Between steps** the tick's set-point is interpolated linearly (in state space) from the target
  of step ``floor(n / r)`` to that of the next step; the first chunk starts from the observed state.
- **Watchdog**: when no chunk covers the step a tick needs (the last chunk ran out, the request is
  late or failed), :meth:`ChunkExecutor.target` returns None and the loop holds the last safe
  command; it never extrapolates.
- **Anchor** (``anchor``, registry :data:`ANCHORS`): what the policy is told the robot's pose is,
  in its proprio history and so in the pose its chunk-relative actions start from: ``measured``
  (the paper's robot: the joints' reading) or ``commanded`` (the last command sent, as the robot
  accepted it: ``RobotFrame.commanded_wrist_pose`` where the robot reports it). They differ
  in contact: position servos stop at a surface the command goes into and fingers stop at a
  grasped object, so relative steps from the measured pose lose the commanded penetration
  (pressing, pushing) and closure.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from motiontrans.contract.poses import pose_from_state, state_from_pose
from motiontrans.contract.protocol import ActionSpec
from motiontrans.contract.types import HAND_SLICE, STATE_DIM, FloatArray, RobotCommand, RobotFrame
from motiontrans.registry import Registry


def _measured(frame: RobotFrame, last: RobotCommand | None) -> RobotFrame:
    return frame


def _commanded(frame: RobotFrame, last: RobotCommand | None) -> RobotFrame:
    # Before the first command the robot is where it was measured. After it, the set-point as the
    # robot accepted it when it reports one (a command it clamped to its reach: anchoring on the
    # unreachable command would build every next chunk further out), else the command sent.
    if last is None:
        return frame
    pose = last.wrist_pose if frame.commanded_wrist_pose is None else frame.commanded_wrist_pose
    return dataclasses.replace(frame, wrist_pose=pose, hand_joints=last.hand_joints)


# (frame observed, last command sent or None) -> the frame the policy's proprio reads.
ANCHORS: Registry[Callable[[RobotFrame, RobotCommand | None], RobotFrame]] = Registry("anchor")
ANCHORS.add("measured", _measured)
ANCHORS.add("commanded", _commanded)


@dataclass(frozen=True)
class ExecutorConfig:
    control_hz: float = 20.0
    policy_hz: float = 10.0  # the data's step rate (prepare.fps): the chunk's actions are this far apart
    execute_steps: int = 8  # re-plan after this many steps
    ensemble: bool = True
    ensemble_chunks: int = 4
    ensemble_decay: float = 0.1
    latency_compensation: bool = True
    anchor: str = "measured"  # ANCHORS: measured | commanded

    def __post_init__(self) -> None:
        ANCHORS.get(self.anchor)  # ConfigError naming the known anchors
        ratio = self.control_hz / self.policy_hz
        if self.policy_hz <= 0 or ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError("control_hz must be a whole multiple of policy_hz")
        if self.execute_steps < 1 or self.ensemble_chunks < 1:
            raise ValueError("execute_steps and ensemble_chunks must be at least 1")
        if self.ensemble_decay < 0:
            raise ValueError("ensemble_decay must be >= 0")

    @property
    def ticks_per_step(self) -> int:
        return round(self.control_hz / self.policy_hz)


@dataclass
class _Chunk:
    first_step: int  # the step of states[0]
    states: FloatArray  # (n, 15)

    @property
    def end_step(self) -> int:  # one past the last covered step
        return self.first_step + len(self.states)

    def covers(self, step: int) -> bool:
        return self.first_step <= step < self.end_step


def ensemble_weights(n: int, decay: float) -> FloatArray:
    """Weights of ``n`` chunks, oldest first: ``exp(-decay * i)`` (not normalised)."""
    return np.exp(-decay * np.arange(n, dtype=np.float64))


def command_from_state(state: FloatArray, hold: bool = False) -> RobotCommand:
    state = np.asarray(state, dtype=np.float64)
    return RobotCommand(pose_from_state(state), state[HAND_SLICE].copy(), hold=hold)


class ChunkExecutor:
    def __init__(self, config: ExecutorConfig, action: ActionSpec) -> None:
        self.config = config
        self.action = action
        self.r = config.ticks_per_step
        self._chunks: list[_Chunk] = []
        self._origin: tuple[int, FloatArray] | None = None  # (step, observed state) before any chunk
        self.last_obs_step: int | None = None
        self._force_plan = False

    # -- planning ------------------------------------------------------------------------------
    def plan_due(self, tick: int) -> bool:
        """A step boundary at which a new observation should be sent."""
        if tick % self.r:
            return False
        if self.last_obs_step is None or self._force_plan:
            return True
        return tick // self.r >= self.last_obs_step + self.config.execute_steps

    def observed(self, tick: int, wrist_pose: FloatArray, hand_joints: FloatArray) -> int:
        """Note that an observation was sent at ``tick`` (a step boundary); returns its step."""
        if tick % self.r:
            raise ValueError(f"observations are taken on step boundaries, tick {tick} is not one")
        step = tick // self.r
        self.last_obs_step = step
        self._force_plan = False
        if self._origin is None:
            self._origin = (step, state_from_pose(np.asarray(wrist_pose), np.asarray(hand_joints)))
        return step

    def replan_now(self) -> None:
        """The last request failed: ask again at the next step boundary."""
        self._force_plan = True

    def add(self, states: FloatArray, obs_step: int, tick: int) -> int:
        """Integrate the chunk for the observation of ``obs_step``, arriving at ``tick``; returns
        how many of its actions were dropped (latency compensation: their steps are past)."""
        states = np.asarray(states, dtype=np.float64)
        if states.shape != (self.action.horizon, STATE_DIM):
            raise ValueError(f"chunk must be ({self.action.horizon}, {STATE_DIM}), got {states.shape}")
        now_step = tick // self.r
        if self.config.latency_compensation:
            first = obs_step + self.action.start
            dropped = max(0, min(len(states), now_step - first))
        else:
            first = max(obs_step, now_step) + self.action.start
            dropped = 0
        chunk = _Chunk(first + dropped, states[dropped:])
        if len(chunk.states):
            self._chunks.append(chunk)
        self._prune(now_step)
        return dropped

    def _prune(self, now_step: int) -> None:
        # Chunks that end before the current step can never be used again. Ensembling needs at
        # most the newest ``ensemble_chunks``; without it the newest and the one it may not cover yet.
        keep = max(self.config.ensemble_chunks, 2)
        self._chunks = [c for c in self._chunks if c.end_step > now_step][-keep:]

    # -- targets ---------------------------------------------------------------------------------
    def step_target(self, step: int) -> FloatArray | None:
        """The ensembled (or newest) action for ``step``, or None when no chunk covers it."""
        covering = [c for c in self._chunks if c.covers(step)]
        if not covering:
            if self._origin is not None and self._origin[0] == step:
                return self._origin[1].copy()
            return None
        if not self.config.ensemble:
            newest = covering[-1]
            return newest.states[step - newest.first_step].copy()
        chosen = covering[-self.config.ensemble_chunks :]
        weights = ensemble_weights(len(chosen), self.config.ensemble_decay)
        actions = np.stack([c.states[step - c.first_step] for c in chosen])
        return np.asarray((weights[:, None] * actions).sum(axis=0) / weights.sum(), dtype=np.float64)

    def target(self, tick: int) -> FloatArray | None:
        """The state set-point of ``tick``, or None (the watchdog holds)."""
        k0, rem = divmod(tick, self.r)
        a0 = self.step_target(k0)
        if rem == 0:
            return a0
        a1 = self.step_target(k0 + 1)
        if a0 is None or a1 is None:
            return None
        frac = rem / self.r
        return np.asarray((1.0 - frac) * a0 + frac * a1, dtype=np.float64)

    def chunks(self) -> list[tuple[int, FloatArray]]:
        """(first step, states) of the chunks held, oldest first (for tests and logs)."""
        return [(c.first_step, c.states.copy()) for c in self._chunks]
