"""The LeRobotDataset v3.0 layout, as far as the exporter and the importer rely on it.

LeRobot cannot be a dependency here (its releases pin a torch below this project's, and 0.5 onwards
need Python >= 3.12), so every constant below is restated from LeRobot's own source and cited
(tests/interop/lerobot_interop.sh checks the export against a real LeRobot in a venv of its own):

- ``src/lerobot/datasets/utils.py`` of huggingface/lerobot at commit
  00536c6c5befae023797ca46b5719785043a5695 (the v3.0 utils): ``DEFAULT_CHUNK_SIZE``,
  ``DEFAULT_DATA_FILE_SIZE_IN_MB``, ``DEFAULT_VIDEO_FILE_SIZE_IN_MB``, ``INFO_PATH``, ``STATS_PATH``,
  ``EPISODES_DIR``, ``CHUNK_FILE_PATTERN``, ``DEFAULT_TASKS_PATH``, ``DEFAULT_EPISODES_PATH``,
  ``DEFAULT_DATA_PATH``, ``DEFAULT_VIDEO_PATH``, ``DEFAULT_FEATURES``, and the keys of
  ``create_empty_dataset_info`` (the info.json fields, written in that order);
  ``get_hf_features_from_features`` (shape ``(1,)`` -> a scalar column, ``(n,)`` -> a fixed-length
  list, ``image`` -> ``datasets.Image``, i.e. a ``struct<bytes: binary, path: string>`` column;
  ``video`` -> no column);
- ``src/lerobot/datasets/dataset_metadata.py`` at commit 01081d21566a0c854a98025ca2842818753573d7:
  ``CODEBASE_VERSION = "v3.0"``; ``save_episode_tasks`` (tasks.parquet is a pandas frame with column
  ``task_index`` indexed by ``task``); ``save_episode`` / ``_save_episode_metadata`` (the episode
  columns ``episode_index``, ``tasks``, ``length``, ``dataset_from_index``, ``dataset_to_index``,
  ``meta/episodes/chunk_index``, ``meta/episodes/file_index``, the flattened ``stats/<feature>/<stat>``
  columns; ``splits = {"train": "0:<episodes>"}``).

The layout follows LeRobot's dataset format ``v3.0`` (``codebase_version``), the format of the
LeRobot releases from 0.4 (0.4.4 and 0.7.1 load it).
"""

from __future__ import annotations

from typing import Any, Final

CODEBASE_VERSION: Final = "v3.0"  # dataset_metadata.py: CODEBASE_VERSION

# utils.py: file-size and chunk limits
DEFAULT_CHUNK_SIZE: Final = 1000  # max files per chunk folder
DEFAULT_DATA_FILE_SIZE_IN_MB: Final = 100
DEFAULT_VIDEO_FILE_SIZE_IN_MB: Final = 200

# utils.py: paths, relative to the dataset root
INFO_PATH: Final = "meta/info.json"
STATS_PATH: Final = "meta/stats.json"
EPISODES_DIR: Final = "meta/episodes"
DATA_DIR: Final = "data"
VIDEO_DIR: Final = "videos"
CHUNK_FILE_PATTERN: Final = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DEFAULT_TASKS_PATH: Final = "meta/tasks.parquet"
DEFAULT_EPISODES_PATH: Final = EPISODES_DIR + "/" + CHUNK_FILE_PATTERN + ".parquet"
DEFAULT_DATA_PATH: Final = DATA_DIR + "/" + CHUNK_FILE_PATTERN + ".parquet"
DEFAULT_VIDEO_PATH: Final = VIDEO_DIR + "/{video_key}/" + CHUNK_FILE_PATTERN + ".mp4"

# utils.py: DEFAULT_FEATURES, the columns every frame has
DEFAULT_FEATURES: Final[dict[str, dict[str, Any]]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}

# utils.py: create_empty_dataset_info -- the info.json keys, in LeRobot's order
INFO_KEYS: Final = (
    "codebase_version",
    "robot_type",
    "total_episodes",
    "total_frames",
    "total_tasks",
    "chunks_size",
    "data_files_size_in_mb",
    "video_files_size_in_mb",
    "fps",
    "splits",
    "data_path",
    "video_path",
    "features",
)

# dataset_metadata.py: _save_episode_metadata / save_episode -- the episode columns
EPISODE_COLUMNS: Final = (
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
    "meta/episodes/chunk_index",
    "meta/episodes/file_index",
)
STATS_PREFIX: Final = "stats"  # flatten_dict({"stats": ...}) with the "/" separator

# Feature dtypes that get no data column (get_hf_features_from_features skips them).
VIDEO_DTYPE: Final = "video"
IMAGE_DTYPE: Final = "image"
STRING_DTYPE: Final = "string"
IMAGE_NAMES: Final = ["height", "width", "channels"]

# The AV1 settings of LeRobot's ``video_utils.encode_video_frames`` defaults (libsvtav1, yuv420p,
# g=2, crf=30); the per-feature ``info`` block uses LeRobot's ``video.<field>`` keys.
VIDEO_CODEC: Final = "libsvtav1"
VIDEO_CODEC_NAME: Final = "av1"
VIDEO_PIX_FMT: Final = "yuv420p"
VIDEO_GOP: Final = 2
VIDEO_CRF: Final = 30

# Our own sidecar (LeRobot reads only the files above; an extra top-level key in info.json could
# break a strict reader, so what is ours lives in its own file).
MOTIONTRANS_META_PATH: Final = "meta/motiontrans.json"


def data_path(chunk_index: int, file_index: int) -> str:
    return DEFAULT_DATA_PATH.format(chunk_index=chunk_index, file_index=file_index)


def video_path(video_key: str, chunk_index: int, file_index: int) -> str:
    return DEFAULT_VIDEO_PATH.format(video_key=video_key, chunk_index=chunk_index, file_index=file_index)


def episodes_path(chunk_index: int, file_index: int) -> str:
    return DEFAULT_EPISODES_PATH.format(chunk_index=chunk_index, file_index=file_index)


def chunk_file(file_number: int, chunks_size: int) -> tuple[int, int]:
    """(chunk_index, file_index) of the ``file_number``-th file (utils.update_chunk_file_indices:
    the file index runs to chunks_size - 1, then the chunk index advances)."""
    return divmod(file_number, chunks_size)
