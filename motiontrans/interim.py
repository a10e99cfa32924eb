"""Per-session intermediate artifacts (format version 1), declared once.

Layout under a stage's output directory, one folder per session::

    ingest/<session_id>/
        frames.parquet      camera-frame timeline: one row per kept camera frame (INGEST_* columns)
        images.parquet      the kept frames' encoded JPEG bytes (frame_index, t_ns, image_index, jpeg)
        facts.json          session facts: counts of every drop and repair, trim, sync skew, ...
    retarget/<session_id>/
        trajectory.parquet  robot-format trajectory on the same timeline (TRAJECTORY_* columns)
        facts.json          retargeting facts: residuals, unreachable share, ...

Timeline: ``frame_index`` counts the kept camera frames of one episode from 0; ``t_ns`` is the
device timestamp of that camera frame (nanoseconds). One session is one episode.

Wrist pose convention for the policy: the **robot hand base** frame expressed in the **camera**
frame (OpenCV optical), as position (m) and quaternion xyzw. Hand joints are the 6 Inspire joints
in the canonical order ``HAND_JOINT_ORDER`` in radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from motiontrans.contract.types import HAND_JOINT_ORDER as HAND_JOINT_ORDER  # the canonical order

INTERIM_FORMAT_VERSION = 1


FRAMES_FILE = "frames.parquet"
IMAGES_FILE = "images.parquet"
FACTS_FILE = "facts.json"
TRAJECTORY_FILE = "trajectory.parquet"


def _f64(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


_TIMELINE = [
    pa.field("frame_index", pa.int32(), nullable=False),  # kept camera frames, from 0
    pa.field("t_ns", pa.int64(), nullable=False),  # camera timestamp (device clock)
    pa.field("image_index", pa.int32(), nullable=False),  # index into the raw image stream
]

# Human session on the camera timeline; every pose stays in the VR world frame (retarget moves it
# into the camera frame through the calibration). Flattened row-major: joints x (xyz | xyzw).
HUMAN_FRAMES_SCHEMA = pa.schema(
    [
        *_TIMELINE,
        pa.field("head_position", _f64(3), nullable=False),  # T_world_headset, VR world
        pa.field("head_quat_xyzw", _f64(4), nullable=False),
        pa.field("hand_positions", _f64(26 * 3), nullable=False),  # right hand, OpenXR order
        pa.field("hand_quats_xyzw", _f64(26 * 4), nullable=False),
        pa.field("hand_confidence", pa.float64(), nullable=False),
        pa.field("hand_repaired", pa.bool_(), nullable=False),  # inside an interpolated dropout
    ],
    metadata={"interim_format_version": str(INTERIM_FORMAT_VERSION), "session_kind": "human"},
)

# Robot session on the camera timeline, in the robot base frame (the extrinsic is in facts.json).
ROBOT_FRAMES_SCHEMA = pa.schema(
    [
        *_TIMELINE,
        pa.field("franka_q", _f64(7), nullable=False),
        pa.field("flange_position", _f64(3), nullable=False),  # T_base_flange
        pa.field("flange_quat_xyzw", _f64(4), nullable=False),
        pa.field("hand_joints", _f64(6), nullable=False),  # HAND_JOINT_ORDER, hardware rad (as recorded)
        pa.field("action_flange_position", _f64(3), nullable=False),  # commanded T_base_flange
        pa.field("action_flange_quat_xyzw", _f64(4), nullable=False),
        pa.field("action_hand_joints", _f64(6), nullable=False),  # hardware rad (as recorded)
    ],
    metadata={"interim_format_version": str(INTERIM_FORMAT_VERSION), "session_kind": "robot"},
)

# Keys every ingest facts.json carries (more are allowed).
INGEST_FACT_KEYS: tuple[str, ...] = (
    "interim_format_version",
    "session_id",
    "session_kind",  # "human" | "robot"
    "task_name",
    "task_prompt",
    "scene",
    "source_file",
    "source_sha256",
    "image_width",
    "image_height",
    "camera_fps",
    "camera_K",  # 3x3 row-major nested list
    "n_frames",  # kept camera frames (0 when dropped)
    "status",  # "ok" | "dropped" | "rejected"
    "reason",  # why dropped/rejected, "" when ok
    "counts",  # every drop and repair, counted
    "calibration_session_id",  # human sessions; "" for robot
    "T_base_camera",  # robot sessions: camera pose in the robot base frame (4x4); null for human
)

# Encoded camera frames kept by ingest (bytes untouched: no re-encoding).
IMAGES_SCHEMA = pa.schema(
    [
        pa.field("frame_index", pa.int32(), nullable=False),
        pa.field("t_ns", pa.int64(), nullable=False),
        pa.field("image_index", pa.int32(), nullable=False),  # the raw camera frame number
        pa.field("jpeg", pa.binary(), nullable=False),
    ],
    metadata={"interim_format_version": str(INTERIM_FORMAT_VERSION)},
)

# Retargeted, robot-format trajectory: what the shards stage consumes, for both embodiments.
TRAJECTORY_SCHEMA = pa.schema(
    [
        pa.field("frame_index", pa.int32(), nullable=False),
        pa.field("t_ns", pa.int64(), nullable=False),
        pa.field("wrist_position", _f64(3), nullable=False),  # hand base in camera frame, m
        pa.field("wrist_quat_xyzw", _f64(4), nullable=False),
        pa.field("hand_joints", _f64(6), nullable=False),  # HAND_JOINT_ORDER, rad
        pa.field("retarget_residual", pa.float64(), nullable=False),  # 0 for robot sessions
        pa.field("reachable", pa.bool_(), nullable=False),  # Franka IK reached this wrist pose
    ],
    metadata={"interim_format_version": str(INTERIM_FORMAT_VERSION)},
)


@dataclass(frozen=True)
class SessionDirs:
    """Paths of one session's intermediate artifacts."""

    root: Path

    @property
    def frames(self) -> Path:
        return self.root / FRAMES_FILE

    @property
    def images(self) -> Path:
        return self.root / IMAGES_FILE

    @property
    def trajectory(self) -> Path:
        return self.root / TRAJECTORY_FILE

    @property
    def facts(self) -> Path:
        return self.root / FACTS_FILE
