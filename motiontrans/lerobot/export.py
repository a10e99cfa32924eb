"""Shards (``motiontrans.dataset``, format 1) -> a LeRobotDataset v3.0 folder (:mod:`.layout`).

What maps to what (docs/stages/export-lerobot.md carries the same table):

- ``observation.state`` (float64, 15, ``schema.STATE_NAMES``) = the shards' ``state``, bit for bit;
- ``action`` (float64, 15) = the NEXT frame's state (LeRobot's actions are absolute targets); the last
  frame of an episode repeats its own state;
- ``observation.images.<camera>``: ``image`` (the shards' JPEG bytes as they are, never re-encoded)
  or ``video`` (AV1 through PyAV's libsvtav1: decoded once and encoded, so not bit-exact);
- ``timestamp`` (float32, LeRobot's dtype), ``frame_index``, ``episode_index``, ``index``,
  ``task_index`` (int64); and ours: ``embodiment`` (string) and ``cotrain_weight`` (float32, the
  loader's per-sample cotraining weight under the ``loader`` section's alpha and weighting);
- only with ``include_franka_q``: ``observation.joints.franka_q`` (float64, 7, ``FRANKA_Q_NAMES``),
  the shards' ``franka_q``, bit for bit on robot frames and ``FRANKA_FILL`` (0.0) on human frames
  (they have no arm), and ``franka_q_valid`` (float32, 1 on robot frames, 0 on filled ones). Left
  out by default because LeRobot feeds every ``observation.*`` feature to its policies as a STATE
  input, and this one means nothing on half the frames; when included, its feature's ``info`` in
  ``meta/info.json`` names the fill value and the mask. Not NaN and not null stats: LeRobot's
  ``aggregate_stats`` (``lerobot-edit-dataset``, dataset merges) refuses a null stat, and NaN would
  poison every pooled statistic and a policy's normalisation;
- ``meta/motiontrans.json`` ``camera_calibration``: each robot episode's ``T_base_camera`` (the
  camera, OpenCV optical, in the robot base; 4x4, keyed by episode index as a string), which
  LeRobot has no place for. With ``franka_q`` it is what ``import-lerobot`` needs to turn the robot
  episodes back into robot sessions (:mod:`.import_`).

Every feature but the strings has stats in every episode (``stats/<feature>/<stat>``, arrays of the
feature's shape; images (3, 1, 1)), the stats of the values as stored, as LeRobot's own
``compute_episode_stats`` would give them; ``meta/stats.json`` is their pooled form over the export.

Episodes keep the shards' order and indices; LeRobot's task is the prompt. Everything is written
into a temporary folder and swapped into place; the same shards and config give the same bytes.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from motiontrans.dataset.images import decode_rgb_into
from motiontrans.dataset.imagestore import ImageStoreReader
from motiontrans.dataset.loader import LoaderConfig, cotrain_weights, read_info
from motiontrans.dataset.schema import (
    EMBODIMENTS,
    EPISODES_FILE,
    FRAMES_FILE,
    FRANKA_Q_NAMES,
    HAND_NAMES,
    IMAGES_STORE,
    STATE_DIM,
    STATE_NAMES,
    STATS_QUANTILES,
    TASKS_FILE,
)
from motiontrans.dataset.stats import quantile_key, summarize
from motiontrans.errors import SessionError
from motiontrans.io import atomic_dir, write_json_atomic
from motiontrans.lerobot import layout as L
from motiontrans.registry import Registry

log = logging.getLogger(__name__)

STATE_KEY = "observation.state"
ACTION_KEY = "action"
EMBODIMENT_KEY = "embodiment"
WEIGHT_KEY = "cotrain_weight"
FRANKA_KEY = "observation.joints.franka_q"
# Outside ``observation.*``: LeRobot's dataset_to_policy_features makes no policy input of it.
FRANKA_VALID_KEY = "franka_q_valid"
FRANKA_FILL = 0.0  # franka_q on human frames (a number LeRobot's stats and normalisers accept)
MOTIONTRANS_LAYOUT = "motiontrans-lerobot"
# 2: franka_q feature and camera_calibration (shards format 3); 3: franka_q optional, filled with
# FRANKA_FILL on human frames (was NaN) beside franka_q_valid, and every episode stat numeric
MOTIONTRANS_LAYOUT_VERSION = 3
PARQUET_OPTIONS: dict[str, Any] = {"compression": "zstd", "compression_level": 3}
IMAGE_STRUCT = pa.struct([pa.field("bytes", pa.binary()), pa.field("path", pa.string())])


@dataclass(frozen=True)
class ExportConfig:
    """Params section ``export_lerobot``; ``loader`` is the shared section (its cotraining alpha and
    weighting give ``cotrain_weight``; its selections are not applied: every episode is exported)."""

    loader: LoaderConfig = field(default_factory=LoaderConfig)
    images: str = "jpeg"  # IMAGE_MODES: "jpeg" (bytes as they are) | "video" (AV1 mp4)
    camera: str = "zed_left"  # the image feature is observation.images.<camera>
    robot_type: str = "franka_inspire"
    chunks_size: int = L.DEFAULT_CHUNK_SIZE
    data_files_size_in_mb: int = L.DEFAULT_DATA_FILE_SIZE_IN_MB
    video_files_size_in_mb: int = L.DEFAULT_VIDEO_FILE_SIZE_IN_MB
    video_crf: int = L.VIDEO_CRF
    video_gop: int = L.VIDEO_GOP
    # observation.joints.franka_q + franka_q_valid (module docstring); import-lerobot needs them
    include_franka_q: bool = False

    def __post_init__(self) -> None:
        IMAGE_MODES.get(self.images)  # raises ConfigError naming the modes
        if not self.camera or "/" in self.camera:
            raise ValueError("camera must be a non-empty name without '/'")
        for name in ("chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "video_gop"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1")

    @property
    def image_key(self) -> str:
        return f"observation.images.{self.camera}"


@dataclass(frozen=True)
class _Shards:
    root: Path
    info: dict[str, Any]
    frames: pa.Table
    episodes: pa.Table
    tasks: pa.Table
    images: ImageStoreReader

    def jpeg(self, index: int) -> bytes:
        return bytes(self.images.get(index))


@dataclass(frozen=True)
class _FileGroup:
    """Consecutive episodes written to one data (and video) file."""

    number: int  # running file number -> (chunk, file) through layout.chunk_file
    episodes: tuple[int, ...]
    start: int  # first global row
    stop: int


def _fixed(table: pa.Table, name: str, width: int) -> NDArray[np.float64]:
    return table.column(name).combine_chunks().flatten().to_numpy().reshape(-1, width)


def _ints(table: pa.Table, name: str) -> NDArray[np.int64]:
    return np.asarray(table.column(name).to_numpy(), dtype=np.int64)


def read_shards(root: Path) -> _Shards:
    root = Path(root)
    info = read_info(root)  # raises a one-line SessionError for a missing or foreign info.json
    for rel in (FRAMES_FILE, EPISODES_FILE, TASKS_FILE, IMAGES_STORE):
        if not (root / rel).exists():
            raise SessionError(root / rel, "shard file missing", code="lerobot.missing_input")
    return _Shards(
        root,
        info,
        pq.read_table(root / FRAMES_FILE),
        pq.read_table(root / EPISODES_FILE),
        pq.read_table(root / TASKS_FILE),
        ImageStoreReader(root / IMAGES_STORE),
    )


def next_state_actions(state: NDArray[np.float64], ends: NDArray[np.int64]) -> NDArray[np.float64]:
    """Row i's action is row i + 1's state inside its episode; an episode's last row keeps its own."""
    action = np.empty_like(state)
    action[:-1] = state[1:]
    last = ends - 1
    action[last] = state[last]
    return action


def _file_groups(
    lengths: NDArray[np.int64], frame_bytes: NDArray[np.int64], limit_mb: int
) -> list[_FileGroup]:
    """Whole episodes, in order, into files of at most ``limit_mb`` (an episode bigger than the
    limit gets a file of its own); LeRobot's writer also never splits an episode."""
    limit = limit_mb * 1024 * 1024
    ends = np.cumsum(lengths)
    starts = ends - lengths
    groups: list[_FileGroup] = []
    current: list[int] = []
    size = 0
    for e, (lo, hi) in enumerate(zip(starts, ends, strict=True)):
        nbytes = int(frame_bytes[lo:hi].sum())
        if current and size + nbytes > limit:
            groups.append(_FileGroup(len(groups), tuple(current), int(starts[current[0]]), int(lo)))
            current, size = [], 0
        current.append(e)
        size += nbytes
    groups.append(_FileGroup(len(groups), tuple(current), int(starts[current[0]]), int(ends[-1])))
    return groups


# --- images ----------------------------------------------------------------------------------------
def _image_feature(shards: _Shards, dtype: str, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    store = shards.info["image_store"]
    feature: dict[str, Any] = {
        "dtype": dtype,
        "shape": [int(store["height"]), int(store["width"]), int(store["channels"])],
        "names": list(L.IMAGE_NAMES),
    }
    if extra:
        feature["info"] = extra
    return feature


def _image_column(shards: _Shards, start: int, stop: int) -> pa.Array:
    values = [{"bytes": shards.jpeg(i), "path": None} for i in range(start, stop)]
    return pa.array(values, type=IMAGE_STRUCT)


class _ImageStats:
    """Per-channel pixel statistics in [0, 1] (LeRobot's image stats, shape (3, 1, 1)) from exact
    256-bin histograms, so the quantiles are exact without holding every pixel."""

    def __init__(self) -> None:
        self.hist = np.zeros((3, 256), dtype=np.int64)
        self.frames = 0

    def add(self, rgb: NDArray[np.uint8]) -> None:
        for c in range(3):
            self.hist[c] += np.bincount(rgb[..., c].reshape(-1), minlength=256)
        self.frames += 1

    def merged(self, other: _ImageStats) -> None:
        self.hist += other.hist
        self.frames += other.frames

    def summary(self) -> dict[str, Any]:
        levels = np.arange(256, dtype=np.float64) / 255.0
        n = self.hist.sum(axis=1).astype(np.float64)
        mean = (self.hist * levels).sum(axis=1) / n
        var = (self.hist * (levels[None, :] - mean[:, None]) ** 2).sum(axis=1) / n
        present = self.hist > 0
        lo = np.array([levels[np.argmax(p)] for p in present])
        hi = np.array([levels[255 - np.argmax(p[::-1])] for p in present])

        def cell(v: NDArray[np.float64]) -> list[list[list[float]]]:
            return [[[float(x)]] for x in v]

        out: dict[str, Any] = {
            "min": cell(lo),
            "max": cell(hi),
            "mean": cell(mean),
            "std": cell(np.sqrt(var)),
            "count": [self.frames],
        }
        for q in STATS_QUANTILES:
            out[quantile_key(q)] = cell(np.array([_hist_quantile(h, q) for h in self.hist]) / 255.0)
        return out


def _hist_quantile(counts: NDArray[np.int64], q: float) -> float:
    """numpy.quantile's default (linear) of the values a histogram of integer levels stands for."""
    cum = np.cumsum(counts)
    h = (int(cum[-1]) - 1) * q
    lo = int(np.floor(h))

    def value(k: int) -> int:  # the k-th smallest value (0-based)
        return int(np.searchsorted(cum, k, side="right"))

    a = value(lo)
    b = value(min(lo + 1, int(cum[-1]) - 1))
    return a + (h - lo) * (b - a)


def _episode_image_stats(shards: _Shards, lo: int, hi: int, buffer: NDArray[np.uint8]) -> _ImageStats:
    stats = _ImageStats()
    for i in range(lo, hi):
        decode_rgb_into(shards.jpeg(i), buffer)
        stats.add(buffer)
    return stats


# --- image modes ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class _ImageMode:
    """How the camera is stored: its feature entry, its data column (None: none), the files it
    writes for one group and the episode columns those give."""

    dtype: str
    feature_info: Callable[[_Shards, ExportConfig], dict[str, Any] | None]
    write_group: Callable[[_Shards, ExportConfig, _FileGroup, Path], dict[int, dict[str, Any]]]
    in_data: bool


def _no_files(
    shards: _Shards, config: ExportConfig, group: _FileGroup, root: Path
) -> dict[int, dict[str, Any]]:
    return {e: {} for e in group.episodes}


def _video_info(shards: _Shards, config: ExportConfig) -> dict[str, Any]:
    store = shards.info["image_store"]
    return {
        "video.height": int(store["height"]),
        "video.width": int(store["width"]),
        "video.codec": L.VIDEO_CODEC_NAME,
        "video.pix_fmt": L.VIDEO_PIX_FMT,
        "video.is_depth_map": False,
        "video.fps": _int_fps(shards),
        "video.channels": int(store["channels"]),
        "video.crf": config.video_crf,
        "video.g": config.video_gop,
        "has_audio": False,
    }


def _require_av1() -> Any:
    try:
        import av
    except ImportError:
        raise SessionError(
            Path("av"),
            "PyAV is not installed; --images video needs it (use --images jpeg)",
            code="lerobot.video",
        ) from None
    if L.VIDEO_CODEC not in av.codecs_available:
        raise SessionError(
            Path(av.__file__),
            f"this PyAV build has no {L.VIDEO_CODEC} (AV1) encoder (av.codecs_available); "
            "nothing written: export with --images jpeg",
            code="lerobot.video",
        )
    return av


def _write_video(
    shards: _Shards, config: ExportConfig, group: _FileGroup, root: Path
) -> dict[int, dict[str, Any]]:
    av = _require_av1()
    # SVT-AV1 prints its whole configuration (~70 lines a file) to stderr: errors only, unless the
    # caller set its log level
    os.environ.setdefault("SVT_LOG", "1")
    chunk, file = L.chunk_file(group.number, config.chunks_size)
    rel = L.video_path(config.image_key, chunk, file)
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    store = shards.info["image_store"]
    height, width = int(store["height"]), int(store["width"])
    fps = _int_fps(shards)
    rgb = np.empty((height, width, 3), dtype=np.uint8)
    with av.open(str(path), "w", format="mp4") as container:
        stream = container.add_stream(L.VIDEO_CODEC, rate=fps)
        stream.width, stream.height, stream.pix_fmt = width, height, L.VIDEO_PIX_FMT
        stream.codec_context.gop_size = config.video_gop
        stream.options = {"crf": str(config.video_crf)}
        for k, i in enumerate(range(group.start, group.stop)):
            decode_rgb_into(shards.jpeg(i), rgb)
            frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
            frame.pts = k
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    ends = _ints(shards.episodes, "dataset_to_index")
    starts = _ints(shards.episodes, "dataset_from_index")
    key = config.image_key
    return {
        e: {
            f"videos/{key}/chunk_index": chunk,
            f"videos/{key}/file_index": file,
            # timestamps inside this file: the frames of the earlier episodes in it come first
            f"videos/{key}/from_timestamp": (int(starts[e]) - group.start) / fps,
            f"videos/{key}/to_timestamp": (int(ends[e]) - group.start) / fps,
        }
        for e in group.episodes
    }


IMAGE_MODES: Registry[_ImageMode] = Registry("LeRobot image mode")
IMAGE_MODES.register("jpeg")(_ImageMode(L.IMAGE_DTYPE, lambda s, c: None, _no_files, in_data=True))
IMAGE_MODES.register("video")(_ImageMode(L.VIDEO_DTYPE, _video_info, _write_video, in_data=False))


# --- tables ----------------------------------------------------------------------------------------
def _int_fps(shards: _Shards) -> int:
    fps = float(shards.info["fps"])
    if fps != round(fps) or fps <= 0:
        raise SessionError(
            shards.root / "meta/info.json",
            f"fps {fps} is not a positive integer (LeRobot's fps is)",
            code="lerobot.fps",
        )
    return round(fps)


def _features(shards: _Shards, config: ExportConfig) -> dict[str, Any]:
    mode = IMAGE_MODES.get(config.images)
    vector = {"dtype": "float64", "shape": [STATE_DIM], "names": list(STATE_NAMES)}
    return {
        STATE_KEY: dict(vector),
        ACTION_KEY: dict(vector),
        **(_franka_features() if config.include_franka_q else {}),
        config.image_key: _image_feature(shards, mode.dtype, mode.feature_info(shards, config)),
        EMBODIMENT_KEY: {"dtype": L.STRING_DTYPE, "shape": [1], "names": None},
        WEIGHT_KEY: {"dtype": "float32", "shape": [1], "names": None},
        **{k: dict(v) for k, v in L.DEFAULT_FEATURES.items()},
    }


def _franka_features() -> dict[str, dict[str, Any]]:
    return {
        FRANKA_KEY: {
            "dtype": "float64",
            "shape": [len(FRANKA_Q_NAMES)],
            "names": list(FRANKA_Q_NAMES),
            # LeRobot reads only dtype, shape and names of a non-video feature; this says, where a
            # LeRobot user looks, that the human frames hold a fill value and which column says so
            "info": {
                "fill_value": FRANKA_FILL,
                "filled_frames": f"human (no arm): the fill value, and {FRANKA_VALID_KEY} 0",
                "mask": FRANKA_VALID_KEY,
            },
        },
        FRANKA_VALID_KEY: {"dtype": "float32", "shape": [1], "names": None},
    }


def _vector(values: NDArray[np.float64]) -> pa.Array:
    flat = pa.array(np.ascontiguousarray(values, dtype=np.float64).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])


def _data_table(
    shards: _Shards, config: ExportConfig, columns: dict[str, NDArray[Any]], start: int, stop: int
) -> pa.Table:
    s = slice(start, stop)
    data: dict[str, pa.Array] = {
        STATE_KEY: _vector(columns[STATE_KEY][s]),
        ACTION_KEY: _vector(columns[ACTION_KEY][s]),
    }
    if config.include_franka_q:
        data[FRANKA_KEY] = _vector(columns[FRANKA_KEY][s])
        data[FRANKA_VALID_KEY] = pa.array(columns[FRANKA_VALID_KEY][s].astype(np.float32))
    if IMAGE_MODES.get(config.images).in_data:
        data[config.image_key] = _image_column(shards, start, stop)
    data.update(
        {
            "timestamp": pa.array(columns["timestamp"][s].astype(np.float32)),
            "frame_index": pa.array(columns["frame_index"][s]),
            "episode_index": pa.array(columns["episode_index"][s]),
            "index": pa.array(columns["index"][s]),
            "task_index": pa.array(columns["task_index"][s]),
            EMBODIMENT_KEY: pa.array(columns[EMBODIMENT_KEY][s].tolist(), type=pa.string()),
            WEIGHT_KEY: pa.array(columns[WEIGHT_KEY][s].astype(np.float32)),
        }
    )
    return pa.table(data)


def _tasks_table(shards: _Shards) -> pa.Table:
    """tasks.parquet as pandas' ``DataFrame({"task_index": ...}, index=Index(prompts, name="task"))``
    writes it: the two columns plus the pandas metadata that makes ``task`` the index again."""
    prompts = [str(p) for p in shards.tasks.column("prompt").to_pylist()]
    index = _ints(shards.tasks, "task_index")
    if not np.array_equal(index, np.arange(len(index))):
        raise SessionError(shards.root / TASKS_FILE, "task_index is not 0..n-1", code="lerobot.bad_input")
    seen: dict[str, int] = {}
    for i, prompt in enumerate(prompts):
        if prompt in seen:
            raise SessionError(
                shards.root / TASKS_FILE,
                f"tasks {seen[prompt]} and {i} share the prompt {prompt!r} (LeRobot keys tasks by prompt)",
                code="lerobot.bad_input",
            )
        seen[prompt] = i
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
    }
    schema = pa.schema(
        [pa.field("task_index", pa.int64()), pa.field("task", pa.string())],
        metadata={b"pandas": json.dumps(pandas_meta).encode()},
    )
    return pa.table(
        {"task_index": pa.array(index), "task": pa.array(prompts, type=pa.string())}, schema=schema
    )


def _numeric_stats(values: NDArray[Any]) -> dict[str, Any]:
    column = np.asarray(values, dtype=np.float64)
    summary = summarize(column.reshape(len(column), -1))
    summary["count"] = [summary["count"]]
    return summary


STATS_COLUMNS: tuple[str, ...] = (
    STATE_KEY,
    ACTION_KEY,
    WEIGHT_KEY,
    "timestamp",
    "frame_index",
    "episode_index",
    "index",
    "task_index",
)
FRANKA_STATS_COLUMNS: tuple[str, ...] = (FRANKA_KEY, FRANKA_VALID_KEY)
FLOAT32_COLUMNS: frozenset[str] = frozenset({"timestamp", WEIGHT_KEY, FRANKA_VALID_KEY})


def _stats_columns(config: ExportConfig) -> tuple[str, ...]:
    return STATS_COLUMNS + (FRANKA_STATS_COLUMNS if config.include_franka_q else ())


def _stat_values(columns: dict[str, NDArray[Any]], key: str, s: slice) -> NDArray[Any]:
    values = columns[key][s]
    # the stats of the float32 columns are those of the values as stored
    return values.astype(np.float32) if key in FLOAT32_COLUMNS else values


def _stats_of(columns: dict[str, NDArray[Any]], s: slice, keys: Sequence[str]) -> dict[str, Any]:
    """The stats of every ``keys`` column over rows ``s`` (an episode: never empty)."""
    return {key: _numeric_stats(_stat_values(columns, key, s)) for key in keys}


def _franka_q(frames: pa.Table) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """(N, 7) franka_q, FRANKA_FILL on the (human) frames that have none, and (N,) which have it."""
    column = frames.column("franka_q").combine_chunks()
    out = np.full((len(column), len(FRANKA_Q_NAMES)), FRANKA_FILL)
    valid = np.asarray(column.is_valid().to_numpy(zero_copy_only=False), dtype=bool)
    if valid.any():
        out[valid] = _fixed(frames.filter(pa.array(valid)), "franka_q", len(FRANKA_Q_NAMES))
    return out, valid


def _columns(shards: _Shards, config: ExportConfig) -> dict[str, NDArray[Any]]:
    frames, episodes = shards.frames, shards.episodes
    state = _fixed(frames, "state", STATE_DIM)
    ends = _ints(episodes, "dataset_to_index")
    lengths = _ints(episodes, "length")
    embodiment = [str(e) for e in episodes.column("embodiment").to_pylist()]
    codes = np.array([EMBODIMENTS.index(e) for e in embodiment], dtype=np.int64)
    per_episode, _ = cotrain_weights(config.loader, codes, lengths)
    arm: dict[str, NDArray[Any]] = {}
    if config.include_franka_q:
        q, valid = _franka_q(frames)
        arm = {FRANKA_KEY: q, FRANKA_VALID_KEY: valid.astype(np.float32)}
    return {
        STATE_KEY: state,
        ACTION_KEY: next_state_actions(state, ends),
        **arm,
        "timestamp": np.asarray(frames.column("timestamp").to_numpy(), dtype=np.float64),
        "frame_index": _ints(frames, "frame_index"),
        "episode_index": _ints(frames, "episode_index"),
        "index": _ints(frames, "index"),
        "task_index": _ints(frames, "task_index"),
        EMBODIMENT_KEY: np.asarray(frames.column("embodiment").to_pylist(), dtype=object),
        WEIGHT_KEY: np.repeat(per_episode, lengths),
    }


def _check_consistent(shards: _Shards) -> None:
    n = shards.frames.num_rows
    where = shards.root / FRAMES_FILE
    if not np.array_equal(_ints(shards.frames, "index"), np.arange(n)):
        raise SessionError(where, "index is not the row number", code="lerobot.bad_input")
    if len(shards.images) != n:
        raise SessionError(
            shards.root / IMAGES_STORE,
            f"{len(shards.images)} images for {n} frames",
            code="lerobot.bad_input",
        )
    ends = _ints(shards.episodes, "dataset_to_index")
    if not ends.size or int(ends[-1]) != n:
        raise SessionError(
            shards.root / EPISODES_FILE, "episodes do not cover the frames", code="lerobot.bad_input"
        )


def _flat_stats(stats: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``stats/<feature>/<stat>`` columns."""
    return {
        f"{L.STATS_PREFIX}/{k}/{s}": value for k, feature in stats.items() for s, value in feature.items()
    }


def _episode_rows(
    shards: _Shards,
    config: ExportConfig,
    columns: dict[str, NDArray[Any]],
    groups: Sequence[_FileGroup],
    media: dict[int, dict[str, Any]],
    image_stats: Sequence[_ImageStats],
) -> list[dict[str, Any]]:
    episodes = shards.episodes
    prompts = [str(p) for p in shards.tasks.column("prompt").to_pylist()]
    task_of = _ints(episodes, "task_index")
    starts, ends = _ints(episodes, "dataset_from_index"), _ints(episodes, "dataset_to_index")
    group_of = {e: g for g in groups for e in g.episodes}
    rows = []
    for e in range(episodes.num_rows):
        s = slice(int(starts[e]), int(ends[e]))
        chunk, file = L.chunk_file(group_of[e].number, config.chunks_size)
        stats = _stats_of(columns, s, _stats_columns(config))
        stats[config.image_key] = image_stats[e].summary()
        rows.append(
            {
                "episode_index": e,
                "tasks": [prompts[int(task_of[e])]],
                "length": int(ends[e] - starts[e]),
                "data/chunk_index": chunk,
                "data/file_index": file,
                "dataset_from_index": int(starts[e]),
                "dataset_to_index": int(ends[e]),
                **media[e],
                "meta/episodes/chunk_index": 0,
                "meta/episodes/file_index": 0,
                "session_id": str(episodes.column("session_id")[e]),
                EMBODIMENT_KEY: str(episodes.column("embodiment")[e]),
                **_flat_stats(stats),
            }
        )
    return rows


def _frame_bytes(shards: _Shards, config: ExportConfig) -> NDArray[np.int64]:
    """Approximate bytes a frame adds to a data file (states, scalars, and its JPEG in jpeg mode)."""
    n = shards.frames.num_rows
    base = np.full(n, 2 * STATE_DIM * 8 + 64, dtype=np.int64)
    if IMAGE_MODES.get(config.images).in_data:
        base += shards.images.nbytes
    return base


def _motiontrans_meta(shards: _Shards, config: ExportConfig) -> dict[str, Any]:
    return {
        "layout": MOTIONTRANS_LAYOUT,
        "layout_version": MOTIONTRANS_LAYOUT_VERSION,
        "lerobot_codebase_version": L.CODEBASE_VERSION,
        "source_format": shards.info["format"],
        "source_format_version": shards.info["format_version"],
        "state_frame": "robot hand base in the camera frame (OpenCV optical); rot6d: first two rows",
        "state_names": list(STATE_NAMES),
        "hand_names": list(HAND_NAMES),
        "hand_units": "robot model joint radians (0 = open), not the Inspire hardware radians",
        "action": "absolute: the next frame's state; the last frame repeats its own",
        "images": config.images,
        "camera_key": config.image_key,
        "cotrain": {
            "alpha": config.loader.cotrain_alpha,
            "weighting": config.loader.cotrain_weighting,
        },
        "franka_q": _franka_meta() if config.include_franka_q else None,
        "camera_calibration": _camera_calibration(shards),
        "totals": shards.info["totals"],
    }


def _franka_meta() -> dict[str, Any]:
    return {
        "key": FRANKA_KEY,
        "names": list(FRANKA_Q_NAMES),
        "units": "rad",
        "human_frames": f"{FRANKA_FILL} (a human episode has no arm); {FRANKA_VALID_KEY} is 0",
        "mask": FRANKA_VALID_KEY,
        "fill_value": FRANKA_FILL,
    }


def _camera_calibration(shards: _Shards) -> dict[str, Any]:
    episodes = shards.episodes.to_pydict()
    return {
        "T_base_camera": {
            str(e): np.asarray(flat, dtype=np.float64).reshape(4, 4).tolist()
            for e, flat in zip(episodes["episode_index"], episodes["T_base_camera"], strict=True)
            if flat is not None
        },
        "frame": "the camera (OpenCV optical: x right, y down, z forward) in the robot base, 4x4",
        "episodes": "robot episodes only, keyed by episode_index; human episodes have none",
        "intrinsics": "not kept by the shards: import-lerobot takes them from --camera-info",
    }


def export_lerobot(
    dataset: Path | str, out_dir: Path | str, config: ExportConfig = ExportConfig()
) -> dict[str, Any]:
    """Write the LeRobot v3.0 folder for the shards at ``dataset``; returns ``meta/info.json``."""
    shards = read_shards(Path(dataset))
    _check_consistent(shards)
    mode = IMAGE_MODES.get(config.images)
    if config.images == "video":
        _require_av1()  # refuse before anything is written
    fps = _int_fps(shards)
    columns = _columns(shards, config)
    lengths = _ints(shards.episodes, "length")
    limit = config.data_files_size_in_mb if mode.in_data else config.video_files_size_in_mb
    groups = _file_groups(lengths, _frame_bytes(shards, config), limit)
    starts, ends = _ints(shards.episodes, "dataset_from_index"), _ints(shards.episodes, "dataset_to_index")
    store = shards.info["image_store"]
    buffer = np.empty((int(store["height"]), int(store["width"]), 3), dtype=np.uint8)
    image_stats = [
        _episode_image_stats(shards, int(a), int(b), buffer) for a, b in zip(starts, ends, strict=True)
    ]
    features = _features(shards, config)
    n_episodes, n_frames = shards.episodes.num_rows, shards.frames.num_rows
    info: dict[str, Any] = {
        "codebase_version": L.CODEBASE_VERSION,
        "robot_type": config.robot_type,
        "total_episodes": n_episodes,
        "total_frames": n_frames,
        "total_tasks": shards.tasks.num_rows,
        "chunks_size": config.chunks_size,
        "data_files_size_in_mb": config.data_files_size_in_mb,
        "video_files_size_in_mb": config.video_files_size_in_mb,
        "fps": fps,
        "splits": {"train": f"0:{n_episodes}"},
        "data_path": L.DEFAULT_DATA_PATH,
        "video_path": L.DEFAULT_VIDEO_PATH if mode.dtype == L.VIDEO_DTYPE else None,
        "features": features,
    }
    all_stats = _stats_of(columns, slice(None), _stats_columns(config))
    total_images = _ImageStats()
    for stats in image_stats:
        total_images.merged(stats)
    all_stats[config.image_key] = total_images.summary()
    with atomic_dir(out_dir) as tmp:
        media: dict[int, dict[str, Any]] = {}
        for group in groups:
            chunk, file = L.chunk_file(group.number, config.chunks_size)
            path = tmp / L.data_path(chunk, file)
            path.parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(
                _data_table(shards, config, columns, group.start, group.stop), path, **PARQUET_OPTIONS
            )
            media.update(mode.write_group(shards, config, group, tmp))
        rows = _episode_rows(shards, config, columns, groups, media, image_stats)
        episodes_path = tmp / L.episodes_path(0, 0)
        episodes_path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.Table.from_pylist(rows), episodes_path, **PARQUET_OPTIONS)
        pq.write_table(_tasks_table(shards), tmp / L.DEFAULT_TASKS_PATH, **PARQUET_OPTIONS)
        write_json_atomic(tmp / L.STATS_PATH, all_stats)
        write_json_atomic(tmp / L.MOTIONTRANS_META_PATH, _motiontrans_meta(shards, config))
        # info.json last, in LeRobot's key order (write_json_atomic sorts keys; LeRobot does not care,
        # but people read this file)
        (tmp / L.INFO_PATH).write_text(json.dumps({k: info[k] for k in L.INFO_KEYS}, indent=4) + "\n")
    log.info("exported %d episodes, %d frames to %s", n_episodes, n_frames, out_dir)
    return info
