"""The robot side's view of a policy: :class:`PolicyLink`, served (:class:`RemotePolicy`, over the
websockets protocol) or in-process (:class:`LocalPolicy`), with the same interface and, for the
same seed and observations, the same chunks.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
from websockets.sync.client import ClientConnection, connect

from motiontrans.deploy.protocol import (
    PROTOCOL_VERSION,
    ActionSpec,
    ObservationSpec,
    chunk_from_wire,
    observation_to_wire,
)
from motiontrans.deploy.server import HARD_LIMIT_FACTOR
from motiontrans.deploy.session import PolicySession, metadata_message, policy_id, read_card
from motiontrans.deploy.wire import MAX_MESSAGE_BYTES, WireError, pack, unpack
from motiontrans.errors import MotionTransError
from motiontrans.policy.policy import Policy
from motiontrans.policy.transforms import ActionChunk, Observation


class PolicyServerError(MotionTransError):
    """The server answered a request with an ``error`` reply (or broke the protocol)."""

    def __init__(self, code: str, message: str) -> None:
        self.code = code
        super().__init__(f"{code}: {message}")


@dataclass(frozen=True)
class Plan:
    """One answered request: the chunk and where the time went (milliseconds)."""

    chunk: ActionChunk
    timing: dict[str, float] = field(default_factory=dict)


class PolicyLink(Protocol):
    metadata: dict[str, Any]

    @property
    def action_spec(self) -> ActionSpec: ...

    def reset(self, seed: int) -> None: ...

    def infer(self, obs: Observation) -> Plan: ...

    def close(self) -> None: ...


class LocalPolicy:
    """A checkpoint loaded in this process, behind the :class:`PolicyLink` interface."""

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


def encode_jpeg_rgb(image: np.ndarray, quality: int = 90) -> bytes:
    ok, buf = cv2.imencode(
        ".jpg",
        cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR),
        [cv2.IMWRITE_JPEG_QUALITY, quality],
    )
    if not ok:
        raise ValueError("JPEG encoding failed")
    return buf.tobytes()


class RemotePolicy:
    """A client of ``motiontrans serve-policy``. Synchronous: one request at a time, as the
    protocol wants; a robot loop that must not block runs it through a threaded planner.

    ``jpeg_quality``: send frames JPEG-compressed (less to transport, one lossy encode more);
    None sends them raw (what the in-process path sees, bit for bit).
    """

    def __init__(
        self,
        url: str,
        *,
        token: str | None = None,
        jpeg_quality: int | None = None,
        open_timeout: float = 10.0,
    ) -> None:
        headers = {"Authorization": f"Bearer {token}"} if token else None
        # Entered as a context (what websockets >= 17.1 asks of a connection kept open).
        self._stack = contextlib.ExitStack()
        self._ws: ClientConnection = self._stack.enter_context(
            connect(
                url,
                additional_headers=headers,
                compression=None,
                max_size=HARD_LIMIT_FACTOR * MAX_MESSAGE_BYTES,
                open_timeout=open_timeout,
            )
        )
        self.jpeg_quality = jpeg_quality
        self._next_id = 0
        self.metadata: dict[str, Any] = self._receive()
        if self.metadata.get("type") != "metadata" or self.metadata.get("protocol") != PROTOCOL_VERSION:
            self.close()
            raise PolicyServerError(
                "protocol.version",
                f"expected metadata of protocol v{PROTOCOL_VERSION}, got {self.metadata!r:.200}",
            )
        self.observation_spec = ObservationSpec.from_wire(self.metadata["observation"])
        self.max_message_bytes = int(self.metadata["max_message_bytes"])

    @property
    def action_spec(self) -> ActionSpec:
        return ActionSpec.from_wire(self.metadata["action"])

    def _receive(self) -> dict[str, Any]:
        data = self._ws.recv()
        if isinstance(data, str):
            raise PolicyServerError("protocol.text", "the server sent a text frame")
        try:
            message = unpack(data, max_bytes=HARD_LIMIT_FACTOR * MAX_MESSAGE_BYTES)
        except WireError as exc:
            raise PolicyServerError(exc.code, exc.problem) from None
        if not isinstance(message, dict):
            raise PolicyServerError("protocol.reply", "a reply must be a map")
        return message

    def request(self, message: dict[str, Any]) -> dict[str, Any]:
        """Send one request, return its reply (an ``error`` reply raises :class:`PolicyServerError`)."""
        self._next_id += 1
        rid = self._next_id
        self._ws.send(pack({**message, "id": rid}, max_bytes=self.max_message_bytes))
        reply = self._receive()
        if reply.get("type") == "error":
            raise PolicyServerError(str(reply.get("code")), str(reply.get("message")))
        if reply.get("id") != rid:
            raise PolicyServerError("protocol.order", f"reply to request {reply.get('id')}, expected {rid}")
        return reply

    def reset(self, seed: int) -> None:
        self.request({"type": "reset", "seed": int(seed)})

    def infer(self, obs: Observation) -> Plan:
        start = time.perf_counter()
        jpeg = None
        if self.jpeg_quality is not None:
            frames = obs.image if obs.image.ndim == 4 else obs.image[None]
            jpeg = [encode_jpeg_rgb(f, self.jpeg_quality) for f in frames]
        encoded = time.perf_counter()
        reply = self.request({"type": "infer", "observation": observation_to_wire(obs, jpeg_frames=jpeg)})
        chunk = chunk_from_wire(reply.get("chunk"), self.action_spec)
        end = time.perf_counter()
        timing = {k: float(v) for k, v in dict(reply.get("timing") or {}).items()}
        timing["client_encode_ms"] = (encoded - start) * 1e3
        timing["round_trip_ms"] = (end - encoded) * 1e3
        return Plan(chunk, timing)

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> RemotePolicy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
