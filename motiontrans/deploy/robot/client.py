"""The robot side's view of a policy: :class:`PolicyLink`, served (:class:`RemotePolicy`, over the
websockets protocol) or in-process (``motiontrans.deploy.serve.local.LocalPolicy``, which loads the
model and so lives on the server side), with the same interface and, for the same seed and
observations, the same chunks.

Imports the contract, numpy and websockets only (a robot PC installs ``motiontrans[robot]``).
Sending JPEG frames (``jpeg_quality``) needs OpenCV too (``motiontrans[robot-record]``).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from websockets.sync.client import ClientConnection, connect

from motiontrans.contract.protocol import (
    PROTOCOL_VERSION,
    ActionSpec,
    ObservationSpec,
    chunk_from_wire,
    observation_to_wire,
)
from motiontrans.contract.types import ActionChunk, Observation
from motiontrans.contract.wire import HARD_LIMIT_FACTOR, MAX_MESSAGE_BYTES, WireError, pack, unpack
from motiontrans.errors import MotionTransError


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


def encode_jpeg_rgb(image: np.ndarray, quality: int = 90) -> bytes:
    """An RGB frame as JPEG bytes. OpenCV is imported here, not with the module: it is an optional
    dependency of the robot side (only a client that compresses its frames needs it)."""
    import cv2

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
