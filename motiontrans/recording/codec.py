"""Message payload encoding/decoding for the topics in :mod:`motiontrans.recording.schema`.

Pure functions with no checking of meaning (the writer checks what producers pass; the validator
checks what files hold), so that tests can also build deliberately bad files with them.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from google.protobuf.descriptor import FileDescriptor
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.timestamp_pb2 import Timestamp
from numpy.typing import ArrayLike

from motiontrans.recording import schema as S

PROTO_CLASSES: dict[str, Any] = {
    S.SCHEMA_COMPRESSED_IMAGE: CompressedImage,
    S.SCHEMA_CAMERA_CALIBRATION: CameraCalibration,
    S.SCHEMA_POSE_IN_FRAME: PoseInFrame,
    S.SCHEMA_POSES_IN_FRAME: PosesInFrame,
    S.SCHEMA_FRAME_TRANSFORM: FrameTransform,
}


def file_descriptor_set(message_class: Any) -> bytes:
    """Serialized FileDescriptorSet of a protobuf message class and its dependencies.

    Dependencies come first, in a fixed depth-first order, so that the bytes are deterministic.
    """
    fds = FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: FileDescriptor) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(fds.file.add())

    add(message_class.DESCRIPTOR.file)
    return fds.SerializeToString(deterministic=True)


def schema_data(schema_name: str) -> tuple[str, bytes]:
    """(schema encoding, schema bytes) for a schema name of the format."""
    if schema_name in S.JSON_SCHEMAS:
        return S.JSONSCHEMA, json_bytes(S.JSON_SCHEMAS[schema_name])
    return S.PROTOBUF, file_descriptor_set(PROTO_CLASSES[schema_name])


def json_bytes(obj: Any) -> bytes:
    """Canonical JSON (sorted keys, no spaces, no NaN); floats round-trip exactly."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)


def stamp_ns(ts: Timestamp) -> int:
    return int(ts.seconds) * 1_000_000_000 + int(ts.nanos)


def _floats(values: ArrayLike) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=np.float64).reshape(-1)]


def encode_pose_in_frame(t_ns: int, frame_id: str, position: ArrayLike, quat_xyzw: ArrayLike) -> bytes:
    p, q = _floats(position), _floats(quat_xyzw)
    msg = PoseInFrame(timestamp=_stamp(t_ns), frame_id=frame_id)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = p
    msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = q
    return msg.SerializeToString(deterministic=True)


def encode_poses_in_frame(t_ns: int, frame_id: str, positions: ArrayLike, quats_xyzw: ArrayLike) -> bytes:
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    quats = np.asarray(quats_xyzw, dtype=np.float64).reshape(-1, 4)
    msg = PosesInFrame(timestamp=_stamp(t_ns), frame_id=frame_id)
    for p, q in zip(positions.tolist(), quats.tolist(), strict=True):
        pose = msg.poses.add()
        pose.position.x, pose.position.y, pose.position.z = p
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
    return msg.SerializeToString(deterministic=True)


def encode_frame_transform(
    t_ns: int, parent: str, child: str, translation: ArrayLike, quat_xyzw: ArrayLike
) -> bytes:
    p, q = _floats(translation), _floats(quat_xyzw)
    msg = FrameTransform(timestamp=_stamp(t_ns), parent_frame_id=parent, child_frame_id=child)
    msg.translation.x, msg.translation.y, msg.translation.z = p
    msg.rotation.x, msg.rotation.y, msg.rotation.z, msg.rotation.w = q
    return msg.SerializeToString(deterministic=True)


def encode_compressed_image(
    t_ns: int, data: bytes, fmt: str = S.IMAGE_FORMAT, frame_id: str = S.FRAME_CAMERA
) -> bytes:
    msg = CompressedImage(timestamp=_stamp(t_ns), frame_id=frame_id, data=bytes(data), format=fmt)
    return msg.SerializeToString(deterministic=True)


def encode_camera_calibration(
    t_ns: int,
    K: ArrayLike,
    D: ArrayLike,
    width: int,
    height: int,
    distortion_model: str,
    frame_id: str = S.FRAME_CAMERA,
) -> bytes:
    K = np.asarray(K, dtype=np.float64).reshape(3, 3)
    P = np.zeros((3, 4))
    P[:, :3] = K
    msg = CameraCalibration(
        timestamp=_stamp(t_ns),
        frame_id=frame_id,
        width=int(width),
        height=int(height),
        distortion_model=distortion_model,
        D=_floats(D),
        K=_floats(K),
        R=_floats(np.eye(3)),
        P=_floats(P),
    )
    return msg.SerializeToString(deterministic=True)


def decode_proto(schema_name: str, data: bytes) -> Any:
    """Parse protobuf bytes into the schema's message class (raises on malformed data)."""
    msg = PROTO_CLASSES[schema_name]()
    msg.ParseFromString(data)
    return msg


def pose_arrays(pose: Any) -> tuple[list[float], list[float]]:
    p, o = pose.position, pose.orientation
    return [p.x, p.y, p.z], [o.x, o.y, o.z, o.w]
