"""openpi's dialect of the policy socket (``openpi_client.websocket_client_policy``), spoken by the
same server beside protocol v1, so that an openpi robot runtime can use a served checkpoint as is.

What an openpi client does, and how the server meets it:

- it sends the bare observation map, without ``type`` or ``id``: a request map **without a
  ``type`` key** is an openpi infer (:func:`is_openpi_request`); one with ``type`` is protocol v1;
- its arrays are ``msgpack_numpy`` maps, which :func:`motiontrans.contract.wire.unpack` decodes
  through the same checks as the extension; the reply's arrays go back as such maps
  (``wire.pack(..., arrays="openpi")``), because its decoder knows no extension type;
- it expects a flat reply, ``{"actions": (T_A, D), ..., "server_timing": {...}}``
  (:func:`chunk_to_openpi`), and an error as a **text frame**, on which it raises
  (:func:`error_text`); the connection stays open after one.

The observation keys (:func:`observation_from_openpi`): each field of a v1 observation by its own
name or with openpi's ``observation/`` prefix (``observation/image``, ``observation/wrist_poses``,
...), ``prompt`` for ``task``, and ``state`` (T_P, 15) -- the policy's own state layout
(:data:`~motiontrans.contract.types.STATE_NAMES`) -- in place of ``wrist_poses`` and
``hand_joints``. Anything else is an error naming the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import msgpack
import numpy as np

from motiontrans.contract.poses import pose_from_state
from motiontrans.contract.protocol import (
    JpegDecoder,
    ObservationSpec,
    ProtocolError,
    observation_from_wire,
)
from motiontrans.contract.types import HAND_SLICE, STATE_DIM, ActionChunk, Observation

PREFIX = "observation/"
# The v1 observation fields an openpi request may name, bare or with PREFIX.
FIELDS = ("image", "image_jpeg", "wrist_poses", "hand_joints", "state", "task", "embodiment")
ALIASES = {"prompt": "task"}  # openpi's language instruction names a task of the checkpoint
_SNIFF_KEYS = 64  # a request map has a handful of keys; a longer one is sniffed no further


def is_openpi_request(message: Any) -> bool:
    """A decoded request in openpi's dialect: a map without a ``type``."""
    return isinstance(message, dict) and "type" not in message


def sniff_openpi(data: bytes | bytearray | memoryview) -> bool:
    """Whether raw bytes that failed to decode (over the size limit, an array map that fails its
    checks) are an openpi request: a top-level map none of whose first keys is ``type``. Values
    are skipped, not built, so an oversized message costs no copy of its arrays."""
    unpacker = msgpack.Unpacker(raw=False, max_buffer_size=max(len(data), 1))
    unpacker.feed(data)
    try:
        keys = unpacker.read_map_header()
        for _ in range(min(keys, _SNIFF_KEYS)):
            if unpacker.unpack() == "type":
                return False
            unpacker.skip()
    except Exception:  # not a map, or cut short: whatever it is, it is no openpi request
        return False
    return True


def _canonical(data: Mapping[Any, Any]) -> dict[str, Any]:
    """The request's keys as v1 field names; a key that names no field, or two keys for one
    field, is an error naming the sender's keys."""
    out: dict[str, Any] = {}
    sources: dict[str, str] = {}
    unknown: list[str] = []
    for key, value in data.items():
        name = str(key)
        field = ALIASES.get(name, name.removeprefix(PREFIX))
        if field not in FIELDS or not isinstance(key, str):
            unknown.append(name)
            continue
        if field in out:
            raise ProtocolError(
                "request.field", f"observation: {sources[field]!r} and {name!r} are one field"
            )
        out[field], sources[field] = value, name
    if unknown:
        shown = ", ".join(sorted(unknown)[:8])
        raise ProtocolError(
            "request.field",
            f"observation: unknown key(s) {shown} (known: [observation/]{{{', '.join(FIELDS)}}}, prompt)",
        )
    return out


def _poses_from_state(value: Any, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """``state`` (T_P, 15) -> wrist poses (T_P, 4, 4), hand joints (T_P, 6)."""
    if not isinstance(value, np.ndarray) or value.dtype.kind != "f":
        raise ProtocolError("request.type", "state must be an array of floats")
    if value.shape != (horizon, STATE_DIM):
        raise ProtocolError(
            "request.shape", f"state: expected shape {[horizon, STATE_DIM]}, got {list(value.shape)}"
        )
    state = value.astype(np.float64)
    if not np.all(np.isfinite(state)):
        raise ProtocolError("request.value", "state: contains NaN or infinite values")
    with np.errstate(invalid="ignore", divide="ignore"):
        poses = pose_from_state(state)
    if not np.all(np.isfinite(poses)):  # rot6d rows of length 0, or parallel: no rotation
        raise ProtocolError("request.value", "state: the rot6d rows do not span a rotation")
    return poses, state[:, HAND_SLICE].copy()


def observation_from_openpi(
    data: Mapping[Any, Any], spec: ObservationSpec, decode_jpeg: JpegDecoder | None = None
) -> Observation:
    """An openpi request map -> the observation, through the same checks as a v1 one."""
    fields = _canonical(data)
    if "state" in fields:
        if "wrist_poses" in fields or "hand_joints" in fields:
            raise ProtocolError(
                "request.field", "observation: send state or wrist_poses and hand_joints, not both"
            )
        fields["wrist_poses"], fields["hand_joints"] = _poses_from_state(
            fields.pop("state"), spec.proprio_horizon
        )
    return observation_from_wire(fields, spec, decode_jpeg)


def chunk_to_openpi(chunk: ActionChunk, timing: Mapping[str, float]) -> dict[str, Any]:
    """openpi's flat reply: ``actions`` the chunk's states (T_A, 15) in ``STATE_NAMES`` order (the
    layout ``state`` is sent in), the absolute poses and hand joints beside them, and the timing."""
    return {
        "actions": np.asarray(chunk.states, dtype=np.float64),
        "wrist_poses": np.asarray(chunk.wrist_poses, dtype=np.float64),
        "hand_joints": np.asarray(chunk.hand_joints, dtype=np.float64),
        "server_timing": {key: float(value) for key, value in timing.items()},
    }


def error_text(code: str, problem: str) -> str:
    """An error as openpi's client shows it (the text of a text frame): one line, code first."""
    return f"{code}: {' '.join(problem.split())[:500]}"
