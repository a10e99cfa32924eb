"""The wire codec of the policy server: msgpack, with numpy arrays as typed binary.

An array travels as msgpack extension type :data:`NDARRAY_EXT` whose payload is itself msgpack:
``[dtype, shape, data]`` -- the dtype as a little-endian numpy type string from a fixed allow-list
(``"<f8"``, ``"|u1"``, ...), the shape as a list of non-negative integers, the raw C-order bytes.
Nothing is ever pickled and no object dtype exists on the wire, so a message can only ever decode
into plain data (dicts, lists, str, bytes, numbers, bools, None) and numeric arrays.

Arrays also decode from openpi's encoding (``openpi_client.msgpack_numpy``): a map
``{b"__ndarray__": True, b"data": bytes, b"dtype": str, b"shape": [...]}``, a numpy scalar as
``{b"__npgeneric__": True, b"data": value, b"dtype": str}``. Such a map passes the same dtype
allow-list, rank and size checks as the extension; ``pack(..., arrays="openpi")`` writes arrays
that way for an openpi client (which decodes no extension).

Decoding is defensive: a message larger than the limit, bytes that are not msgpack, nesting deeper
than :data:`MAX_DEPTH`, an unknown extension, a dtype off the list, or a shape whose size does not
match the bytes are all a :class:`WireError` with a one-line reason (the server answers it with an
error reply and keeps the connection).
"""

from __future__ import annotations

import math
from typing import Any, Literal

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


# How ``pack`` writes arrays: this protocol's extension, or openpi's maps.
ArrayEncoding = Literal["ext", "openpi"]
_ND_KEY = b"__ndarray__"
_GENERIC_KEY = b"__npgeneric__"
_ND_KEYS = frozenset({_ND_KEY, b"data", b"dtype", b"shape"})
_GENERIC_KEYS = frozenset({_GENERIC_KEY, b"data", b"dtype"})


class WireError(MotionTransError):
    """A message that cannot be encoded or decoded; ``code`` is machine-readable."""

    def __init__(self, code: str, problem: str) -> None:
        self.code = code
        self.problem = problem
        super().__init__(f"{code}: {problem}")


def _array_parts(array: np.ndarray) -> tuple[str, list[int], bytes]:
    """(dtype string, shape, C-order little-endian bytes) of an array the allow-list admits."""
    little = (
        array.astype(array.dtype.newbyteorder("<"), copy=False) if array.dtype.byteorder == ">" else array
    )
    dtype = little.dtype.str
    if dtype not in ALLOWED_DTYPES:
        raise WireError("wire.dtype", f"arrays of dtype {array.dtype} cannot be sent")
    return dtype, list(little.shape), np.ascontiguousarray(little).tobytes()


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return msgpack.ExtType(NDARRAY_EXT, msgpack.packb(list(_array_parts(obj)), use_bin_type=True))
    return _scalar(obj)


def _default_openpi(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        dtype, shape, data = _array_parts(obj)
        return {_ND_KEY: True, b"data": data, b"dtype": dtype, b"shape": shape}
    return _scalar(obj)


def _scalar(obj: Any) -> Any:
    """numpy scalars as plain numbers (both encodings: every msgpack reader decodes them)."""
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    raise WireError("wire.type", f"cannot send a {type(obj).__name__}")


def pack(message: Any, *, max_bytes: int = MAX_MESSAGE_BYTES, arrays: ArrayEncoding = "ext") -> bytes:
    """One message -> bytes. Tuples go as lists (msgpack has no tuple). ``arrays="openpi"``: arrays
    as openpi's maps, for a reader that knows no extension type."""
    default = _default_openpi if arrays == "openpi" else _default
    try:
        data = msgpack.packb(message, default=default, use_bin_type=True, strict_types=False)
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
    return _array_from_parts(dtype, shape, data)


def _array_from_parts(dtype: Any, shape: Any, data: Any) -> np.ndarray:
    """The checks every received array passes, whichever encoding carried it."""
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


def _openpi_hook(obj: dict[Any, Any]) -> Any:
    """openpi's array and scalar maps -> numpy; any other map unchanged. A map that carries either
    marker key is held to the marker's exact key set (no half-array passes as plain data)."""
    if _ND_KEY in obj:
        if set(obj) != _ND_KEYS or obj[_ND_KEY] is not True:
            raise WireError("wire.array", "an openpi array map needs exactly __ndarray__, data, dtype, shape")
        return _array_from_parts(obj[b"dtype"], obj[b"shape"], obj[b"data"])
    if _GENERIC_KEY in obj:
        if set(obj) != _GENERIC_KEYS or obj[_GENERIC_KEY] is not True:
            raise WireError("wire.array", "an openpi scalar map needs exactly __npgeneric__, data, dtype")
        return _generic_from_parts(obj[b"dtype"], obj[b"data"])
    return obj


def _scalar_fits(kind: str, value: Any) -> bool:
    """Whether a scalar's value has the Python type of its dtype's kind (openpi sends ``item()``);
    bool is an int subclass, so a bool is refused for a numeric dtype and a number for bool."""
    if kind == "b":
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    return isinstance(value, int) if kind in "iu" else isinstance(value, int | float)


def _generic_from_parts(dtype: Any, value: Any) -> np.generic:
    if not isinstance(dtype, str) or dtype not in ALLOWED_DTYPES:
        raise WireError("wire.dtype", f"scalar dtype {dtype!r} is not allowed")
    kind = np.dtype(dtype).kind
    if not _scalar_fits(kind, value):
        raise WireError("wire.array", f"scalar of dtype {dtype} cannot hold a {type(value).__name__}")
    if kind in "iu":
        info = np.iinfo(np.dtype(dtype))
        if not int(info.min) <= value <= int(info.max):
            raise WireError("wire.array", f"scalar {value} is out of range for {dtype}")
    result: np.generic = np.dtype(dtype).type(value)
    return result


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
            bytes(data),
            raw=False,
            use_list=True,
            strict_map_key=True,
            ext_hook=_ext_hook,
            object_hook=_openpi_hook,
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
