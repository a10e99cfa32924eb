"""Policies behind one interface, chosen by name from :data:`POLICIES`.

A rollout policy sees what a trained policy sees (:class:`~motiontrans.policy.transforms.Observation`:
camera frame, wrist poses and hand joints at the policy rate) plus the time since the start, and
returns a chunk of absolute states (T, 15) in the camera frame at the policy rate. ``reset`` gets
the episode (the arrangement and the camera); only the calibration policies read more of it than a
robot could know.

- ``model``: a checkpoint of the training stage (``Policy.from_checkpoint(...).act``);
- ``scripted``: the scripted robot demonstrator of the arrangement, as chunks (the evaluator's
  calibration: it must succeed);
- ``hold``: holds the start pose (the do-nothing baseline: it scores 0, failure ``timeout``);
- ``replay``: one human episode's transformed data as chunk-relative actions
  (:mod:`motiontrans.evaluate.replay`; the spec names the episode).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from motiontrans.dataset.poses import state_from_pose
from motiontrans.errors import ConfigError
from motiontrans.geometry import FloatArray
from motiontrans.policy.transforms import Observation
from motiontrans.registry import Registry
from motiontrans.sim.env import Episode

if TYPE_CHECKING:
    from motiontrans.evaluate.replay import ReplayData, ReplaySource


class RolloutPolicy(Protocol):
    action_horizon: int
    image_history: int
    uses_images: bool

    def reset(self, episode: Episode, seed: int) -> None: ...

    def act(self, obs: Observation, t: float) -> FloatArray: ...


@dataclass(frozen=True)
class PolicySpec:
    name: str
    checkpoint: Path | None = None  # model: the model folder
    action_horizon: int = 16  # calibration policies' chunk length (a model has its own)
    policy_hz: int = 10
    source: ReplaySource | None = None  # replay: the human episode


PolicyFactory = Callable[[PolicySpec], RolloutPolicy]
POLICIES: Registry[PolicyFactory] = Registry("policy")


class ScriptedPolicy:
    """The robot demonstrator's trajectory of this arrangement, sampled at the policy rate."""

    image_history = 1
    uses_images = False

    def __init__(self, spec: PolicySpec) -> None:
        self.action_horizon = spec.action_horizon
        self.dt = 1.0 / spec.policy_hz
        self._episode: Episode | None = None

    def reset(self, episode: Episode, seed: int) -> None:
        if episode.trajectory is None:
            raise ConfigError("scripted policy: the episode has no scripted demonstration (start given)")
        self._episode = episode

    def act(self, obs: Observation, t: float) -> FloatArray:
        assert self._episode is not None and self._episode.trajectory is not None
        traj, T_cw = self._episode.trajectory, self._episode.T_camera_world
        out = np.empty((self.action_horizon, 15))
        for j in range(self.action_horizon):
            T_world, hand = traj.sample(t + (j + 1) * self.dt)
            out[j] = state_from_pose(T_cw @ T_world, hand)
        return out


class HoldPolicy:
    """Commands the current pose: nothing happens (the rubric's zero point)."""

    image_history = 1
    uses_images = False

    def __init__(self, spec: PolicySpec) -> None:
        self.action_horizon = spec.action_horizon
        self._start: FloatArray | None = None

    def reset(self, episode: Episode, seed: int) -> None:
        self._start = None

    def act(self, obs: Observation, t: float) -> FloatArray:
        if self._start is None:
            self._start = state_from_pose(obs.wrist_poses[-1], obs.hand_joints[-1])
        return np.repeat(self._start[None], self.action_horizon, axis=0)


class ModelPolicy:
    """A trained checkpoint; its DDIM noise restarts from a per-rollout seed, so a rollout's
    result does not depend on which worker ran it or what ran before."""

    uses_images = True

    def __init__(self, spec: PolicySpec) -> None:
        from motiontrans.policy.policy import Policy

        if spec.checkpoint is None:
            raise ConfigError("policy model needs a checkpoint folder (--model)")
        self.policy = Policy.from_checkpoint(spec.checkpoint)
        chunking = self.policy.metadata["loader"]["chunking"]
        self.action_horizon = int(chunking["action_horizon"])
        self.proprio_horizon = int(chunking["proprio_horizon"])
        self.image_history = int(self.policy.metadata["loader"]["image_history"])
        self.trained_steps = int(self.policy.metadata.get("training", {}).get("steps", 0))

    def reset(self, episode: Episode, seed: int) -> None:
        self.policy.generator.manual_seed(seed)

    def act(self, obs: Observation, t: float) -> FloatArray:
        return self.policy.act(obs).states


class ReplayPolicy:
    """A human episode's transformed motion, executed chunk-relative from the measured pose."""

    image_history = 1
    uses_images = False

    def __init__(self, spec: PolicySpec, data: ReplayData | None = None) -> None:
        """``data``: the episode already loaded (else it is loaded from ``spec.source``)."""
        from motiontrans.evaluate.replay import load_replay

        if data is None:
            if spec.source is None:
                raise ConfigError("policy replay needs a human episode (ReplaySource)")
            data = load_replay(spec.source)
        self.data = data
        self.action_horizon = spec.action_horizon

    def reset(self, episode: Episode, seed: int) -> None:
        pass

    def act(self, obs: Observation, t: float) -> FloatArray:
        from motiontrans.evaluate.replay import relative_chunk

        return relative_chunk(self.data, np.asarray(obs.wrist_poses[-1]), t, self.action_horizon)


POLICIES.add("scripted", ScriptedPolicy)
POLICIES.add("replay", ReplayPolicy)
POLICIES.add("hold", HoldPolicy)
POLICIES.add("model", ModelPolicy)


def make_policy(spec: PolicySpec) -> RolloutPolicy:
    return POLICIES.get(spec.name)(spec)
