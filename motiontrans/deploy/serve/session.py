"""What the server and the in-process adapter share: a checkpoint's metadata message and one
episode's view of the policy (its own sampling noise, re-seeded by ``reset``).

Several connections use one loaded model; each gets a :class:`PolicySession` whose DDIM start
noise comes from its own generator, so a client's rollout does not depend on what other clients
asked, and the in-process path gives the same chunks as the served one for the same seed.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

from motiontrans.contract.protocol import PROTOCOL_VERSION, ActionSpec, ObservationSpec
from motiontrans.contract.types import EMBODIMENTS, ActionChunk, Observation
from motiontrans.policy.checkpoint import CARD_FILE, EMA_WEIGHTS_FILE, METADATA_FILE
from motiontrans.policy.policy import Policy
from motiontrans.version import __version__

POLICY_ID_CHARS = 16


def policy_id(model_dir: Path | str) -> str:
    """A content id of a checkpoint: its metadata and its EMA weights (what ``act`` uses)."""
    digest = hashlib.sha256()
    for name in (METADATA_FILE, EMA_WEIGHTS_FILE):
        digest.update(name.encode() + b"\0")
        digest.update(hashlib.sha256((Path(model_dir) / name).read_bytes()).digest())
    return f"sha256:{digest.hexdigest()[:POLICY_ID_CHARS]}"


def observation_spec(policy: Policy) -> ObservationSpec:
    return ObservationSpec(
        proprio_horizon=policy.transform.proprio_horizon,
        image_history=policy.transform.image_history,
        tasks=tuple(policy.transform.tasks),
        embodiments=tuple(EMBODIMENTS),
    )


def action_spec(policy: Policy) -> ActionSpec:
    chunking = policy.metadata["loader"]["chunking"]
    return ActionSpec(horizon=int(chunking["action_horizon"]), start=int(chunking["action_start"]))


def metadata_message(
    policy: Policy, *, policy_id: str, model_card: str, max_message_bytes: int
) -> dict[str, Any]:
    """The ``metadata`` message sent on connect."""
    return {
        "type": "metadata",
        "protocol": PROTOCOL_VERSION,
        "server": f"motiontrans {__version__}",
        "policy_id": policy_id,
        "model_card": model_card,
        "tasks": list(policy.transform.tasks),
        "observation": observation_spec(policy).to_wire(),
        "action": action_spec(policy).to_wire(),
        "max_message_bytes": max_message_bytes,
    }


def read_card(model_dir: Path | str) -> str:
    path = Path(model_dir) / CARD_FILE
    return path.read_text() if path.is_file() else ""


class PolicySession:
    """One client's (or one rollout's) use of a loaded policy."""

    def __init__(self, policy: Policy, seed: int = 0) -> None:
        self.shared = policy
        self._view = Policy(policy.model, policy.transform, policy.metadata, seed=seed)

    def reset(self, seed: int) -> None:
        self._view = Policy(self.shared.model, self.shared.transform, self.shared.metadata, seed=seed)

    def act(self, obs: Observation) -> tuple[ActionChunk, float]:
        """The chunk and the inference time in milliseconds."""
        start = time.perf_counter()
        chunk = self._view.act(obs)
        return chunk, (time.perf_counter() - start) * 1e3
