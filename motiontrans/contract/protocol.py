"""The policy server's messages (protocol version 1), declared once for the server and the client.

Every message is a msgpack map (:mod:`motiontrans.contract.wire`) with a ``type``:

- server -> client, once on connect: ``metadata`` -- the policy id, the model card, the
  observation spec, the action spec, the tasks, the message size limit;
- client -> server: ``reset`` (``id``, ``seed``: the start of an episode; re-seeds this connection's
  sampling noise, so a rollout is reproducible) and ``infer`` (``id``, ``observation``);
- server -> client, one reply per request, in order: ``ok`` (to ``reset``), ``chunk`` (``id``,
  ``chunk`` {states, wrist_poses, hand_joints}, ``timing`` {decode_ms, infer_ms, server_ms}) or
  ``error`` (``id`` when the request had a usable one, ``code``, ``message``: one line).

An observation carries the camera frame either raw (``image``: uint8 (H, W, 3), or (T_I, H, W, 3)
with an image history) or JPEG-compressed (``image_jpeg``: one bytes object per frame, oldest
first), the wrist poses (T_P, 4, 4) and hand joints (T_P, 6) as float64 in the camera frame and
model radians, the task and the embodiment. Anything else is an error reply naming the field.
JPEG frames are decoded by the receiving side's own decoder (:func:`observation_from_wire`'s
``decode_jpeg``; the server's is OpenCV), so that this module needs numpy alone.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from motiontrans.contract.types import STATE_DIM, STATE_NAMES, ActionChunk, Observation
from motiontrans.contract.wire import WireError

# JPEG bytes -> RGB uint8 (H, W, 3); raises ProtocolError("request.image", ...) on bytes that do not
# decode.
JpegDecoder = Callable[[bytes], NDArray[np.uint8]]

PROTOCOL_VERSION = 1
MAX_IMAGE_SIDE = 4096
MIN_IMAGE_SIDE = 8
_RIGID_ROW_TOL = 1e-6


class ProtocolError(WireError):
    """A well-formed message that breaks the protocol (wrong type, field, shape or value)."""


@dataclass(frozen=True)
class ObservationSpec:
    """What one ``infer`` request must hold for this policy."""

    proprio_horizon: int
    image_history: int
    tasks: tuple[str, ...]
    embodiments: tuple[str, ...]

    def to_wire(self) -> dict[str, Any]:
        return {
            "image": {
                "dtype": "uint8",
                "layout": "RGB (H, W, 3), or (T_I, H, W, 3) oldest first",
                "history": self.image_history,
                "jpeg_key": "image_jpeg",
            },
            "wrist_poses": {"dtype": "float64", "shape": [self.proprio_horizon, 4, 4], "frame": "camera"},
            "hand_joints": {"dtype": "float64", "shape": [self.proprio_horizon, 6], "units": "model radians"},
            "tasks": list(self.tasks),
            "embodiments": list(self.embodiments),
        }

    @classmethod
    def from_wire(cls, data: Mapping[str, Any]) -> ObservationSpec:
        return cls(
            proprio_horizon=int(data["wrist_poses"]["shape"][0]),
            image_history=int(data["image"]["history"]),
            tasks=tuple(data["tasks"]),
            embodiments=tuple(data["embodiments"]),
        )


@dataclass(frozen=True)
class ActionSpec:
    """What a ``chunk`` reply holds: ``horizon`` states, the first at observation step + ``start``."""

    horizon: int
    start: int

    def to_wire(self) -> dict[str, Any]:
        return {
            "horizon": self.horizon,
            "start": self.start,
            "state_names": list(STATE_NAMES),
            "frame": "camera",
            "hand_units": "model radians",
        }

    @classmethod
    def from_wire(cls, data: Mapping[str, Any]) -> ActionSpec:
        return cls(horizon=int(data["horizon"]), start=int(data["start"]))


# -- small checks ---------------------------------------------------------------------------------
def _field(message: Mapping[str, Any], name: str, where: str) -> Any:
    if name not in message:
        raise ProtocolError("request.field", f"{where}: missing field {name!r}")
    return message[name]


def _array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise ProtocolError("request.type", f"{name} must be an array, got {type(value).__name__}")
    if value.shape != shape:
        raise ProtocolError("request.shape", f"{name}: expected shape {list(shape)}, got {list(value.shape)}")
    if value.dtype.kind != "f":
        raise ProtocolError("request.dtype", f"{name}: expected floats, got {value.dtype}")
    out = value.astype(np.float64)
    if not np.all(np.isfinite(out)):
        raise ProtocolError("request.value", f"{name}: contains NaN or infinite values")
    return out


def _choice(value: Any, name: str, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str):
        raise ProtocolError("request.type", f"{name} must be a string, got {type(value).__name__}")
    if value not in allowed:
        shown = ", ".join(allowed[:8]) + (" ..." if len(allowed) > 8 else "")
        raise ProtocolError("request.value", f"unknown {name} {value[:60]!r} (known: {shown})")
    return value


def _check_frame_size(shape: tuple[int, ...], name: str) -> None:
    h, w = shape[-3], shape[-2]
    if not (MIN_IMAGE_SIDE <= h <= MAX_IMAGE_SIDE and MIN_IMAGE_SIDE <= w <= MAX_IMAGE_SIDE):
        raise ProtocolError(
            "request.shape", f"{name}: frame {w}x{h} outside {MIN_IMAGE_SIDE}..{MAX_IMAGE_SIDE} px a side"
        )


def _raw_image(value: Any, history: int) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise ProtocolError("request.type", f"image must be an array, got {type(value).__name__}")
    if value.dtype != np.uint8:
        raise ProtocolError("request.dtype", f"image: expected uint8, got {value.dtype}")
    ok = (value.ndim == 3 and history == 1) or (value.ndim == 4 and value.shape[0] == history)
    if not ok or value.shape[-1] != 3:
        want = "(H, W, 3)" if history == 1 else f"({history}, H, W, 3)"
        raise ProtocolError("request.shape", f"image: expected {want} RGB, got {list(value.shape)}")
    _check_frame_size(value.shape, "image")
    return value


def _jpeg_image(value: Any, history: int, decode_jpeg: JpegDecoder | None) -> np.ndarray:
    if decode_jpeg is None:
        raise ProtocolError("request.field", "image_jpeg: this side decodes no JPEG, send raw image")
    frames = [value] if isinstance(value, bytes) else value
    if not isinstance(frames, list) or not all(isinstance(f, bytes) for f in frames):
        raise ProtocolError("request.type", "image_jpeg must be bytes or a list of bytes")
    if len(frames) != history:
        raise ProtocolError("request.shape", f"image_jpeg: expected {history} frame(s), got {len(frames)}")
    decoded = [decode_jpeg(f) for f in frames]
    for frame in decoded:
        _check_frame_size(frame.shape, "image_jpeg")
    if len({f.shape for f in decoded}) != 1:
        raise ProtocolError("request.shape", "image_jpeg: frames differ in size")
    return decoded[0] if history == 1 else np.stack(decoded)


# -- observations ------------------------------------------------------------------------------------
def observation_to_wire(obs: Observation, *, jpeg_frames: list[bytes] | None = None) -> dict[str, Any]:
    """The ``observation`` field of an ``infer`` request (raw frames unless ``jpeg_frames``)."""
    out: dict[str, Any] = {
        "wrist_poses": np.asarray(obs.wrist_poses, dtype=np.float64),
        "hand_joints": np.asarray(obs.hand_joints, dtype=np.float64),
        "task": obs.task,
        "embodiment": obs.embodiment,
    }
    if jpeg_frames is not None:
        out["image_jpeg"] = list(jpeg_frames)
    else:
        out["image"] = np.ascontiguousarray(obs.image, dtype=np.uint8)
    return out


def observation_from_wire(
    data: Any, spec: ObservationSpec, decode_jpeg: JpegDecoder | None = None
) -> Observation:
    """Check one ``observation`` field against the spec; a :class:`ProtocolError` names the field.
    ``decode_jpeg``: how this side decodes ``image_jpeg`` frames (None: it accepts raw frames only)."""
    if not isinstance(data, dict):
        raise ProtocolError("request.type", f"observation must be a map, got {type(data).__name__}")
    extra = sorted(set(data) - {"image", "image_jpeg", "wrist_poses", "hand_joints", "task", "embodiment"})
    if extra:
        raise ProtocolError("request.field", f"observation: unknown field(s) {', '.join(map(str, extra))}")
    if ("image" in data) == ("image_jpeg" in data):
        raise ProtocolError("request.field", "observation: exactly one of image and image_jpeg is required")
    T = spec.proprio_horizon
    poses = _array(_field(data, "wrist_poses", "observation"), "wrist_poses", (T, 4, 4))
    if not np.allclose(poses[:, 3], [0.0, 0.0, 0.0, 1.0], atol=_RIGID_ROW_TOL, rtol=0.0):
        raise ProtocolError("request.value", "wrist_poses: last row of each pose must be [0, 0, 0, 1]")
    hand = _array(_field(data, "hand_joints", "observation"), "hand_joints", (T, 6))
    task = _choice(_field(data, "task", "observation"), "task", spec.tasks)
    embodiment = _choice(data.get("embodiment", "robot"), "embodiment", spec.embodiments)
    if "image" in data:
        image = _raw_image(data["image"], spec.image_history)
    else:
        image = _jpeg_image(data["image_jpeg"], spec.image_history, decode_jpeg)
    return Observation(image=image, wrist_poses=poses, hand_joints=hand, task=task, embodiment=embodiment)


# -- chunks -------------------------------------------------------------------------------------------
def chunk_to_wire(chunk: ActionChunk) -> dict[str, Any]:
    return {
        "states": np.asarray(chunk.states, dtype=np.float64),
        "wrist_poses": np.asarray(chunk.wrist_poses, dtype=np.float64),
        "hand_joints": np.asarray(chunk.hand_joints, dtype=np.float64),
    }


def chunk_from_wire(data: Any, spec: ActionSpec) -> ActionChunk:
    if not isinstance(data, dict):
        raise ProtocolError("reply.type", "chunk must be a map")
    T = spec.horizon
    try:
        return ActionChunk(
            wrist_poses=_array(data.get("wrist_poses"), "wrist_poses", (T, 4, 4)),
            hand_joints=_array(data.get("hand_joints"), "hand_joints", (T, 6)),
            states=_array(data.get("states"), "states", (T, STATE_DIM)),
        )
    except ProtocolError as exc:
        raise ProtocolError("reply.chunk", exc.problem) from None


# -- requests and replies ---------------------------------------------------------------------------
REQUEST_TYPES = ("reset", "infer")


def request_id(message: Any) -> int | None:
    """The request's ``id`` when it is a usable integer (echoed in the reply), else None."""
    if isinstance(message, dict):
        value = message.get("id")
        if isinstance(value, int) and not isinstance(value, bool) and -(2**63) <= value < 2**64:
            return value
    return None


def request_type(message: Any) -> str:
    if not isinstance(message, dict):
        raise ProtocolError("request.type", f"a request must be a map, got {type(message).__name__}")
    kind = message.get("type")
    if kind not in REQUEST_TYPES:
        raise ProtocolError("request.type", f"unknown request type {str(kind)[:40]!r} (known: reset, infer)")
    if request_id(message) is None:
        raise ProtocolError("request.field", "a request needs an integer id")
    return str(kind)


def reset_seed(message: Mapping[str, Any]) -> int:
    seed = message.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ProtocolError("request.value", "reset: seed must be an integer in 0..2**63-1")
    return seed


def error_reply(request: int | None, code: str, message: str) -> dict[str, Any]:
    one_line = " ".join(message.split())[:500]
    return {"type": "error", "id": request, "code": code, "message": one_line}
