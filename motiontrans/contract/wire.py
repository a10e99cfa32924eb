"""The wire codec of the policy server: msgpack, with numpy arrays as typed binary.

An array travels as msgpack extension type :data:`NDARRAY_EXT` whose payload is itself msgpack:
``[dtype, shape, data]`` -- the dtype as a little-endian numpy type string from a fixed allow-list
(``"<f8"``, ``"|u1"``, ...), the shape as a list of non-negative integers, the raw C-order bytes.
Nothing is ever pickled and no object dtype exists on the wire, so a message can only ever decode
into plain data (dicts, lists, str, bytes, numbers, bools, None) and numeric arrays.

Decoding is defensive: a message larger than the limit, bytes that are not msgpack, nesting deeper
than :data:`MAX_DEPTH`, an unknown extension, a dtype off the list, or a shape whose size does not
match the bytes are all a :class:`WireError` with a one-line reason (the server answers it with an
error reply and keeps the connection).
"""

from __future__ import annotations

import math
from typing import Any

import msgpack
import numpy as np

from motiontrans.errors import MotionTransError

NDARRAY_EXT = 1
MAX_MESSAGE_BYTES = 16 * 1024 * 1024  # default limit; a 640x480 RGB frame is 0.9 MiB
# A websocket frame over this many times the message limit is refused by the websocket layer
# itself (close code 1009), on both sides: it cannot be answered without first buffering it whole.
HARD_LIMIT_FACTOR = 4
MAX_DEPTH = 32  # nesting of lists/maps; messages of this protocol need 4
MAX_NDIM = 8

# Only fixed-size numeric and boolean types; names as numpy's little-endian ``dtype.str``.
ALLOWED_DTYPES: frozenset[str] = frozenset(
    {"|b1", "|u1", "|i1", "<u2", "<i2", "<u4", "<i4", "<u8", "<i8", "<f2", "<f4", "<f8"}
)


class WireError(MotionTransError):
    """A message that cannot be encoded or decoded; ``code`` is machine-readable."""

    def __init__(self, code: str, problem: str) -> None:
        self.code = code
        self.problem = problem
        super().__init__(f"{code}: {problem}")


def _array_payload(array: np.ndarray) -> bytes:
    little = (
        array.astype(array.dtype.newbyteorder("<"), copy=False) if array.dtype.byteorder == ">" else array
    )
    dtype = little.dtype.str
    if dtype not in ALLOWED_DTYPES:
        raise WireError("wire.dtype", f"arrays of dtype {array.dtype} cannot be sent")
    data = np.ascontiguousarray(little).tobytes()
    return msgpack.packb([dtype, list(little.shape), data], use_bin_type=True)


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return msgpack.ExtType(NDARRAY_EXT, _array_payload(obj))
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    raise WireError("wire.type", f"cannot send a {type(obj).__name__}")


def pack(message: Any, *, max_bytes: int = MAX_MESSAGE_BYTES) -> bytes:
    """One message -> bytes. Tuples go as lists (msgpack has no tuple)."""
    try:
        data = msgpack.packb(message, default=_default, use_bin_type=True, strict_types=False)
    except WireError:
        raise
    except (TypeError, ValueError, OverflowError) as exc:
        raise WireError("wire.type", f"cannot encode the message ({exc})") from None
    if len(data) > max_bytes:
        raise WireError("wire.too_large", f"message of {len(data)} bytes exceeds the limit of {max_bytes}")
    return data


def _decode_array(payload: bytes) -> np.ndarray:
    try:
        parts = msgpack.unpackb(payload, raw=False, use_list=True)
    except Exception as exc:  # any malformed payload is the sender's problem, never ours
        raise WireError("wire.array", f"array payload is not msgpack ({type(exc).__name__})") from None
    if not (isinstance(parts, list) and len(parts) == 3):
        raise WireError("wire.array", "array payload must be [dtype, shape, data]")
    dtype, shape, data = parts
    if not isinstance(dtype, str) or dtype not in ALLOWED_DTYPES:
        raise WireError("wire.dtype", f"array dtype {dtype!r} is not allowed")
    if (
        not isinstance(shape, list)
        or len(shape) > MAX_NDIM
        or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)
    ):
        raise WireError("wire.shape", f"array shape {shape!r} is not a list of at most {MAX_NDIM} sizes")
    if not isinstance(data, bytes):
        raise WireError("wire.array", "array data must be bytes")
    expected = math.prod(shape) * np.dtype(dtype).itemsize
    if expected != len(data):
        raise WireError("wire.shape", f"shape {shape} of {dtype} needs {expected} bytes, got {len(data)}")
    # A copy: the receiver owns a writable, aligned array independent of the message buffer.
    return np.frombuffer(data, dtype=np.dtype(dtype)).reshape(shape).copy()


def _ext_hook(code: int, payload: bytes) -> Any:
    if code != NDARRAY_EXT:
        raise WireError("wire.ext", f"unknown extension type {code}")
    return _decode_array(payload)


def _depth(obj: Any, level: int = 0) -> int:
    if level > MAX_DEPTH:
        return level
    if isinstance(obj, dict):
        return max((_depth(v, level + 1) for v in obj.values()), default=level + 1)
    if isinstance(obj, list):
        return max((_depth(v, level + 1) for v in obj), default=level + 1)
    return level


def unpack(data: bytes | bytearray | memoryview, *, max_bytes: int = MAX_MESSAGE_BYTES) -> Any:
    """Bytes -> one message, or a :class:`WireError` saying why not."""
    if len(data) > max_bytes:
        raise WireError("wire.too_large", f"message of {len(data)} bytes exceeds the limit of {max_bytes}")
    try:
        message = msgpack.unpackb(
            bytes(data), raw=False, use_list=True, strict_map_key=True, ext_hook=_ext_hook
        )
    except WireError:
        raise
    except msgpack.ExtraData:
        raise WireError("wire.malformed", "extra bytes after the message") from None
    except Exception as exc:  # FormatError, StackError, ValueError, UnicodeDecodeError, ...
        raise WireError("wire.malformed", f"not a msgpack message ({type(exc).__name__})") from None
    if _depth(message) > MAX_DEPTH:
        raise WireError("wire.malformed", f"message nests deeper than {MAX_DEPTH} levels")
    return message
