"""A checkpoint loaded in this process behind the robot side's
:class:`~motiontrans.deploy.robot.client.PolicyLink` interface: what the sim evaluation and the
tests use without a socket. It gives the served policy's chunks for the same seed and observations.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from motiontrans.contract.protocol import ActionSpec
from motiontrans.contract.types import Observation
from motiontrans.contract.wire import MAX_MESSAGE_BYTES
from motiontrans.deploy.robot.client import Plan
from motiontrans.deploy.serve.session import PolicySession, metadata_message, policy_id, read_card
from motiontrans.policy.policy import Policy


class LocalPolicy:
    """A checkpoint loaded in this process, behind the ``PolicyLink`` interface."""

    def __init__(self, policy: Policy, metadata: dict[str, Any]) -> None:
        self.metadata = metadata
        self._session = PolicySession(policy)

    @classmethod
    def from_checkpoint(cls, model_dir: Path | str) -> LocalPolicy:
        policy = Policy.from_checkpoint(model_dir)
        meta = metadata_message(
            policy,
            policy_id=policy_id(model_dir),
            model_card=read_card(model_dir),
            max_message_bytes=MAX_MESSAGE_BYTES,
        )
        return cls(policy, meta)

    @property
    def action_spec(self) -> ActionSpec:
        return ActionSpec.from_wire(self.metadata["action"])

    def reset(self, seed: int) -> None:
        self._session.reset(seed)

    def infer(self, obs: Observation) -> Plan:
        start = time.perf_counter()
        chunk, infer_ms = self._session.act(obs)
        return Plan(chunk, {"infer_ms": infer_ms, "round_trip_ms": (time.perf_counter() - start) * 1e3})

    def close(self) -> None:
        pass
