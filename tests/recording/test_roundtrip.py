"""Write -> read -> compare, for each session kind; determinism, atomicity, Foxglove interop."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from motiontrans.recording import SessionWriter, read_session, validate_file
from motiontrans.recording import schema as S

from .factories import BOARD, D, H, K, W, tiny_jpeg, write_calibration, write_human, write_robot


class _JsonDecoderFactory(McapDecoderFactory):
    def decoder_for(self, message_encoding, schema):  # type: ignore[no-untyped-def]
        if message_encoding == "json" and schema is not None and schema.encoding == "jsonschema":
            return lambda data: json.loads(data)
        return None


def _same_rotation(T_read: np.ndarray, T_written: np.ndarray) -> None:
    np.testing.assert_allclose(T_read, T_written, rtol=0, atol=1e-12)


def _check_common(session, written) -> None:
    assert session.meta == written.meta
    assert session.images.t_ns.tolist() == written.image_t
    assert session.images.t_ns.dtype == np.int64
    assert len(session.images) == len(written.images)
    for i, jpeg in enumerate(written.images):
        assert session.images.encoded(i) == jpeg
    assert session.calibration is not None
    assert session.calibration.t_ns == written.calib_t
    assert np.array_equal(session.calibration.K, K)
    assert np.array_equal(session.calibration.D, D)
    assert (session.calibration.width, session.calibration.height) == (W, H)
    assert session.calibration.distortion_model == "plumb_bob"
    assert np.array_equal(session.calibration.R, np.eye(3))
    assert np.array_equal(session.calibration.P, np.hstack([K, np.zeros((3, 1))]))
    assert [(e.t_ns, e.type, e.detail) for e in session.events] == written.events
    assert session.issues == ()


def _check_poses(stream, times, poses) -> None:
    assert stream.t_ns.tolist() == times
    poses = np.asarray(poses)
    assert np.array_equal(stream.position, poses[:, :3, 3])  # doubles survive exactly
    _same_rotation(stream.T, poses)
    assert np.all(stream.orientation_xyzw[:, 3] >= 0)  # canonical sign


def test_human_roundtrip(tmp_path: Path) -> None:
    written = write_human(tmp_path / "h.mcap")
    session = read_session(written.path)
    _check_common(session, written)
    assert session.kind == "human" and session.board is None
    _check_poses(session.head_pose, *written.poses["head"])
    assert session.head_pose.frame_id == S.FRAME_VR_WORLD
    assert sorted(session.hands) == ["left", "right"]
    for side, h in written.hands.items():
        stream = session.hands[side]
        assert stream.t_ns.tolist() == h["t"]
        assert np.array_equal(stream.positions, np.asarray(h["positions"]))
        assert np.array_equal(stream.orientations, np.asarray(h["orientations"]))
        assert stream.confidence.tolist() == h["confidence"]
        assert stream.tracked.tolist() == h["tracked"]
        assert stream.positions.shape == (6, 26, 3) and stream.orientations.shape == (6, 26, 4)
    # The dropout frame repeats the previous joints and is masked.
    right = session.hands["right"]
    assert not right.tracked[2] and np.array_equal(right.positions[2], right.positions[1])
    assert len(session.franka) == len(session.action) == len(session.anchor) == 0
    assert session.stats["messages_recovered"] == written.n_messages
    assert not session.abandoned


def test_human_right_hand_only(tmp_path: Path) -> None:
    written = write_human(tmp_path / "r.mcap", sides=("right",))
    session = read_session(written.path)
    assert list(session.hands) == ["right"]
    assert validate_file(written.path).ok


def test_robot_roundtrip(tmp_path: Path) -> None:
    written = write_robot(tmp_path / "r.mcap")
    session = read_session(written.path)
    _check_common(session, written)
    f = written.franka
    assert session.franka.t_ns.tolist() == f["t"]
    assert np.array_equal(session.franka.q, np.asarray(f["q"]))
    assert np.array_equal(session.franka.dq, np.asarray(f["dq"]))
    _check_poses(session.franka.ee, f["t"], f["T"])
    assert session.franka.ee.frame_id == S.FRAME_ROBOT_BASE
    assert session.inspire.t_ns.tolist() == written.inspire[0]
    assert np.array_equal(session.inspire.position, np.asarray(written.inspire[1]))
    a = written.action
    assert session.action.t_ns.tolist() == a["t"]
    assert np.array_equal(session.action.ee_position, np.asarray(a["T"])[:, :3, 3])
    _same_rotation(session.action.T, np.asarray(a["T"]))
    assert np.array_equal(session.action.hand_position, np.asarray(a["hand"]))
    _check_poses(session.extrinsic, *written.poses["extrinsic"])
    _same_rotation(session.T_base_camera, written.poses["extrinsic"][1][0])
    assert session.extrinsic.child_frame_id == S.FRAME_CAMERA
    assert len(session.head_pose) == 0 and session.hands == {}


def test_calibration_roundtrip(tmp_path: Path) -> None:
    written = write_calibration(tmp_path / "c.mcap")
    session = read_session(written.path)
    _check_common(session, written)
    assert session.board == BOARD
    _check_poses(session.head_pose, *written.poses["head"])
    _check_poses(session.anchor, *written.poses["anchor"])
    assert session.anchor.frame_id == S.FRAME_HEADSET
    _same_rotation(session.T_headset_anchor, written.poses["anchor"][1][0])


def test_images_decode_lazily_to_rgb(tmp_path: Path) -> None:
    written = write_human(tmp_path / "h.mcap", n=3)
    session = read_session(written.path)
    rgb = session.images.decode(1)
    assert rgb.shape == (H, W, 3) and rgb.dtype == np.uint8
    # tiny_jpeg puts green (OpenCV channel 1) on the left half: in RGB that is channel 1 too,
    # and blue (OpenCV channel 0, value 7) ends up in RGB channel 2.
    assert rgb[2, 2, 1] > 150 and rgb[2, W - 3, 1] < 60
    assert abs(int(rgb[2, W - 3, 2]) - 7) < 12
    session.close()


def test_deterministic_bytes(tmp_path: Path) -> None:
    for factory in (write_human, write_robot, write_calibration):
        a = factory(tmp_path / "a.mcap")
        b = factory(tmp_path / "b.mcap")
        assert a.path.read_bytes() == b.path.read_bytes(), factory.__name__


def test_atomic_on_exception(tmp_path: Path) -> None:
    from .factories import human_meta

    target = tmp_path / "sub" / "x.mcap"
    with pytest.raises(RuntimeError), SessionWriter(target, human_meta()) as w:
        w.write_image(0, tiny_jpeg(0))
        assert not target.exists()  # nothing final while writing
        raise RuntimeError("producer crashed")
    assert not target.exists()
    assert list(target.parent.iterdir()) == []  # no temporary left behind
    # A rejected write inside the block also leaves nothing.
    with pytest.raises(ValueError), SessionWriter(target, human_meta()) as w:
        w.write_head_pose(5, np.eye(4))
        w.write_head_pose(5, np.eye(4))
    assert list(target.parent.iterdir()) == []


def test_foxglove_schema_names_and_interop(tmp_path: Path) -> None:
    """Files open with the official mcap reader (CRCs checked) and decode with mcap-protobuf."""
    paths = [
        write_human(tmp_path / "h.mcap").path,
        write_robot(tmp_path / "r.mcap").path,
        write_calibration(tmp_path / "c.mcap").path,
    ]
    seen: dict[str, tuple[str, str, str]] = {}
    for path in paths:
        with open(path, "rb") as fh:
            reader = make_reader(
                fh, validate_crcs=True, decoder_factories=[DecoderFactory(), _JsonDecoderFactory()]
            )
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None
            for channel in summary.channels.values():
                schema = summary.schemas[channel.schema_id]
                seen[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
                if schema.encoding == "protobuf":
                    fds = FileDescriptorSet.FromString(schema.data)
                    assert f"foxglove/{schema.name.split('.')[1]}.proto" in [f.name for f in fds.file]
            n = 0
            for _schema, channel, message, decoded in reader.iter_decoded_messages():
                n += 1
                assert message.log_time == message.publish_time
                if channel.topic == S.TOPIC_IMAGE:
                    # decoded from the file's own FileDescriptorSet (a dynamic class)
                    assert decoded.DESCRIPTOR.full_name == "foxglove.CompressedImage"
                    assert decoded.format == "jpeg" and decoded.frame_id == "camera"
                    assert CompressedImage.FromString(decoded.SerializeToString()).data[:2] == b"\xff\xd8"
                if channel.message_encoding == "json":
                    jsonschema.validate(decoded, json.loads(_schema.data))
            assert n == summary.statistics.message_count
            names = [m.name for m in reader.iter_metadata()]
            assert names[0] == "session"
    assert seen == {
        spec.topic: (spec.schema_name, spec.schema_encoding, spec.message_encoding) for spec in S.TOPICS
    }
    protobuf_names = {v[0] for v in seen.values() if v[1] == "protobuf"}
    assert protobuf_names == {
        "foxglove.CompressedImage",
        "foxglove.CameraCalibration",
        "foxglove.PoseInFrame",
        "foxglove.PosesInFrame",
        "foxglove.FrameTransform",
    }
    assert {v[1:] for v in seen.values() if v[1] != "protobuf"} == {("jsonschema", "json")}


def test_truncated_file_is_recoverable_non_strict(tmp_path: Path) -> None:
    written = write_human(tmp_path / "h.mcap", n=30, chunk_size=2048)
    data = written.path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    session = read_session(cut, strict=False)
    assert session.issues[0].code == "truncated"
    assert 0 < len(session.images) < 30
    assert session.images.encoded(0) == written.images[0]
    with pytest.raises(Exception) as info:
        read_session(cut)
    assert getattr(info.value, "code", None) == "truncated"
