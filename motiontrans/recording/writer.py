"""``SessionWriter``: write one session as a format-1 MCAP file, atomically and deterministically.

- Chunked, zstd-compressed MCAP with chunk, data-section and summary CRCs and full indexes.
- Deterministic: no wall-clock time anywhere; schemas/channels are registered on first use in call
  order; metadata keys sorted; canonical JSON; deterministic protobuf serialization. The same
  calls give byte-identical files.
- Atomic: data go to a hidden temporary file in the target directory, which is fsynced and
  renamed onto ``path`` by :meth:`SessionWriter.close`; an exception inside ``with`` (or
  :meth:`SessionWriter.abort`) removes the temporary file and leaves no file at ``path``.
- Strict: non-monotonic timestamps (per topic), NaN/inf values, non-rigid poses, wrong shapes
  and invalid metadata raise ``ValueError`` at the call, so producers find their bugs early.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray, matrix_to_pos_quat
from motiontrans.recording import codec
from motiontrans.recording import schema as S
from motiontrans.recording.schema import ChArUcoBoard, SessionMeta

CHUNK_SIZE = 1024 * 1024  # bytes of uncompressed records per chunk
_MAX_T_NS = 2**63 - 1
_RIGID_TOL = 1e-6
_QUAT_NORM_TOL = 1e-3


def _check_t(t_ns: Any) -> int:
    if isinstance(t_ns, bool) or not isinstance(t_ns, int | np.integer):
        raise ValueError(f"timestamp must be an integer number of nanoseconds, got {t_ns!r}")
    t = int(t_ns)
    if not 0 <= t <= _MAX_T_NS:
        raise ValueError(f"timestamp {t} ns is outside 0..2**63-1")
    return t


def _finite(name: str, values: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not numeric ({exc})") from None
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return arr


def _rigid(name: str, T: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Check a 4x4 rigid transform; return (position, xyzw quaternion with w >= 0)."""
    T = _finite(name, T, (4, 4))
    R = T[:3, :3]
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=_RIGID_TOL, rtol=0.0):
        raise ValueError(f"{name}: last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    if not np.allclose(R.T @ R, np.eye(3), atol=_RIGID_TOL, rtol=0.0) or np.linalg.det(R) <= 0:
        raise ValueError(f"{name}: rotation part is not a proper rotation matrix")
    position, quat = matrix_to_pos_quat(T)
    if quat[3] < 0:
        quat = -quat
    return position, quat


def _unit_quats(name: str, quats: FloatArray) -> None:
    norms = np.linalg.norm(quats, axis=-1)
    if not np.all(np.abs(norms - 1.0) <= _QUAT_NORM_TOL):
        raise ValueError(
            f"{name}: quaternions must have unit norm (got norms {norms.min():.4g}..{norms.max():.4g})"
        )


class SessionWriter:
    """Writes one session file. Use as a context manager (or call :meth:`close`).

    ``path`` is the final file; it appears only when the writer is closed without error.
    """

    def __init__(
        self, path: str | os.PathLike[str], meta: SessionMeta, *, chunk_size: int = CHUNK_SIZE
    ) -> None:
        if not isinstance(meta, SessionMeta):
            raise ValueError(f"meta must be a SessionMeta, got {type(meta).__name__}")
        problems = meta.problems()
        if problems:
            raise ValueError(f"invalid session metadata: {'; '.join(problems)}")
        self.path = Path(path)
        self.meta = meta
        self._last_t: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._last_hand: dict[str, tuple[FloatArray, FloatArray]] = {}
        self._board_written = False
        self._closed = False
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent)
        self._tmp_path = Path(tmp)
        os.fchmod(fd, 0o644)  # mkstemp makes 0600; recordings are meant to be shared read-only
        self._file: IO[bytes] = os.fdopen(fd, "wb")
        try:
            self._mcap = McapWriter(
                self._file,
                chunk_size=chunk_size,
                compression=CompressionType.ZSTD,
                index_types=IndexType.ALL,
                enable_crcs=True,
                enable_data_crcs=True,
            )
            self._mcap.start(profile=S.MCAP_PROFILE, library=S.MCAP_LIBRARY)
            # Metadata first, so that a truncated file still says what it is.
            self._mcap.add_metadata(S.METADATA_SESSION, meta.to_record())
        except BaseException:
            self.abort()
            raise

    # -- context manager / lifecycle ------------------------------------------------------------
    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self) -> None:
        # A writer dropped without close() never becomes a file: remove its temporary.
        if getattr(self, "_closed", True) is False and hasattr(self, "_tmp_path"):
            self.abort()

    def close(self) -> Path:
        """Finish the MCAP (summary, footer), fsync and rename onto ``path``; returns ``path``."""
        if self._closed:
            return self.path
        try:
            self._mcap.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.replace(self._tmp_path, self.path)
        except BaseException:
            self.abort()
            raise
        self._closed = True
        with contextlib.suppress(OSError):  # directory fsync is best effort (not on every OS)
            dir_fd = os.open(self.path.parent, os.O_RDONLY)
            try:
                os.fsync(dir_fd)
            finally:
                os.close(dir_fd)
        return self.path

    def abort(self) -> None:
        """Discard everything written; no file appears at ``path``."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(OSError):
            self._file.close()
        with contextlib.suppress(FileNotFoundError):
            self._tmp_path.unlink()

    # -- low level --------------------------------------------------------------------------------
    def _channel(self, topic: str) -> int:
        channel_id = self._channel_ids.get(topic)
        if channel_id is None:
            spec = S.TOPICS_BY_NAME[topic]
            schema_id = self._schema_ids.get(spec.schema_name)
            if schema_id is None:
                encoding, data = codec.schema_data(spec.schema_name)
                schema_id = self._mcap.register_schema(spec.schema_name, encoding, data)
                self._schema_ids[spec.schema_name] = schema_id
            channel_id = self._mcap.register_channel(topic, spec.message_encoding, schema_id)
            self._channel_ids[topic] = channel_id
        return channel_id

    def _claim(self, topic: str, t_ns: Any) -> int:
        """Check the writer is open and ``t_ns`` is valid and strictly after the topic's last one."""
        if self._closed:
            raise ValueError(f"{self.path}: writer is closed")
        t = _check_t(t_ns)
        last = self._last_t.get(topic)
        if last is not None and t <= last:
            raise ValueError(f"{topic}: timestamp {t} ns is not after the previous one ({last} ns)")
        return t

    def _put(self, topic: str, t: int, data: bytes) -> None:
        channel_id = self._channel(topic)
        self._mcap.add_message(channel_id=channel_id, log_time=t, publish_time=t, data=data, sequence=0)
        self._last_t[topic] = t

    # -- common -------------------------------------------------------------------------------------
    def write_camera_calibration(
        self, t_ns: int, K: ArrayLike, D: ArrayLike, width: int, height: int
    ) -> None:
        """Intrinsics of the left camera: K (3x3), D (5 plumb_bob or 8 rational_polynomial), size px."""
        t = self._claim(S.TOPIC_CALIBRATION, t_ns)
        K = _finite("K", K, (3, 3))
        D = np.asarray(D, dtype=np.float64).reshape(-1)
        model = S.DISTORTION_MODELS.get(D.size)
        if model is None:
            raise ValueError(f"D must have 5 (plumb_bob) or 8 (rational_polynomial) values, got {D.size}")
        D = _finite("D", D, (D.size,))
        if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0 or K[2, 0] != 0:
            raise ValueError(f"K is not an upper-triangular pinhole matrix with fx, fy > 0: {K.tolist()}")
        for name, value in (("width", width), ("height", height)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value <= 0:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        self._put(
            S.TOPIC_CALIBRATION, t, codec.encode_camera_calibration(t, K, D, int(width), int(height), model)
        )

    def write_image(self, t_ns: int, jpeg_bytes: bytes) -> None:
        """One JPEG-compressed left image (the bytes are stored as they are, never re-encoded)."""
        t = self._claim(S.TOPIC_IMAGE, t_ns)
        if not isinstance(jpeg_bytes, bytes | bytearray | memoryview):
            raise ValueError(f"jpeg_bytes must be bytes, got {type(jpeg_bytes).__name__}")
        data = bytes(jpeg_bytes)
        if len(data) < 4 or data[:2] != b"\xff\xd8":
            raise ValueError("jpeg_bytes is not a JPEG (missing SOI marker FF D8)")
        self._put(S.TOPIC_IMAGE, t, codec.encode_compressed_image(t, data))

    def write_event(self, t_ns: int, type: str, detail: str = "") -> None:
        """A session event, e.g. ``recording_start``, ``recording_stop``, ``abandon``."""
        t = self._claim(S.TOPIC_EVENTS, t_ns)
        if not isinstance(type, str) or not type:
            raise ValueError(f"event type must be a non-empty string, got {type!r}")
        if not isinstance(detail, str):
            raise ValueError(f"event detail must be a string, got {detail!r}")
        self._put(S.TOPIC_EVENTS, t, codec.json_bytes({"type": type, "detail": detail}))

    # -- human / calibration ----------------------------------------------------------------------
    def write_head_pose(self, t_ns: int, T_world_headset: ArrayLike) -> None:
        """Headset pose in the VR world (frame ``vr_world``)."""
        t = self._claim(S.TOPIC_HEAD_POSE, t_ns)
        position, quat = _rigid("T_world_headset", T_world_headset)
        self._put(S.TOPIC_HEAD_POSE, t, codec.encode_pose_in_frame(t, S.FRAME_VR_WORLD, position, quat))

    def write_hand(
        self,
        t_ns: int,
        side: str,
        positions: ArrayLike | None,
        orientations_xyzw: ArrayLike | None,
        confidence: float,
        tracked: bool,
    ) -> None:
        """26 OpenXR joints of one hand in ``vr_world`` plus its tracking confidence.

        Both topics get a message at ``t_ns``. For a dropout (``tracked=False``) the joints may be
        passed as ``None``: the writer then repeats the side's last written joints (zeros with
        identity orientations if none yet); consumers must use the ``tracked`` flag, not the joints.
        """
        if side not in S.HAND_SIDES:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        joints_topic, conf_topic = S.hand_joints_topic(side), S.hand_confidence_topic(side)
        t = self._claim(joints_topic, t_ns)
        self._claim(conf_topic, t_ns)
        if not isinstance(tracked, bool | np.bool_):
            raise ValueError(f"tracked must be a bool, got {tracked!r}")
        if isinstance(confidence, bool) or not isinstance(confidence, int | float | np.floating | np.integer):
            raise ValueError(f"confidence must be a number, got {confidence!r}")
        confidence = float(confidence)
        if not (math.isfinite(confidence) and 0.0 <= confidence <= 1.0):
            raise ValueError(f"confidence must be in [0, 1], got {confidence!r}")
        n = S.NUM_HAND_JOINTS
        if positions is None or orientations_xyzw is None:
            if tracked:
                raise ValueError("positions and orientations are required when tracked is True")
            pos, quat = self._last_hand.get(side, (np.zeros((n, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))))
        else:
            pos = _finite(f"{side} hand positions", positions, (n, 3))
            quat = _finite(f"{side} hand orientations", orientations_xyzw, (n, 4))
            _unit_quats(f"{side} hand orientations", quat)
        self._put(joints_topic, t, codec.encode_poses_in_frame(t, S.FRAME_VR_WORLD, pos, quat))
        self._put(conf_topic, t, codec.json_bytes({"confidence": confidence, "tracked": bool(tracked)}))
        self._last_hand[side] = (pos, quat)

    def write_anchor(self, t_ns: int, T_headset_anchor: ArrayLike) -> None:
        """Calibration: the anchor block's pose in the headset's own frame (frame ``headset``)."""
        t = self._claim(S.TOPIC_ANCHOR, t_ns)
        position, quat = _rigid("T_headset_anchor", T_headset_anchor)
        self._put(S.TOPIC_ANCHOR, t, codec.encode_pose_in_frame(t, S.FRAME_HEADSET, position, quat))

    def write_board(self, board: ChArUcoBoard) -> None:
        """Calibration: the ChArUco board parameters (metadata record ``charuco_board``), once."""
        if self._closed:
            raise ValueError(f"{self.path}: writer is closed")
        if not isinstance(board, ChArUcoBoard):
            raise ValueError(f"board must be a ChArUcoBoard, got {type(board).__name__}")
        if self._board_written:
            raise ValueError("the charuco_board record is already written")
        problems = board.problems()
        if problems:
            raise ValueError(f"invalid ChArUco board: {'; '.join(problems)}")
        self._mcap.add_metadata(S.METADATA_BOARD, board.to_record())
        self._board_written = True

    # -- robot ----------------------------------------------------------------------------------------
    def write_franka_state(self, t_ns: int, q: ArrayLike, dq: ArrayLike, T_base_flange: ArrayLike) -> None:
        """Measured joint positions (7, rad), velocities (7, rad/s) and flange pose in ``robot_base``."""
        t = self._claim(S.TOPIC_FRANKA_JOINTS, t_ns)
        self._claim(S.TOPIC_FRANKA_EE, t_ns)
        q = _finite("q", q, (S.NUM_FRANKA_JOINTS,))
        dq = _finite("dq", dq, (S.NUM_FRANKA_JOINTS,))
        position, quat = _rigid("T_base_flange", T_base_flange)
        self._put(
            S.TOPIC_FRANKA_JOINTS, t, codec.json_bytes({"position": q.tolist(), "velocity": dq.tolist()})
        )
        self._put(S.TOPIC_FRANKA_EE, t, codec.encode_pose_in_frame(t, S.FRAME_ROBOT_BASE, position, quat))

    def write_hand_joints(self, t_ns: int, q_rad: ArrayLike) -> None:
        """Measured Inspire joints (6, rad) in hardware order (see ``schema.INSPIRE_JOINTS``)."""
        t = self._claim(S.TOPIC_INSPIRE, t_ns)
        q = _finite("q_rad", q_rad, (S.NUM_INSPIRE_JOINTS,))
        self._put(S.TOPIC_INSPIRE, t, codec.json_bytes({"position": q.tolist()}))

    def write_action(self, t_ns: int, T_base_flange_cmd: ArrayLike, hand_rad: ArrayLike) -> None:
        """Commanded flange pose in ``robot_base`` and commanded hand joints (6, rad)."""
        t = self._claim(S.TOPIC_ACTION, t_ns)
        position, quat = _rigid("T_base_flange_cmd", T_base_flange_cmd)
        hand = _finite("hand_rad", hand_rad, (S.NUM_INSPIRE_JOINTS,))
        payload = {
            "ee_position": position.tolist(),
            "ee_orientation_xyzw": quat.tolist(),
            "hand_position": hand.tolist(),
        }
        self._put(S.TOPIC_ACTION, t, codec.json_bytes(payload))

    def write_camera_extrinsic(self, t_ns: int, T_base_camera: ArrayLike) -> None:
        """Camera (optical frame) pose in the robot base, on ``/tf_static``; normally written once."""
        t = self._claim(S.TOPIC_TF_STATIC, t_ns)
        position, quat = _rigid("T_base_camera", T_base_camera)
        self._put(
            S.TOPIC_TF_STATIC,
            t,
            codec.encode_frame_transform(t, S.FRAME_ROBOT_BASE, S.FRAME_CAMERA, position, quat),
        )
