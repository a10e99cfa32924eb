"""openpi's array maps through the wire codec (encoded and decoded by ``openpi_client``'s own
``msgpack_numpy``), held to the extension's checks, and the dialect's observation keys."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from openpi_client import msgpack_numpy

from motiontrans.contract.openpi import (
    chunk_to_openpi,
    error_text,
    is_openpi_request,
    observation_from_openpi,
    sniff_openpi,
)
from motiontrans.contract.poses import state_from_pose
from motiontrans.contract.protocol import ObservationSpec, ProtocolError
from motiontrans.contract.types import ActionChunk
from motiontrans.contract.wire import ALLOWED_DTYPES, MAX_DEPTH, WireError, pack, unpack

SPEC = ObservationSpec(proprio_horizon=2, image_history=1, tasks=("pick_cup",), embodiments=("robot",))


@pytest.mark.parametrize("dtype", sorted(ALLOWED_DTYPES))
def test_openpi_arrays_round_trip_exactly_both_ways(dtype: str) -> None:
    rng = np.random.default_rng(0)
    values = rng.normal(0, 100, (3, 4, 5))
    array = (values > 0 if dtype == "|b1" else values).astype(dtype)
    ours = unpack(msgpack_numpy.packb({"a": array}))["a"]
    theirs = msgpack_numpy.unpackb(pack({"a": array}, arrays="openpi"))["a"]
    for back in (ours, theirs):
        assert back.dtype == array.dtype and back.shape == array.shape
        assert back.tobytes() == array.tobytes()
    assert ours.flags.writeable  # ours is a copy, as from the extension


def test_openpi_scalars_decode_to_numpy_scalars() -> None:
    values = [np.float32(0.5), np.int64(-3), np.bool_(True), np.uint8(255), np.float16(-0.0)]
    back = unpack(msgpack_numpy.packb({"s": [*values, np.float64(2.5)]}))["s"]
    assert [(type(v), v.tobytes()) for v in back[:-1]] == [(type(v), v.tobytes()) for v in values]
    # np.float64 is a Python float: msgpack writes it as a float, never as a scalar map
    assert type(back[-1]) is float and back[-1] == 2.5


def test_pack_openpi_writes_no_extension() -> None:
    data = pack({"a": np.arange(3.0), "n": np.int32(4)}, arrays="openpi")
    raw = msgpack.unpackb(data, raw=False)  # no ext_hook: an extension would come back as ExtType
    assert raw == {
        "a": {b"__ndarray__": True, b"data": np.arange(3.0).tobytes(), b"dtype": "<f8", b"shape": [3]},
        "n": 4,
    }


def _map(**fields: object) -> dict[bytes, object]:
    return {key.encode(): value for key, value in fields.items()}


def _nd(**override: object) -> dict[bytes, object]:
    base = {"__ndarray__": True, "data": b"\x00" * 8, "dtype": "<f8", "shape": [1]}
    return _map(**{**base, **override})


@pytest.mark.parametrize(
    "value, code",
    [
        (_nd(dtype="|O"), "wire.dtype"),
        (_nd(dtype="<U1", data=b"\x00" * 4), "wire.dtype"),
        (_nd(dtype=">f8"), "wire.dtype"),  # the allow-list names little-endian types only
        (_nd(dtype=b"<f8"), "wire.dtype"),
        (_nd(shape=[2]), "wire.shape"),
        (_nd(shape=[-1]), "wire.shape"),
        (_nd(shape=[1] * 9), "wire.shape"),
        (_nd(shape=[True]), "wire.shape"),
        (_nd(shape=3), "wire.shape"),
        (_nd(data="text"), "wire.array"),
        (_nd(__ndarray__=False), "wire.array"),
        ({**_nd(), b"extra": 1}, "wire.array"),
        (_map(__ndarray__=True, data=b""), "wire.array"),
        (_map(__npgeneric__=True, data=300, dtype="|u1"), "wire.array"),
        (_map(__npgeneric__=True, data=True, dtype="<i8"), "wire.array"),
        (_map(__npgeneric__=True, data=1, dtype="|b1"), "wire.array"),
        (_map(__npgeneric__=True, data=1.5, dtype="<i4"), "wire.array"),
        (_map(__npgeneric__=True, data="x", dtype="<U1"), "wire.dtype"),
        (_map(__npgeneric__=True, data=1, dtype="<i8", extra=0), "wire.array"),
    ],
)
def test_openpi_maps_pass_the_extensions_checks(value: object, code: str) -> None:
    with pytest.raises(WireError) as info:
        unpack(msgpack.packb({"a": value}, use_bin_type=True))
    assert info.value.code == code
    assert "\n" not in str(info.value)


def test_openpi_maps_count_toward_the_depth_and_size_limits() -> None:
    deep: object = msgpack_numpy.pack_array(np.zeros(1))
    for _ in range(MAX_DEPTH + 2):
        deep = [deep]
    with pytest.raises(WireError, match="deeper than"):
        unpack(msgpack.packb(deep, use_bin_type=True))
    data = msgpack_numpy.packb({"a": np.zeros(2000, np.uint8)})
    with pytest.raises(WireError) as info:
        unpack(data, max_bytes=len(data) - 1)
    assert info.value.code == "wire.too_large"


def test_a_str_keyed_marker_is_plain_data() -> None:
    """Only openpi's bytes keys mark an array; a str key ``__ndarray__`` is the sender's data."""
    assert unpack(msgpack.packb({"a": {"__ndarray__": True}}, use_bin_type=True)) == {
        "a": {"__ndarray__": True}
    }


@pytest.mark.parametrize(
    "message, expected",
    [({"prompt": "x"}, True), ({}, True), ({"type": "infer", "id": 1}, False), ([1], False), (None, False)],
)
def test_is_openpi_request(message: object, expected: bool) -> None:
    assert is_openpi_request(message) is expected
    assert sniff_openpi(msgpack.packb(message)) is expected


@pytest.mark.parametrize("data", [b"", b"\xc1", b"\x82\xa1a", b"\x81\xa4type"])
def test_sniff_says_no_to_what_is_no_map(data: bytes) -> None:
    assert sniff_openpi(data) is False


def _request(**change: object) -> dict[str, object]:
    poses = np.tile(np.eye(4), (2, 1, 1))
    base: dict[str, object] = {
        "observation/image": np.zeros((8, 8, 3), np.uint8),
        "observation/wrist_poses": poses,
        "observation/hand_joints": np.zeros((2, 6)),
        "prompt": "pick_cup",
    }
    return {k: v for k, v in {**base, **change}.items() if v is not None}


def test_observation_keys_map_onto_the_observation() -> None:
    state = state_from_pose(np.tile(np.eye(4), (2, 1, 1)), np.full((2, 6), 0.25))
    state[:, :3] = [[0.1, 0.0, 0.5], [0.2, 0.0, 0.5]]
    obs = observation_from_openpi(
        _request(**{"observation/wrist_poses": None, "observation/hand_joints": None, "state": state}), SPEC
    )
    assert obs.task == "pick_cup" and obs.embodiment == "robot" and obs.image.shape == (8, 8, 3)
    assert np.array_equal(obs.wrist_poses[:, :3, 3], state[:, :3])
    assert np.array_equal(obs.wrist_poses[:, :3, :3], np.tile(np.eye(3), (2, 1, 1)))
    assert np.array_equal(obs.hand_joints, np.full((2, 6), 0.25))


@pytest.mark.parametrize(
    "change, code, problem",
    [
        ({"observation/state": np.zeros((2, 15))}, "request.field", "send state or wrist_poses"),
        (
            {"observation/wrist_poses": None, "observation/hand_joints": None, "state": np.zeros((2, 15))},
            "request.value",
            "state: the rot6d rows do not span a rotation",
        ),
        (
            {"observation/wrist_poses": None, "observation/hand_joints": None, "state": np.zeros((15,))},
            "request.shape",
            "state: expected shape [2, 15], got [15]",
        ),
        (
            {
                "observation/wrist_poses": None,
                "observation/hand_joints": None,
                "state": np.zeros((2, 15), "<i4"),
            },
            "request.type",
            "state must be an array of floats",
        ),
        (
            {"image": np.zeros((8, 8, 3), np.uint8)},
            "request.field",
            "'observation/image' and 'image' are one",
        ),
        (
            {"observation/wrist_image": 0, "joint_position": 0},
            "request.field",
            "joint_position, observation/wr",
        ),
        ({"prompt": None}, "request.field", "missing field 'task'"),
        ({"prompt": "Pick up the cup"}, "request.value", "unknown task 'Pick up the cup'"),
    ],
)
def test_bad_observations_name_the_key(change: dict[str, object], code: str, problem: str) -> None:
    with pytest.raises(ProtocolError) as info:
        observation_from_openpi(_request(**change), SPEC)
    assert info.value.code == code and problem in info.value.problem


def test_a_bytes_key_is_unknown() -> None:
    with pytest.raises(ProtocolError, match=r"unknown key\(s\) b'prompt'"):
        observation_from_openpi({**_request(), b"prompt": "pick_cup"}, SPEC)


def test_the_reply_and_the_error_text() -> None:
    chunk = ActionChunk(wrist_poses=np.zeros((3, 4, 4)), hand_joints=np.ones((3, 6)), states=np.ones((3, 15)))
    reply = msgpack_numpy.unpackb(pack(chunk_to_openpi(chunk, {"infer_ms": 2}), arrays="openpi"))
    assert sorted(reply) == ["actions", "hand_joints", "server_timing", "wrist_poses"]
    assert reply["actions"].shape == (3, 15) and reply["server_timing"] == {"infer_ms": 2.0}
    assert error_text("request.value", "unknown\n task  'x'") == "request.value: unknown task 'x'"
