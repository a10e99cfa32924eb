"""The policy dataset format (shards version 3, prepared version 3), declared once.

Two artifacts:

Prepared episode (output of the per-session ``prepare`` stage, written atomically)::

    <prepared>/<session_id>/
        episode.json     session facts + how it was prepared (PREPARED_EPISODE_KEYS)
        frames.parquet   one row per policy step (PREPARED_FRAMES_SCHEMA)
        images.parquet   the step's 224x224 JPEG (PREPARED_IMAGES_SCHEMA)

Shards (output of the aggregate ``shards`` stage, updated in place, see below)::

    <shards>/
        meta/info.json         format version, fps, features (dtype/shape/names), totals, layout
        meta/stats.json        statistics of state, proprio and actions (unified + per embodiment)
        meta/episodes.parquet  one row per episode (EPISODES_SCHEMA)
        meta/tasks.parquet     one row per task (TASKS_SCHEMA)
        meta/episode_stats/<stats_key>.json   one episode's mergeable sums (EPISODE_STATS_DIR)
        data/frames.parquet    one row per frame, time-major (FRAMES_SCHEMA)
        images.zarr/           zarr v3 group of per-episode arrays (``imagestore``):
            zarr.json          the episode arrays in episode order (attribute ``episodes``)
            <images_key>/      one episode's frames: (length,) variable-length bytes, one JPEG each

Row ``i`` of ``data/frames.parquet`` is global frame ``i`` of the image store (element
``i - dataset_from_index`` of its episode's array); ``index`` is that global row number.
``docs/dataset-format.md`` explains the choices.

Incremental updates (format 2). The per-episode files are content addressed: ``images_key`` hashes
the prepared ``images.parquet`` digest (``images_sha256`` in episode.json), the image layout
parameters and the writer's code; ``stats_key`` hashes the prepared ``frames.parquet`` digest
(``frames_sha256``), the chunking window and the statistics code. A rerun over an existing shard
folder writes only the per-episode files whose key is new, deletes those no episode names any
more, and rewrites the rest (the tables, ``stats.json``, the group's ``zarr.json``, ``info.json``
last), each file atomically. ``data/frames.parquet`` names its episodes' ``stats_key`` and lengths
in its file metadata (FRAMES_EPISODES_METADATA), so a rerun takes the rows of unchanged episodes
from it instead of reading their prepared tables again. The folder's content is a function
of the set of prepared episodes: one build or many, in any order, give the same bytes.

Prepared version history: 1: first. 2: ``episode.json`` carries ``frames_sha256`` and
``images_sha256``, the digests of the two tables (the shards' content keys build on them).
3: robot episodes keep what a robot session needs besides the policy state: ``franka_q`` per
frame (the 7 Franka joint positions, rad, interpolated onto the policy grid like the hand joints;
null on human frames) and ``T_base_camera`` in episode.json (the camera, OpenCV optical, in the
robot base, 4x4 nested list, from ingest's facts; null for human episodes).

Shards version history: 1: one global image array (``images.zarr/data/rgb``) + ``meta/episode_ends``,
rewritten whole on every run, stats.json with quantiles. 2: per-episode image arrays and
per-episode statistic sums under content keys, ``images_key`` / ``stats_key`` columns in
``meta/episodes.parquet``; stats.json holds only mergeable statistics (count, mean, std, min, max:
no quantiles, see ``stats``). 3: ``franka_q`` per frame (null on human frames) and
``T_base_camera`` per episode (row-major 16, null for human episodes), as in prepared version 3;
the LeRobot export carries both (``motiontrans.lerobot.export``; ``franka_q`` with
``include_franka_q``) so that ``import-lerobot`` turns its robot episodes back into robot sessions.
"""

from __future__ import annotations

import pyarrow as pa

# The state layout and the embodiment codes are the policy socket's too: declared in the contract.
from motiontrans.contract.types import EMBODIMENTS as EMBODIMENTS
from motiontrans.contract.types import HAND_NAMES as HAND_NAMES
from motiontrans.contract.types import HAND_SLICE as HAND_SLICE
from motiontrans.contract.types import POSITION_NAMES as POSITION_NAMES
from motiontrans.contract.types import POSITION_SLICE as POSITION_SLICE
from motiontrans.contract.types import ROT6D_NAMES as ROT6D_NAMES
from motiontrans.contract.types import ROT6D_SLICE as ROT6D_SLICE
from motiontrans.contract.types import STATE_DIM as STATE_DIM
from motiontrans.contract.types import STATE_NAMES as STATE_NAMES

DATASET_FORMAT_VERSION = 3
PREPARED_FORMAT_VERSION = 3
DATASET_FORMAT_NAME = "motiontrans-shards"

# --- prepared episode -------------------------------------------------------------------------
PREPARED_EPISODE_FILE = "episode.json"
PREPARED_FRAMES_FILE = "frames.parquet"
PREPARED_IMAGES_FILE = "images.parquet"

# --- shards ------------------------------------------------------------------------------------
INFO_FILE = "meta/info.json"
STATS_FILE = "meta/stats.json"
EPISODES_FILE = "meta/episodes.parquet"
TASKS_FILE = "meta/tasks.parquet"
FRAMES_FILE = "data/frames.parquet"
IMAGES_STORE = "images.zarr"
EPISODE_STATS_DIR = "meta/episode_stats"  # <stats_key>.json per distinct episode
# data/frames.parquet file metadata key: JSON [[stats_key, length], ...] in episode order.
FRAMES_EPISODES_METADATA = "motiontrans_episode_rows"

# State = wrist pose in the camera frame (position 3 + rot6d 6, first two rotation ROWS) + hand 6:
# STATE_NAMES above.
# franka_q, 7: the recording format's FRANKA_JOINTS (spelled out so that the dataset format does not
# import the recording package; a test holds them equal)
FRANKA_Q_NAMES: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))

# Quantiles of the LeRobot v3 set. The shards' stats.json no longer has them (format 2: they do
# not merge from per-episode sums); the LeRobot export computes them over what it exports.
STATS_QUANTILES: tuple[float, ...] = (0.01, 0.10, 0.50, 0.90, 0.99)


def _f64(n: int) -> pa.DataType:
    return pa.list_(pa.float64(), n)


def _meta(version: int) -> dict[str, str]:
    return {"motiontrans_dataset_format_version": str(version)}


PREPARED_FRAMES_SCHEMA = pa.schema(
    [
        pa.field("frame_index", pa.int32(), nullable=False),  # policy step k, from 0
        pa.field("timestamp", pa.float64(), nullable=False),  # k / fps, seconds of policy time
        pa.field("source_t_ns", pa.int64(), nullable=False),  # raw device time this step samples
        pa.field("source_frame_index", pa.int32(), nullable=False),  # raw camera frame shown (nearest)
        pa.field("wrist_position", _f64(3), nullable=False),  # hand base in camera frame, m
        pa.field("wrist_quat_xyzw", _f64(4), nullable=False),  # unit, w >= 0
        pa.field("hand_joints", _f64(6), nullable=False),  # HAND_JOINT_ORDER, rad
        pa.field("retarget_residual", pa.float64(), nullable=False),  # of the nearest raw sample
        pa.field("reachable", pa.bool_(), nullable=False),  # of the nearest raw sample
        pa.field("franka_q", _f64(7), nullable=True),  # robot: FRANKA_JOINTS, rad; null for human
    ],
    metadata=_meta(PREPARED_FORMAT_VERSION),
)

PREPARED_IMAGES_SCHEMA = pa.schema(
    [
        pa.field("frame_index", pa.int32(), nullable=False),
        pa.field("jpeg", pa.binary(), nullable=False),
    ],
    metadata=_meta(PREPARED_FORMAT_VERSION),
)

# Keys every prepared episode.json carries (more may follow in later versions).
PREPARED_EPISODE_KEYS: tuple[str, ...] = (
    "prepared_format_version",
    "session_id",
    "embodiment",
    "task_name",
    "task_prompt",
    "scene",
    "source_file",
    "source_sha256",
    "length",
    "fps",
    "slowdown",
    "image_width",
    "image_height",
    "raw",
    "crop_box",
    "quality",
    "frames_sha256",  # sha256 of frames.parquet's bytes (version 2)
    "images_sha256",  # sha256 of images.parquet's bytes (version 2)
    "T_base_camera",  # robot: camera in the robot base, 4x4 nested list; null for human (version 3)
)

FRAMES_SCHEMA = pa.schema(
    [
        pa.field("index", pa.int64(), nullable=False),  # global row == image element
        pa.field("episode_index", pa.int32(), nullable=False),
        pa.field("frame_index", pa.int32(), nullable=False),
        pa.field("timestamp", pa.float64(), nullable=False),
        pa.field("task_index", pa.int32(), nullable=False),
        pa.field("embodiment", pa.string(), nullable=False),  # one of EMBODIMENTS
        pa.field("wrist_position", _f64(3), nullable=False),
        pa.field("wrist_quat_xyzw", _f64(4), nullable=False),
        pa.field("hand_joints", _f64(6), nullable=False),
        pa.field("state", _f64(STATE_DIM), nullable=False),  # STATE_NAMES, absolute
        pa.field("source_t_ns", pa.int64(), nullable=False),
        pa.field("source_frame_index", pa.int32(), nullable=False),
        pa.field("retarget_residual", pa.float64(), nullable=False),
        pa.field("reachable", pa.bool_(), nullable=False),
        pa.field("franka_q", _f64(7), nullable=True),  # robot: FRANKA_JOINTS, rad; null for human
    ],
    metadata=_meta(DATASET_FORMAT_VERSION),
)

EPISODES_SCHEMA = pa.schema(
    [
        pa.field("episode_index", pa.int32(), nullable=False),
        pa.field("session_id", pa.string(), nullable=False),
        pa.field("task_index", pa.int32(), nullable=False),
        pa.field("task_name", pa.string(), nullable=False),
        pa.field("embodiment", pa.string(), nullable=False),
        pa.field("scene", pa.string(), nullable=False),
        pa.field("length", pa.int64(), nullable=False),  # frames at the policy rate
        pa.field("dataset_from_index", pa.int64(), nullable=False),  # first global row
        pa.field("dataset_to_index", pa.int64(), nullable=False),  # one past the last
        pa.field("duration_s", pa.float64(), nullable=False),  # policy time, (length - 1) / fps
        pa.field("slowdown", pa.float64(), nullable=False),
        pa.field("source_file", pa.string(), nullable=False),
        pa.field("source_sha256", pa.string(), nullable=False),
        pa.field("raw_fps", pa.float64(), nullable=False),
        pa.field("raw_frames", pa.int64(), nullable=False),
        pa.field("raw_duration_s", pa.float64(), nullable=False),
        pa.field("raw_image_width", pa.int32(), nullable=False),
        pa.field("raw_image_height", pa.int32(), nullable=False),
        pa.field("reachable_fraction", pa.float64(), nullable=False),
        pa.field("retarget_residual_mean", pa.float64(), nullable=False),
        pa.field("retarget_residual_max", pa.float64(), nullable=False),
        pa.field("distinct_images", pa.int64(), nullable=False),  # raw frames actually shown
        pa.field("quality_json", pa.string(), nullable=False),  # ingest + retarget facts, canonical JSON
        pa.field("images_key", pa.string(), nullable=False),  # images.zarr/<images_key>: its frames
        pa.field("stats_key", pa.string(), nullable=False),  # EPISODE_STATS_DIR/<stats_key>.json
        # robot: the camera (OpenCV optical) in the robot base, row-major 4x4; null for human
        pa.field("T_base_camera", _f64(16), nullable=True),
    ],
    metadata=_meta(DATASET_FORMAT_VERSION),
)

TASKS_SCHEMA = pa.schema(
    [
        pa.field("task_index", pa.int32(), nullable=False),
        pa.field("task_name", pa.string(), nullable=False),
        pa.field("prompt", pa.string(), nullable=False),
        pa.field("embodiment", pa.string(), nullable=False),  # "human", "robot" or "human+robot"
        pa.field("human_episodes", pa.int64(), nullable=False),
        pa.field("robot_episodes", pa.int64(), nullable=False),
    ],
    metadata=_meta(DATASET_FORMAT_VERSION),
)

# Statistics features in stats.json: name -> what the values are (all STATE_NAMES-shaped, 15).
STATS_FEATURES: dict[str, str] = {
    "state": "absolute state of every frame (= absolute proprio)",
    "proprio_relative": "proprio history steps as poses relative to the current wrist pose",
    "action_absolute": "action-chunk steps as absolute states",
    "action_relative": "action-chunk steps as poses relative to the last observed wrist pose",
}
STATS_SCOPES: tuple[str, ...] = ("unified", *EMBODIMENTS)
