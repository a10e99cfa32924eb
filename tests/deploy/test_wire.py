"""The wire codec: exact round trips of every allowed dtype, and one-line refusals of the rest."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from motiontrans.contract.wire import ALLOWED_DTYPES, MAX_DEPTH, NDARRAY_EXT, WireError, pack, unpack


@pytest.mark.parametrize("dtype", sorted(ALLOWED_DTYPES))
def test_arrays_round_trip_exactly(dtype: str) -> None:
    rng = np.random.default_rng(0)
    array = (rng.normal(0, 100, (3, 4, 5)) > 0 if dtype == "|b1" else rng.normal(0, 100, (3, 4, 5))).astype(
        dtype
    )
    back = unpack(pack({"a": array}))["a"]
    assert back.dtype == array.dtype and back.shape == array.shape
    assert back.tobytes() == array.tobytes()
    assert back.flags.writeable and back.flags.c_contiguous


def test_special_arrays_and_plain_values_round_trip() -> None:
    rng = np.random.default_rng(1)
    message = {
        "empty": np.zeros((0, 3)),
        "scalar": np.array(2.5),
        "strided": rng.normal(size=(6, 6))[::2, 1::3],  # not contiguous: sent as C order
        "big_endian": np.arange(4, dtype=">i4"),
        "nan": np.array([np.nan, np.inf, -0.0]),
        "plain": [1, -2, 3.5, "x", b"\x00\xff", None, True, {"k": [np.int64(7), np.float32(0.5)]}],
    }
    back = unpack(pack(message))
    assert back["empty"].shape == (0, 3)
    assert back["scalar"].shape == () and back["scalar"] == 2.5
    assert np.array_equal(back["strided"], message["strided"])
    assert back["big_endian"].dtype == np.dtype("<i4") and back["big_endian"].tolist() == [0, 1, 2, 3]
    assert back["nan"].tobytes() == message["nan"].tobytes()
    assert back["plain"] == [1, -2, 3.5, "x", b"\x00\xff", None, True, {"k": [7, 0.5]}]


def test_pack_is_deterministic() -> None:
    message = {"b": np.arange(5.0), "a": "x"}
    assert pack(message) == pack(message)


@pytest.mark.parametrize(
    "value, code",
    [
        (np.array(["a", "b"]), "wire.dtype"),
        (np.array([object()], dtype=object), "wire.dtype"),
        (np.zeros(2, dtype=np.complex128), "wire.dtype"),
        ({1, 2}, "wire.type"),
        (object(), "wire.type"),
    ],
)
def test_unsendable_values_are_refused(value: object, code: str) -> None:
    with pytest.raises(WireError) as info:
        pack({"v": value})
    assert info.value.code == code


def _ext(payload: object, code: int = NDARRAY_EXT) -> bytes:
    inner = payload if isinstance(payload, bytes) else msgpack.packb(payload, use_bin_type=True)
    return msgpack.packb({"a": msgpack.ExtType(code, inner)}, use_bin_type=True)


@pytest.mark.parametrize(
    "data, code",
    [
        (b"\xc1", "wire.malformed"),  # never-used msgpack byte
        (b"\x92\x01", "wire.malformed"),  # truncated array
        (msgpack.packb(1) + b"\x00", "wire.malformed"),  # extra bytes
        (msgpack.packb({1: 2}), "wire.malformed"),  # non-string map key
        (b"\x91" * (MAX_DEPTH + 5) + b"\x00", "wire.malformed"),  # too deep
        (_ext(b"", code=7), "wire.ext"),
        (_ext(b"\xc1"), "wire.array"),
        (_ext(["<f8", [2]]), "wire.array"),
        (_ext(["|O", [1], b"\x00" * 8]), "wire.dtype"),
        (_ext(["<f8", [-1], b""]), "wire.shape"),
        (_ext(["<f8", [3], b"\x00" * 8]), "wire.shape"),
        (_ext(["<f8", [1] * 9, b"\x00" * 8]), "wire.shape"),
        (_ext(["<f8", [True], b"\x00" * 8]), "wire.shape"),
        (_ext(["<f8", [1], "text"]), "wire.array"),
    ],
)
def test_bad_bytes_are_one_line_errors(data: bytes, code: str) -> None:
    with pytest.raises(WireError) as info:
        unpack(data)
    assert info.value.code == code
    assert "\n" not in str(info.value)


def test_size_limit_on_both_sides() -> None:
    big = {"a": np.zeros(2000, dtype=np.uint8)}
    with pytest.raises(WireError, match="exceeds the limit of 1000"):
        pack(big, max_bytes=1000)
    data = pack(big)
    with pytest.raises(WireError) as info:
        unpack(data, max_bytes=len(data) - 1)
    assert info.value.code == "wire.too_large"
    assert unpack(data, max_bytes=len(data))["a"].shape == (2000,)
