"""Chunked execution the way the paper runs the robot: the model at 10 Hz, control at 20 Hz.

A policy returns a chunk of ``T_A`` states at the policy rate; chunk step j is the target for
``plan time + (j + 1) / policy_hz`` (the dataset's ``action_start = 1``). The executor sends one
command per control tick, interpolated between chunk steps (positions, rot6d and hand joints
linearly, rot6d re-orthonormalised by the state -> pose conversion), starting from the command in
force when the chunk was planned. After ``execute_steps`` policy steps it asks for a new chunk.

Temporal ensembling (a switch): the command for a tick is the weighted mean over the newest
``ensemble_chunks`` chunks that cover it, weight ``exp(-ensemble_decay * i)`` with i = 0 the oldest
(the ACT convention). With 8 of 16 steps executed two chunks cover a tick; ``execute_steps: 4``
makes it four.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from motiontrans.dataset.poses import pose_from_state, state_from_pose
from motiontrans.dataset.schema import HAND_SLICE, STATE_DIM
from motiontrans.errors import ConfigError
from motiontrans.geometry import FloatArray

ANCHORS = ("measured", "commanded")


@dataclass(frozen=True)
class ExecutionConfig:
    control_hz: int = 20
    policy_hz: int = 10
    action_horizon: int = 16  # T_A
    execute_steps: int = 8  # policy steps executed before re-planning
    proprio_horizon: int = 2  # T_P, at the policy rate
    ensemble: bool = False
    ensemble_chunks: int = 4
    ensemble_decay: float = 0.1
    # What the policy is told the robot's pose is (its proprio, and the pose its chunk-relative
    # actions are applied to): "measured" (the paper's robot: the joints' reading) or "commanded"
    # (the last command sent; in contact the servos lag it, see motiontrans.evaluate.rollout).
    anchor: str = "measured"

    def __post_init__(self) -> None:
        if self.control_hz <= 0 or self.policy_hz <= 0 or self.control_hz % self.policy_hz:
            raise ConfigError("control_hz must be a positive multiple of policy_hz")
        if not 1 <= self.execute_steps <= self.action_horizon:
            raise ConfigError("execute_steps must be in 1..action_horizon")
        if self.proprio_horizon < 1 or self.ensemble_chunks < 1:
            raise ConfigError("proprio_horizon and ensemble_chunks must be >= 1")
        if self.anchor not in ANCHORS:
            raise ConfigError(f"anchor must be one of {', '.join(ANCHORS)}, got {self.anchor!r}")

    @property
    def ticks_per_step(self) -> int:
        return self.control_hz // self.policy_hz

    @property
    def replan_ticks(self) -> int:
        return self.execute_steps * self.ticks_per_step


@dataclass(frozen=True)
class _Chunk:
    tick: int  # control tick at which it was planned
    states: FloatArray  # (T_A + 1, 15): the command in force at planning, then the chunk

    def covers(self, tick: int, ticks_per_step: int) -> bool:
        return tick - self.tick <= (len(self.states) - 1) * ticks_per_step

    def at(self, tick: int, ticks_per_step: int) -> FloatArray:
        s = min(max((tick - self.tick) / ticks_per_step, 0.0), len(self.states) - 1.0)
        i = min(math.floor(s), len(self.states) - 2)
        a = s - i
        return (1.0 - a) * self.states[i] + a * self.states[i + 1]


class ChunkExecutor:
    """Turns chunks at the policy rate into one command per control tick."""

    def __init__(self, config: ExecutionConfig) -> None:
        self.config = config
        self._chunks: deque[_Chunk] = deque(maxlen=config.ensemble_chunks if config.ensemble else 1)
        self._last_plan: int | None = None
        self.plans = 0

    def due(self, tick: int) -> bool:
        """Whether a new chunk is needed before the command of ``tick + 1``."""
        return self._last_plan is None or tick - self._last_plan >= self.config.replan_ticks

    def add(self, tick: int, current: FloatArray, chunk: FloatArray) -> None:
        """A chunk (T, 15) planned at control ``tick``, from the command ``current`` in force then."""
        states = np.asarray(chunk, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != STATE_DIM or len(states) < 1:
            raise ValueError(f"a chunk is (T, {STATE_DIM}) states, got shape {states.shape}")
        anchor = np.asarray(current, dtype=np.float64).reshape(1, STATE_DIM)
        self._chunks.append(_Chunk(tick, np.concatenate([anchor, states])))
        self._last_plan = tick
        self.plans += 1

    def command(self, tick: int) -> FloatArray:
        """The state to command at control ``tick`` (15,), rot6d orthonormal."""
        if not self._chunks:
            raise RuntimeError("no chunk yet")
        k = self.config.ticks_per_step
        chosen = [c for c in self._chunks if c.covers(tick, k)] or [self._chunks[-1]]
        weights = np.exp(-self.config.ensemble_decay * np.arange(len(chosen)))
        weights /= weights.sum()
        mean = np.sum([w * c.at(tick, k) for w, c in zip(weights, chosen, strict=True)], axis=0)
        # Back through a pose: the averaged rot6d is re-orthonormalised (Gram-Schmidt).
        return state_from_pose(pose_from_state(mean), mean[HAND_SLICE])
