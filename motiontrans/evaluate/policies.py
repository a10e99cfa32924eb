"""Policies behind one interface, chosen by name from :data:`POLICIES`.

Every policy reaches the control loop (``motiontrans.deploy.robot.loop``) as a
:class:`~motiontrans.deploy.robot.client.PolicyLink`: observations in
(:class:`~motiontrans.policy.transforms.Observation`: camera frame, wrist poses and hand joints at
the policy rate), chunks of absolute states (T, 15) in the camera frame out.

- ``model``: a checkpoint of the training stage, in this process (``LocalPolicy``) or served by
  ``motiontrans serve-policy`` (``RemotePolicy``), by :data:`TRANSPORTS`;
- ``scripted``: the scripted robot demonstrator of the arrangement, as chunks (the evaluator's
  calibration: it must succeed);
- ``hold``: holds the start pose (the do-nothing baseline: it scores 0, failure ``timeout``);
- ``replay``: one human episode's transformed data as chunk-relative actions
  (:mod:`motiontrans.evaluate.replay`; the spec names the episode);
- ``labels``: one robot episode's own normalised action chunks from the shard dataset, decoded by
  the function that decodes a model's (:mod:`motiontrans.evaluate.labels`; the spec names the
  episode): the oracle, it must succeed where ``scripted`` does.

The calibration policies (scripted, hold, replay, labels) read what a robot could not know (the episode:
the arrangement, the camera) and the time since the start; :class:`SimPolicyLink` gives them both
from the :class:`~motiontrans.evaluate.sim_robot.SimRobot` they drive.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from motiontrans.contract.protocol import ActionSpec, ObservationSpec
from motiontrans.contract.types import ActionChunk, Observation
from motiontrans.dataset.poses import pose_from_state, state_from_pose
from motiontrans.dataset.schema import EMBODIMENTS, HAND_SLICE
from motiontrans.deploy.robot.client import Plan, PolicyLink, RemotePolicy
from motiontrans.deploy.serve.local import LocalPolicy
from motiontrans.errors import ConfigError
from motiontrans.evaluate.sim_robot import SimRobot
from motiontrans.geometry import FloatArray
from motiontrans.registry import Registry
from motiontrans.sim.env import Episode

if TYPE_CHECKING:
    from motiontrans.evaluate.labels import LabelData, LabelSource
    from motiontrans.evaluate.replay import ReplayData, ReplaySource

# The calibration policies' view: the paper's T_P = 2 states, one frame, chunks of T_A = 16 whose
# first action is for the next policy step (the dataset's action_start = 1).
CALIBRATION_PROPRIO_HORIZON = 2
CALIBRATION_ACTION_START = 1


@dataclass(frozen=True)
class PolicySpec:
    name: str
    checkpoint: Path | None = None  # model: the model folder
    action_horizon: int = 16  # calibration policies' chunk length (a model has its own)
    policy_hz: int = 10
    source: ReplaySource | None = None  # replay: the human episode
    transport: str = "local"  # model: TRANSPORTS (local | server)
    url: str | None = None  # model over transport server: the policy server's ws:// URL
    labels: LabelSource | None = None  # labels: the robot episode of the shard dataset


class EvaluationPolicy(Protocol):
    """What an evaluation holds for the whole run (a worker's lifetime)."""

    uses_images: bool

    def link(self, robot: SimRobot) -> PolicyLink:
        """The policy as the loop sees it, for rollouts on ``robot``."""
        ...

    def close(self) -> None: ...


class CalibrationPolicy(Protocol):
    """A policy that reads the episode and the time (scripted, hold, replay, labels). One may
    also have ``action_start`` (its chunks' first action is for step k + action_start; default
    :data:`CALIBRATION_ACTION_START`)."""

    action_horizon: int

    def reset(self, episode: Episode, seed: int) -> None: ...

    def act(self, obs: Observation, t: float) -> FloatArray: ...


class SimPolicyLink:
    """A :class:`CalibrationPolicy` behind the ``PolicyLink`` interface, on one simulated robot."""

    def __init__(self, policy: CalibrationPolicy, robot: SimRobot, name: str) -> None:
        self.policy = policy
        self.robot = robot
        task = robot.env.task.name
        self.metadata: dict[str, Any] = {
            "policy_id": name,
            "observation": ObservationSpec(
                CALIBRATION_PROPRIO_HORIZON, 1, (task,), tuple(EMBODIMENTS)
            ).to_wire(),
            "action": ActionSpec(
                policy.action_horizon, int(getattr(policy, "action_start", CALIBRATION_ACTION_START))
            ).to_wire(),
        }

    @property
    def action_spec(self) -> ActionSpec:
        return ActionSpec.from_wire(self.metadata["action"])

    def reset(self, seed: int) -> None:
        # The loop resets the robot first: the episode is the one just drawn.
        assert self.robot.env.episode is not None
        self.policy.reset(self.robot.env.episode, seed)

    def infer(self, obs: Observation) -> Plan:
        start = time.perf_counter()
        states = np.asarray(self.policy.act(obs, self.robot.elapsed_s), dtype=np.float64)
        chunk = ActionChunk(pose_from_state(states), states[:, HAND_SLICE].copy(), states)
        return Plan(chunk, {"round_trip_ms": (time.perf_counter() - start) * 1e3})

    def close(self) -> None:
        pass


class _Calibration:
    """An :class:`EvaluationPolicy` of a calibration policy (a new link per robot; cheap)."""

    uses_images = False

    def __init__(self, spec: PolicySpec, policy: CalibrationPolicy) -> None:
        self.spec = spec
        self.policy = policy

    def link(self, robot: SimRobot) -> PolicyLink:
        return SimPolicyLink(self.policy, robot, self.spec.name)

    def close(self) -> None:
        pass


class ScriptedPolicy:
    """The robot demonstrator's trajectory of this arrangement, sampled at the policy rate."""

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

    def __init__(self, spec: PolicySpec) -> None:
        self.action_horizon = spec.action_horizon
        self._start: FloatArray | None = None

    def reset(self, episode: Episode, seed: int) -> None:
        self._start = None

    def act(self, obs: Observation, t: float) -> FloatArray:
        if self._start is None:
            self._start = state_from_pose(obs.wrist_poses[-1], obs.hand_joints[-1])
        return np.repeat(self._start[None], self.action_horizon, axis=0)


class ReplayPolicy:
    """A human episode's transformed motion, executed chunk-relative from the robot's pose as the
    loop's anchor reports it."""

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


class LabelsPolicy:
    """A robot episode's own normalised action chunks (the dataset's labels), decoded at the
    observation's current pose by :meth:`PolicyTransform.actions`, exactly as ``Policy.act``
    decodes a model's output: the oracle of the one path (see :mod:`motiontrans.evaluate.labels`)."""

    def __init__(self, spec: PolicySpec, data: LabelData | None = None) -> None:
        """``data``: the episode already loaded (else it is loaded from ``spec.labels``)."""
        from motiontrans.evaluate.labels import LabelDataset, check_chunking

        if data is None:
            if spec.labels is None:
                raise ConfigError("policy labels needs a robot episode of a shard dataset (LabelSource)")
            data = LabelDataset(spec.labels.dataset).load(spec.labels)
        check_chunking(data, spec.policy_hz)
        self.data = data
        self.action_horizon = data.action_horizon
        self.action_start = data.action_start

    def reset(self, episode: Episode, seed: int) -> None:
        pass

    def act(self, obs: Observation, t: float) -> FloatArray:
        from motiontrans.evaluate.labels import label_states

        code = self.data.transform.embodiment_code(obs.embodiment)
        return label_states(self.data, np.asarray(obs.wrist_poses, dtype=np.float64)[-1], t, code)


# -- model: in-process or served ------------------------------------------------------------------
def _local(spec: PolicySpec) -> PolicyLink:
    if spec.checkpoint is None:
        raise ConfigError("policy model needs a checkpoint folder (--model)")
    return LocalPolicy.from_checkpoint(spec.checkpoint)


def _server(spec: PolicySpec) -> PolicyLink:
    if not spec.url:
        raise ConfigError("policy model over transport server needs the server's URL")
    # Raw frames (no JPEG): the served policy sees what the in-process one sees, bit for bit.
    return RemotePolicy(spec.url)


TRANSPORTS: Registry[Callable[[PolicySpec], PolicyLink]] = Registry("transport")
TRANSPORTS.add("local", _local)
TRANSPORTS.add("server", _server)


class ModelPolicy:
    """A trained checkpoint through the deployment client. Its DDIM noise restarts from a
    per-rollout seed (``reset``), so a rollout's result does not depend on which worker ran it,
    what ran before, or whether the model is served."""

    uses_images = True

    def __init__(self, spec: PolicySpec) -> None:
        self.policy = TRANSPORTS.get(spec.transport)(spec)
        obs = ObservationSpec.from_wire(self.policy.metadata["observation"])
        self.action_horizon = self.policy.action_spec.horizon
        self.proprio_horizon = obs.proprio_horizon
        self.image_history = obs.image_history

    def link(self, robot: SimRobot) -> PolicyLink:
        return self.policy

    def close(self) -> None:
        self.policy.close()


def _calibration(cls: Callable[[PolicySpec], CalibrationPolicy]) -> Callable[[PolicySpec], EvaluationPolicy]:
    return lambda spec: _Calibration(spec, cls(spec))


POLICIES: Registry[Callable[[PolicySpec], EvaluationPolicy]] = Registry("policy")
POLICIES.add("scripted", _calibration(ScriptedPolicy))
POLICIES.add("replay", _calibration(ReplayPolicy))
POLICIES.add("hold", _calibration(HoldPolicy))
POLICIES.add("labels", _calibration(LabelsPolicy))
POLICIES.add("model", ModelPolicy)


def make_policy(spec: PolicySpec) -> EvaluationPolicy:
    return POLICIES.get(spec.name)(spec)


def replay_policy(spec: PolicySpec, data: ReplayData) -> EvaluationPolicy:
    """The replay of one already loaded (and trimmed) human episode."""
    return _Calibration(spec, ReplayPolicy(spec, data))


def labels_policy(spec: PolicySpec, data: LabelData) -> EvaluationPolicy:
    """The labels of one already loaded robot episode."""
    return _Calibration(spec, LabelsPolicy(spec, data))
