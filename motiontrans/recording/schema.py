"""Raw recording format, version 1: the single declaration of topics, schemas, frames and metadata.

One MCAP file holds one session (human demonstration, robot teleoperation or VR -> camera
calibration). The writer, the reader, the validator and ``docs/recording-format.md`` all take the
format from this module, so that a change here is a change of the format (and of
``FORMAT_VERSION``).

Units: metres, radians, seconds for rates, integer nanoseconds of the recording device's clock for
timestamps. Quaternions are ``xyzw``. ``T_a_b`` maps frame-b points into frame a.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from enum import StrEnum
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.contract.types import FloatArray

FORMAT_VERSION: Final = "1"

# Written into the MCAP header; fixed (no library versions) so that files are byte-identical
# across installations that compress identically.
MCAP_LIBRARY: Final = "motiontrans-recording/1"
MCAP_PROFILE: Final = ""


class SessionKind(StrEnum):
    HUMAN = "human"
    ROBOT = "robot"
    CALIBRATION = "calibration"


SESSION_KINDS: Final = tuple(k.value for k in SessionKind)

# ---------------------------------------------------------------------------------------------
# Frames
# ---------------------------------------------------------------------------------------------
FRAME_VR_WORLD: Final = "vr_world"  # headset tracking world: right-handed, metres
FRAME_HEADSET: Final = "headset"  # the headset's own frame (moves with the head)
FRAME_CAMERA: Final = "camera"  # ZED left optical frame, OpenCV: x right, y down, z forward
FRAME_ROBOT_BASE: Final = "robot_base"  # Franka base (link0) frame
FRAME_BOARD: Final = "board"  # ChArUco board frame (origin at the board's first corner)

FRAMES: Final = {
    FRAME_VR_WORLD: "Headset tracking world (Unity left-handed data converted to right-handed), metres.",
    FRAME_HEADSET: "The headset's own frame, moving with the head; the ZED is rigidly mounted on it.",
    FRAME_CAMERA: "ZED left camera optical frame, OpenCV convention: x right, y down, z forward.",
    FRAME_ROBOT_BASE: "Franka Panda base frame (link0), z up.",
    FRAME_BOARD: "ChArUco board frame as OpenCV defines it: origin at a board corner, x right and y down "
    "the printed image, z into the board.",
}

# ---------------------------------------------------------------------------------------------
# Joint orders
# ---------------------------------------------------------------------------------------------
HAND_SIDES: Final = ("left", "right")

# OpenXR XR_EXT_hand_tracking joint order (26 joints), also Unity XR Hands' order.
OPENXR_HAND_JOINTS: Final = (
    "palm",
    "wrist",
    "thumb_metacarpal",
    "thumb_proximal",
    "thumb_distal",
    "thumb_tip",
    "index_metacarpal",
    "index_proximal",
    "index_intermediate",
    "index_distal",
    "index_tip",
    "middle_metacarpal",
    "middle_proximal",
    "middle_intermediate",
    "middle_distal",
    "middle_tip",
    "ring_metacarpal",
    "ring_proximal",
    "ring_intermediate",
    "ring_distal",
    "ring_tip",
    "little_metacarpal",
    "little_proximal",
    "little_intermediate",
    "little_distal",
    "little_tip",
)
NUM_HAND_JOINTS: Final = len(OPENXR_HAND_JOINTS)  # 26

FRANKA_JOINTS: Final = tuple(f"panda_joint{i}" for i in range(1, 8))
NUM_FRANKA_JOINTS: Final = 7

# Inspire RH56 hardware (servo) order.
INSPIRE_JOINTS: Final = ("pinky", "ring", "middle", "index", "thumb_bend", "thumb_rotation")
NUM_INSPIRE_JOINTS: Final = 6

# Servo units: 0..1000, linear in radians. 1000 is the OPEN end of every joint (fingers straight,
# thumb unbent, thumb rotated out), 0 the closed end. Radians at servo 1000 / at servo 0:
INSPIRE_SERVO_MAX: Final = 1000.0
INSPIRE_RAD_AT_SERVO_MAX: Final = np.array([0.3377, 0.3377, 0.3377, 0.3377, 0.0, 0.3367])
INSPIRE_RAD_AT_SERVO_ZERO: Final = np.array([1.6467, 1.6467, 1.6467, 1.6467, 0.4712, 1.4990])


def inspire_servo_to_rad(servo: ArrayLike) -> FloatArray:
    """Inspire servo units (..., 6) in hardware order -> joint angles in radians.

    ``rad = rad_at_0 * (1 - servo / 1000) + rad_at_1000 * servo / 1000`` (this form hits both
    end values exactly); values outside 0..1000 are extrapolated (not clipped) so that the
    conversion stays invertible.
    """
    servo = np.asarray(servo, dtype=np.float64)
    if servo.shape[-1:] != (NUM_INSPIRE_JOINTS,):
        raise ValueError(f"expected (..., 6) servo values, got shape {servo.shape}")
    frac = servo / INSPIRE_SERVO_MAX
    return INSPIRE_RAD_AT_SERVO_ZERO * (1.0 - frac) + INSPIRE_RAD_AT_SERVO_MAX * frac


def inspire_rad_to_servo(rad: ArrayLike, *, round_to_int: bool = False, clip: bool = False) -> FloatArray:
    """Joint angles (..., 6) in radians, hardware order -> Inspire servo units (exact inverse).

    ``round_to_int`` rounds to the integer units the hardware accepts; ``clip`` limits to 0..1000.
    """
    rad = np.asarray(rad, dtype=np.float64)
    if rad.shape[-1:] != (NUM_INSPIRE_JOINTS,):
        raise ValueError(f"expected (..., 6) joint angles, got shape {rad.shape}")
    servo = (rad - INSPIRE_RAD_AT_SERVO_ZERO) / (INSPIRE_RAD_AT_SERVO_MAX - INSPIRE_RAD_AT_SERVO_ZERO)
    servo = servo * INSPIRE_SERVO_MAX
    if clip:
        servo = np.clip(servo, 0.0, INSPIRE_SERVO_MAX)
    if round_to_int:
        servo = np.rint(servo)
    return servo


# ---------------------------------------------------------------------------------------------
# Schemas and topics
# ---------------------------------------------------------------------------------------------
PROTOBUF: Final = "protobuf"
JSON: Final = "json"
JSONSCHEMA: Final = "jsonschema"

# Foxglove well-known schemas (recognised by Foxglove only under exactly these names).
SCHEMA_COMPRESSED_IMAGE: Final = "foxglove.CompressedImage"
SCHEMA_CAMERA_CALIBRATION: Final = "foxglove.CameraCalibration"
SCHEMA_POSE_IN_FRAME: Final = "foxglove.PoseInFrame"
SCHEMA_POSES_IN_FRAME: Final = "foxglove.PosesInFrame"
SCHEMA_FRAME_TRANSFORM: Final = "foxglove.FrameTransform"

FOXGLOVE_SCHEMAS: Final = (
    SCHEMA_COMPRESSED_IMAGE,
    SCHEMA_CAMERA_CALIBRATION,
    SCHEMA_POSE_IN_FRAME,
    SCHEMA_POSES_IN_FRAME,
    SCHEMA_FRAME_TRANSFORM,
)

# Project JSON schemas (message encoding "json", schema encoding "jsonschema").
SCHEMA_EVENT: Final = "motiontrans.Event"
SCHEMA_HAND_CONFIDENCE: Final = "motiontrans.HandConfidence"
SCHEMA_FRANKA_JOINT_STATE: Final = "motiontrans.FrankaJointState"
SCHEMA_INSPIRE_JOINTS: Final = "motiontrans.InspireJoints"
SCHEMA_ACTION: Final = "motiontrans.Action"


def _number_array(n: int, description: str) -> dict[str, Any]:
    return {
        "type": "array",
        "items": {"type": "number"},
        "minItems": n,
        "maxItems": n,
        "description": description,
    }


JSON_SCHEMAS: Final[dict[str, dict[str, Any]]] = {
    SCHEMA_EVENT: {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_EVENT,
        "description": "A session event: recording_start, recording_stop, abandon or another string.",
        "type": "object",
        "properties": {
            "type": {
                "type": "string",
                "minLength": 1,
                "description": "recording_start, recording_stop, abandon or another non-empty string",
            },
            "detail": {"type": "string", "description": "free text, may be empty"},
        },
        "required": ["type", "detail"],
        "additionalProperties": False,
    },
    SCHEMA_HAND_CONFIDENCE: {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_HAND_CONFIDENCE,
        "description": "Headset hand-tracking confidence for one hand at one instant.",
        "type": "object",
        "properties": {
            "confidence": {
                "type": "number",
                "minimum": 0.0,
                "maximum": 1.0,
                "description": "headset tracking confidence",
            },
            "tracked": {
                "type": "boolean",
                "description": "false on a dropout: the joints are then not measurements",
            },
        },
        "required": ["confidence", "tracked"],
        "additionalProperties": False,
    },
    SCHEMA_FRANKA_JOINT_STATE: {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_FRANKA_JOINT_STATE,
        "description": "Measured Franka joint state, joints panda_joint1..7.",
        "type": "object",
        "properties": {
            "position": _number_array(NUM_FRANKA_JOINTS, "joint positions, rad"),
            "velocity": _number_array(NUM_FRANKA_JOINTS, "joint velocities, rad/s"),
        },
        "required": ["position", "velocity"],
        "additionalProperties": False,
    },
    SCHEMA_INSPIRE_JOINTS: {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_INSPIRE_JOINTS,
        "description": "Measured Inspire hand joints, rad, order " + ", ".join(INSPIRE_JOINTS) + ".",
        "type": "object",
        "properties": {"position": _number_array(NUM_INSPIRE_JOINTS, "joint angles, rad")},
        "required": ["position"],
        "additionalProperties": False,
    },
    SCHEMA_ACTION: {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_ACTION,
        "description": "Commanded action: flange pose in robot_base, Inspire joints (rad, hardware order).",
        "type": "object",
        "properties": {
            "ee_position": _number_array(3, "commanded flange position in robot_base, m"),
            "ee_orientation_xyzw": _number_array(4, "commanded flange orientation in robot_base, xyzw"),
            "hand_position": _number_array(NUM_INSPIRE_JOINTS, "commanded hand joints, rad"),
        },
        "required": ["ee_position", "ee_orientation_xyzw", "hand_position"],
        "additionalProperties": False,
    },
}


@dataclass(frozen=True)
class TopicSpec:
    """One channel of the format."""

    topic: str
    schema_name: str
    description: str
    frame_id: str = ""  # frame the payload is expressed in ("" = none)
    kinds: tuple[str, ...] = SESSION_KINDS  # session kinds that may carry it
    required_for: tuple[str, ...] = ()  # session kinds that must carry at least one message

    @property
    def message_encoding(self) -> str:
        return JSON if self.schema_name in JSON_SCHEMAS else PROTOBUF

    @property
    def schema_encoding(self) -> str:
        return JSONSCHEMA if self.schema_name in JSON_SCHEMAS else PROTOBUF


TOPIC_IMAGE: Final = "/camera/image"
TOPIC_CALIBRATION: Final = "/camera/calibration"
TOPIC_EVENTS: Final = "/events"
TOPIC_HEAD_POSE: Final = "/head/pose"
TOPIC_FRANKA_JOINTS: Final = "/franka/joint_states"
TOPIC_FRANKA_EE: Final = "/franka/ee_pose"
TOPIC_INSPIRE: Final = "/inspire/joints"
TOPIC_ACTION: Final = "/action"
TOPIC_TF_STATIC: Final = "/tf_static"
TOPIC_ANCHOR: Final = "/vr/anchor"


def hand_joints_topic(side: str) -> str:
    return f"/hand/{side}/joints"


def hand_confidence_topic(side: str) -> str:
    return f"/hand/{side}/confidence"


_H, _R, _C = SessionKind.HUMAN.value, SessionKind.ROBOT.value, SessionKind.CALIBRATION.value

TOPICS: Final[tuple[TopicSpec, ...]] = (
    TopicSpec(
        TOPIC_IMAGE,
        SCHEMA_COMPRESSED_IMAGE,
        'ZED left image, JPEG (format "jpeg").',
        FRAME_CAMERA,
        required_for=(_H, _R, _C),
    ),
    TopicSpec(
        TOPIC_CALIBRATION,
        SCHEMA_CAMERA_CALIBRATION,
        "ZED left intrinsics (K, D plumb_bob, R = I, P = [K|0]); at least once.",
        FRAME_CAMERA,
        required_for=(_H, _R, _C),
    ),
    TopicSpec(TOPIC_EVENTS, SCHEMA_EVENT, "Session events {type, detail}."),
    TopicSpec(
        TOPIC_HEAD_POSE,
        SCHEMA_POSE_IN_FRAME,
        "Headset pose in the VR world, T_vr_world_headset.",
        FRAME_VR_WORLD,
        kinds=(_H, _C),
        required_for=(_H, _C),
    ),
    *(
        spec
        for side in HAND_SIDES
        for spec in (
            TopicSpec(
                hand_joints_topic(side),
                SCHEMA_POSES_IN_FRAME,
                f"{side} hand: 26 OpenXR joint poses in the VR world.",
                FRAME_VR_WORLD,
                kinds=(_H,),
            ),
            TopicSpec(
                hand_confidence_topic(side),
                SCHEMA_HAND_CONFIDENCE,
                f"{side} hand tracking confidence, same timestamps as the joints.",
                kinds=(_H,),
            ),
        )
    ),
    TopicSpec(
        TOPIC_FRANKA_JOINTS,
        SCHEMA_FRANKA_JOINT_STATE,
        "Measured Franka joint positions/velocities.",
        kinds=(_R,),
        required_for=(_R,),
    ),
    TopicSpec(
        TOPIC_FRANKA_EE,
        SCHEMA_POSE_IN_FRAME,
        "Measured flange pose in the robot base, T_base_flange.",
        FRAME_ROBOT_BASE,
        kinds=(_R,),
        required_for=(_R,),
    ),
    TopicSpec(
        TOPIC_INSPIRE,
        SCHEMA_INSPIRE_JOINTS,
        "Measured Inspire hand joints, rad, hardware order.",
        kinds=(_R,),
        required_for=(_R,),
    ),
    TopicSpec(
        TOPIC_ACTION,
        SCHEMA_ACTION,
        "Commanded action (flange pose in robot_base + hand joints).",
        FRAME_ROBOT_BASE,
        kinds=(_R,),
        required_for=(_R,),
    ),
    TopicSpec(
        TOPIC_TF_STATIC,
        SCHEMA_FRAME_TRANSFORM,
        "Camera pose in the robot base, parent robot_base child camera (T_base_camera); once.",
        FRAME_ROBOT_BASE,
        kinds=(_R,),
        required_for=(_R,),
    ),
    TopicSpec(
        TOPIC_ANCHOR,
        SCHEMA_POSE_IN_FRAME,
        "Anchor block (on the board origin) as the headset reports it in its own frame, T_headset_anchor.",
        FRAME_HEADSET,
        kinds=(_C,),
        required_for=(_C,),
    ),
)

TOPICS_BY_NAME: Final[dict[str, TopicSpec]] = {spec.topic: spec for spec in TOPICS}

# Image and rate defaults (informative; the files carry the real timestamps).
DEFAULT_IMAGE_WIDTH: Final = 1280
DEFAULT_IMAGE_HEIGHT: Final = 720
DEFAULT_FPS: Final = {_H: 30.0, _R: 20.0, _C: 30.0}
DEFAULT_HEADSET_HZ: Final = 30.0
IMAGE_FORMAT: Final = "jpeg"
DISTORTION_MODELS: Final = {5: "plumb_bob", 8: "rational_polynomial"}

EVENT_RECORDING_START: Final = "recording_start"
EVENT_RECORDING_STOP: Final = "recording_stop"
EVENT_ABANDON: Final = "abandon"

# ---------------------------------------------------------------------------------------------
# Metadata
# ---------------------------------------------------------------------------------------------
METADATA_SESSION: Final = "session"
METADATA_BOARD: Final = "charuco_board"
KEY_FORMAT_VERSION: Final = "format_version"

_SESSION_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
_TASK_NAME_RE = re.compile(r"^[a-z][a-z0-9]*(_[a-z0-9]+)*$")


@dataclass(frozen=True)
class SessionMeta:
    """The ``session`` metadata record (all values strings in the file).

    ``extra`` holds free additional keys (string -> string); they must not reuse a standard key.
    """

    session_id: str
    session_kind: str
    task_name: str = ""
    task_prompt: str = ""
    scene: str = ""
    operator: str = ""
    camera_serial: str = ""
    headset_serial: str = ""
    robot_serial: str = ""
    hand_serial: str = ""
    calibration_session_id: str = ""
    extra: Mapping[str, str] = field(default_factory=dict)

    def problems(self) -> list[str]:
        """Every way this metadata breaks the format (empty when valid)."""
        return session_meta_problems(self)

    def to_record(self) -> dict[str, str]:
        """The metadata record as written: format_version, standard keys, extra keys, sorted."""
        record = {KEY_FORMAT_VERSION: FORMAT_VERSION}
        for name in SESSION_STANDARD_KEYS:
            record[name] = getattr(self, name)
        record.update(self.extra)
        return dict(sorted(record.items()))

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> SessionMeta:
        """Inverse of :meth:`to_record`; missing standard keys become ""; format_version is dropped."""
        known = {name: str(record.get(name, "")) for name in SESSION_STANDARD_KEYS}
        extra = {
            k: v
            for k, v in sorted(record.items())
            if k not in SESSION_STANDARD_KEYS and k != KEY_FORMAT_VERSION
        }
        return cls(**known, extra=extra)


SESSION_STANDARD_KEYS: Final = tuple(f.name for f in fields(SessionMeta) if f.name != "extra")

# Keys that must be non-empty, by session kind.
REQUIRED_SESSION_KEYS: Final[dict[str, tuple[str, ...]]] = {
    _H: (
        "session_id",
        "session_kind",
        "task_name",
        "camera_serial",
        "headset_serial",
        "calibration_session_id",
    ),
    _R: ("session_id", "session_kind", "task_name", "camera_serial", "robot_serial", "hand_serial"),
    _C: ("session_id", "session_kind", "camera_serial", "headset_serial"),
}

SESSION_KEY_DOCS: Final[dict[str, str]] = {
    KEY_FORMAT_VERSION: f'format version, "{FORMAT_VERSION}" for this format',
    "session_id": "unique id of the session; letters, digits, '_', '.', '-' (used in file names)",
    "session_kind": '"human" | "robot" | "calibration"',
    "task_name": 'snake_case task name, e.g. "bread_bucket"; "" for calibration sessions',
    "task_prompt": "natural-language instruction of the task",
    "scene": "scene / environment name",
    "operator": "who recorded the session",
    "camera_serial": "ZED serial number",
    "headset_serial": "VR headset serial (human and calibration sessions)",
    "robot_serial": "Franka serial (robot sessions)",
    "hand_serial": "Inspire hand serial (robot sessions)",
    "calibration_session_id": "session_id of the calibration session that applies (human sessions)",
}


def session_meta_problems(meta: SessionMeta) -> list[str]:
    problems: list[str] = []
    for name in SESSION_STANDARD_KEYS:
        if not isinstance(getattr(meta, name), str):
            problems.append(f"{name} must be a string")
    if problems:
        return problems
    if meta.session_kind not in SESSION_KINDS:
        return [f"session_kind {meta.session_kind!r} is not one of {', '.join(SESSION_KINDS)}"]
    for name in REQUIRED_SESSION_KEYS[meta.session_kind]:
        if not getattr(meta, name):
            problems.append(f"{name} is required for {meta.session_kind} sessions")
    if meta.session_id and not _SESSION_ID_RE.match(meta.session_id):
        problems.append(f"session_id {meta.session_id!r} has characters outside [A-Za-z0-9_.-]")
    if meta.session_kind == _C:
        if meta.task_name:
            problems.append(f"task_name must be empty for calibration sessions, got {meta.task_name!r}")
    elif meta.task_name and not _TASK_NAME_RE.match(meta.task_name):
        problems.append(f"task_name {meta.task_name!r} is not snake_case")
    if not isinstance(meta.extra, Mapping):
        problems.append("extra must be a mapping of strings")
        return problems
    for key, value in meta.extra.items():
        if not isinstance(key, str) or not isinstance(value, str):
            problems.append(f"extra key {key!r} must map a string to a string")
        elif key in SESSION_STANDARD_KEYS or key == KEY_FORMAT_VERSION:
            problems.append(f"extra key {key!r} collides with a standard key")
        elif not key:
            problems.append("extra keys must be non-empty")
    return problems


@dataclass(frozen=True)
class ChArUcoBoard:
    """The ``charuco_board`` metadata record of calibration sessions (OpenCV ChArUco parameters)."""

    dictionary: str = "DICT_4X4_50"  # cv2.aruco predefined dictionary name
    squares_x: int = 5
    squares_y: int = 7
    square_length_m: float = 0.04
    marker_length_m: float = 0.03

    def problems(self) -> list[str]:
        problems: list[str] = []
        if not re.match(r"^DICT_[A-Z0-9_]+$", str(self.dictionary)):
            problems.append(f"dictionary {self.dictionary!r} is not a cv2.aruco DICT_* name")
        for name in ("squares_x", "squares_y"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 2:
                problems.append(f"{name} must be an integer >= 2, got {value!r}")
        for name in ("square_length_m", "marker_length_m"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float | np.floating)
                or not (np.isfinite(value) and value > 0)
            ):
                problems.append(f"{name} must be a positive finite number, got {value!r}")
        if not problems and self.marker_length_m >= self.square_length_m:
            problems.append("marker_length_m must be smaller than square_length_m")
        return problems

    def to_record(self) -> dict[str, str]:
        return {
            "dictionary": str(self.dictionary),
            "marker_length_m": repr(float(self.marker_length_m)),
            "square_length_m": repr(float(self.square_length_m)),
            "squares_x": str(int(self.squares_x)),
            "squares_y": str(int(self.squares_y)),
        }

    @classmethod
    def from_record(cls, record: Mapping[str, str]) -> ChArUcoBoard:
        """Parse the metadata record; raises ValueError (with the key) on a missing or bad value."""
        try:
            return cls(
                dictionary=str(record["dictionary"]),
                squares_x=int(record["squares_x"]),
                squares_y=int(record["squares_y"]),
                square_length_m=float(record["square_length_m"]),
                marker_length_m=float(record["marker_length_m"]),
            )
        except KeyError as exc:
            raise ValueError(f"charuco_board lacks key {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise ValueError(f"charuco_board has a bad value: {exc}") from None


BOARD_KEY_DOCS: Final[dict[str, str]] = {
    "dictionary": 'cv2.aruco predefined dictionary name, e.g. "DICT_4X4_50"',
    "squares_x": "number of chessboard squares along x (integer)",
    "squares_y": "number of chessboard squares along y (integer)",
    "square_length_m": "chessboard square side, metres (decimal)",
    "marker_length_m": "ArUco marker side, metres (decimal)",
}
