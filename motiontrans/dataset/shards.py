"""Prepared episodes -> shards (format version 2, see ``schema`` and ``docs/dataset-format.md``).

Episodes are ordered by (embodiment, task_name, session_id), so the result depends only on the
set of prepared episodes, not on the order the paths were given in or the sessions arrived in.
JPEG bytes are copied as prepared (never decoded here).

Incremental: every episode's images (``images.zarr/<images_key>``) and statistic sums
(``meta/episode_stats/<stats_key>.json``) live in files named by a content key (:func:`images_key`,
:func:`stats_key`). Over an existing shard folder only the per-episode files with a new key are
written; the tables, ``stats.json`` (merged from the per-episode sums), the image group's episode
list and ``info.json`` (last) are rewritten, each atomically; files no episode names any more are
deleted at the end. So a crash leaves no half file under a final name, and a rerun gives the bytes
of a clean build. A new output folder is built beside its final name and renamed into place.
"""

from __future__ import annotations

import functools
import hashlib
import json
import shutil
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import zarr

from motiontrans import geometry
from motiontrans.buckets import session_folders
from motiontrans.dataset import imagestore, poses, stats
from motiontrans.dataset.chunking import ChunkingConfig
from motiontrans.dataset.imagestore import (
    STORE_LAYOUT,
    episode_array_attributes,
    write_episode_array,
    write_store_group,
)
from motiontrans.dataset.poses import state_from_pose
from motiontrans.dataset.prepare import (
    PARQUET_OPTIONS,
    read_prepared_meta,
)
from motiontrans.dataset.schema import (
    DATASET_FORMAT_NAME,
    DATASET_FORMAT_VERSION,
    EMBODIMENTS,
    EPISODE_STATS_DIR,
    EPISODES_FILE,
    EPISODES_SCHEMA,
    FRAMES_EPISODES_METADATA,
    FRAMES_FILE,
    FRAMES_SCHEMA,
    FRANKA_Q_NAMES,
    HAND_NAMES,
    IMAGES_STORE,
    INFO_FILE,
    POSITION_NAMES,
    PREPARED_EPISODE_FILE,
    PREPARED_FRAMES_FILE,
    PREPARED_FRAMES_SCHEMA,
    PREPARED_IMAGES_FILE,
    STATE_NAMES,
    STATS_FILE,
    TASKS_FILE,
    TASKS_SCHEMA,
)
from motiontrans.dataset.stats import EpisodeSums, episode_sums, merge_sums
from motiontrans.errors import SessionError
from motiontrans.geometry import pose_matrix
from motiontrans.interim import HAND_JOINT_ORDER
from motiontrans.io import atomic_dir, atomic_path, is_temporary, write_json_atomic

EPISODE_ORDER: tuple[str, ...] = ("embodiment", "task_name", "session_id")
FRAMES_ROW_GROUP = 65536


@dataclass(frozen=True)
class ShardsConfig:
    """Params section ``shards`` (the stage ``shards``)."""

    frames_per_shard: int = 4096  # JPEG frames per image shard file (~60-80 MB at 224x224)
    # The window the statistics are computed for, from the ``chunking`` section (the loader
    # recomputes them if it uses another).
    chunking: ChunkingConfig = ChunkingConfig()

    def __post_init__(self) -> None:
        if self.frames_per_shard < 1:
            raise ValueError("frames_per_shard must be at least 1")


@dataclass(frozen=True)
class _Episode:
    path: Path
    meta: dict[str, Any]

    @property
    def key(self) -> tuple[str, ...]:
        return tuple(str(self.meta[k]) for k in EPISODE_ORDER)


def discover_episodes(paths: Iterable[Path]) -> list[Path]:
    """Each path is a prepared episode folder or a folder of them, directly or in the session
    buckets' layout (``prepared/<bucket>/<id>/``, :func:`motiontrans.buckets.session_folders`)."""
    found: list[Path] = []
    for path in map(Path, paths):
        if (path / PREPARED_EPISODE_FILE).is_file():
            found.append(path)
        elif path.is_dir():
            found.extend(session_folders(path, PREPARED_EPISODE_FILE).values())
        else:
            raise SessionError(
                path, "not a prepared episode or a folder of them", code="shards.missing_input"
            )
    return found


def _load_episodes(episode_dirs: Sequence[Path]) -> tuple[list[_Episode], list[dict[str, str]]]:
    """The usable episodes in EPISODE_ORDER, and the skipped sessions (id, status, reason)."""
    loaded = [_Episode(Path(p), read_prepared_meta(p)) for p in episode_dirs]
    seen: dict[str, Path] = {}
    for ep in loaded:
        sid = str(ep.meta["session_id"])
        if sid in seen:
            raise SessionError(
                ep.path, f"session also prepared at {seen[sid]}", code="shards.duplicate", session_id=sid
            )
        seen[sid] = ep.path
    skipped = sorted(
        (
            {
                "session_id": str(ep.meta["session_id"]),
                "status": str(ep.meta["status"]),
                "reason": str(ep.meta.get("reason", "")),
            }
            for ep in loaded
            if ep.meta.get("status", "ok") != "ok"
        ),
        key=lambda s: s["session_id"],
    )
    episodes = sorted((ep for ep in loaded if ep.meta.get("status", "ok") == "ok"), key=lambda e: e.key)
    if not episodes:
        raise SessionError(
            Path("."), f"no usable prepared episodes ({len(skipped)} skipped)", code="shards.empty"
        )
    for ep in episodes:
        if ep.meta["embodiment"] not in EMBODIMENTS:
            raise SessionError(
                ep.path, f"unknown embodiment {ep.meta['embodiment']!r}", code="shards.bad_episode"
            )
    ref = episodes[0].meta
    for key in ("fps", "image_width", "image_height"):
        for ep in episodes:
            if ep.meta[key] != ref[key]:
                raise SessionError(
                    ep.path,
                    f"{key} {ep.meta[key]!r} differs from {ref[key]!r} ({episodes[0].path}); re-prepare",
                    code="shards.inconsistent",
                    session_id=str(ep.meta["session_id"]),
                )
    return episodes, skipped


def _tasks(episodes: Sequence[_Episode]) -> tuple[pa.Table, dict[str, int]]:
    prompts: dict[str, str] = {}
    counts: dict[str, dict[str, int]] = {}
    for ep in episodes:
        name, prompt = str(ep.meta["task_name"]), str(ep.meta["task_prompt"])
        if prompts.setdefault(name, prompt) != prompt:
            raise SessionError(
                ep.path,
                f"task {name!r} prompt {prompt!r} differs from {prompts[name]!r}",
                code="shards.inconsistent",
                session_id=str(ep.meta["session_id"]),
            )
        per = counts.setdefault(name, dict.fromkeys(EMBODIMENTS, 0))
        per[ep.meta["embodiment"]] += 1
    names = sorted(prompts)
    index = {name: i for i, name in enumerate(names)}
    table = pa.Table.from_pydict(
        {
            "task_index": pa.array(range(len(names)), type=pa.int32()),
            "task_name": names,
            "prompt": [prompts[n] for n in names],
            "embodiment": ["+".join(e for e in EMBODIMENTS if counts[n][e]) for n in names],
            "human_episodes": [counts[n]["human"] for n in names],
            "robot_episodes": [counts[n]["robot"] for n in names],
        },
        schema=TASKS_SCHEMA,
    )
    return table, index


def _fixed(table: pa.Table, name: str, width: int) -> np.ndarray:
    return table.column(name).combine_chunks().flatten().to_numpy().reshape(-1, width)


def _list_array(values: np.ndarray, width: int) -> pa.Array:
    return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(values).reshape(-1)), width)


def _verified_bytes(ep: _Episode, name: str, digest_key: str) -> bytes:
    """A prepared table's bytes, checked against the digest episode.json gives for them."""
    path = ep.path / name
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != ep.meta.get(digest_key):
        raise SessionError(
            path,
            f"bytes do not match {digest_key} in {PREPARED_EPISODE_FILE}; re-prepare the session",
            code="shards.bad_episode",
            session_id=str(ep.meta["session_id"]),
        )
    return data


def _read_frames(ep: _Episode) -> pa.Table:
    data = _verified_bytes(ep, PREPARED_FRAMES_FILE, "frames_sha256")
    frames = pq.ParquetFile(pa.BufferReader(data)).read()
    if not frames.schema.equals(PREPARED_FRAMES_SCHEMA, check_metadata=False):
        frames = frames.cast(PREPARED_FRAMES_SCHEMA)
    if frames.num_rows != int(ep.meta["length"]) or frames.num_rows == 0:
        raise SessionError(
            ep.path,
            f"{frames.num_rows} frames but episode.json says {ep.meta['length']}",
            code="shards.bad_episode",
        )
    return frames


def _poses(frames: pa.Table) -> tuple[np.ndarray, np.ndarray]:
    T = pose_matrix(_fixed(frames, "wrist_position", 3), _fixed(frames, "wrist_quat_xyzw", 4))
    return T, _fixed(frames, "hand_joints", 6)


# Columns of data/frames.parquet that depend on the prepared frames alone (and the code the
# stats_key hashes); the others place the episode in the dataset and are set on every run.
CONTENT_COLUMNS: tuple[str, ...] = tuple(
    f.name for f in FRAMES_SCHEMA if f.name not in ("index", "episode_index", "task_index", "embodiment")
)


def _content(frames: pa.Table) -> pa.Table:
    """The episode's CONTENT_COLUMNS from its prepared frames."""
    state = state_from_pose(*_poses(frames))
    columns = {
        name: _list_array(state, len(STATE_NAMES)) if name == "state" else frames.column(name)
        for name in CONTENT_COLUMNS
    }
    return pa.Table.from_pydict(columns, schema=pa.schema([FRAMES_SCHEMA.field(n) for n in CONTENT_COLUMNS]))


def _placed(content: pa.Table, ep: _Episode, episode_index: int, task_index: int, start: int) -> pa.Table:
    n = content.num_rows
    placement = {
        "index": pa.array(np.arange(start, start + n, dtype=np.int64)),
        "episode_index": pa.array(np.full(n, episode_index, dtype=np.int32)),
        "task_index": pa.array(np.full(n, task_index, dtype=np.int32)),
        "embodiment": pa.array([str(ep.meta["embodiment"])] * n, type=pa.string()),
    }
    columns = {
        f.name: placement[f.name] if f.name in placement else content.column(f.name) for f in FRAMES_SCHEMA
    }
    return pa.Table.from_pydict(columns, schema=FRAMES_SCHEMA)


def _previous_content(root: Path) -> dict[str, pa.Table]:
    """stats_key -> content rows of the episodes the existing data/frames.parquet holds (empty when
    there is none, or it does not describe its rows: then every episode is read again)."""
    path = root / FRAMES_FILE
    if not path.is_file():
        return {}
    schema = pq.read_schema(path)
    blob = (schema.metadata or {}).get(FRAMES_EPISODES_METADATA.encode())
    if blob is None or not set(CONTENT_COLUMNS) <= set(schema.names):
        return {}  # an older layout (or not ours): read every episode again
    table = pq.read_table(path, columns=list(CONTENT_COLUMNS))
    rows = json.loads(blob)
    if sum(int(n) for _, n in rows) != table.num_rows:
        return {}
    out: dict[str, pa.Table] = {}
    start = 0
    for key, n in rows:
        out[str(key)] = table.slice(start, int(n))
        start += int(n)
    return out


def _episode_row(
    ep: _Episode, episode_index: int, task_index: int, start: int, keys: tuple[str, str]
) -> dict[str, Any]:
    meta, raw, quality = ep.meta, ep.meta["raw"], ep.meta["quality"]
    return {
        "episode_index": episode_index,
        "session_id": str(meta["session_id"]),
        "task_index": task_index,
        "task_name": str(meta["task_name"]),
        "embodiment": str(meta["embodiment"]),
        "scene": str(meta["scene"]),
        "length": int(meta["length"]),
        "dataset_from_index": start,
        "dataset_to_index": start + int(meta["length"]),
        "duration_s": float(meta["duration_s"]),
        "slowdown": float(meta["slowdown"]),
        "source_file": str(meta["source_file"]),
        "source_sha256": str(meta["source_sha256"]),
        "raw_fps": float(raw["camera_fps"]),
        "raw_frames": int(raw["n_frames"]),
        "raw_duration_s": float(raw["duration_s"]),
        "raw_image_width": int(raw["image_width"]),
        "raw_image_height": int(raw["image_height"]),
        "reachable_fraction": float(quality["reachable_fraction"]),
        "retarget_residual_mean": float(quality["retarget_residual_mean"]),
        "retarget_residual_max": float(quality["retarget_residual_max"]),
        "distinct_images": int(meta["distinct_images"]),
        "quality_json": json.dumps(quality, sort_keys=True, allow_nan=False),
        "images_key": keys[0],
        "stats_key": keys[1],
        "T_base_camera": _flat_matrix(meta.get("T_base_camera")),
    }


def _flat_matrix(value: Any) -> list[float] | None:
    return None if value is None else [float(x) for x in np.asarray(value, dtype=np.float64).reshape(16)]


def _feature_entry(field: pa.Field) -> dict[str, Any]:
    names: dict[str, list[str]] = {
        "wrist_position": list(POSITION_NAMES),
        "wrist_quat_xyzw": ["qx", "qy", "qz", "qw"],
        "hand_joints": list(HAND_JOINT_ORDER),
        "state": list(STATE_NAMES),
        "franka_q": list(FRANKA_Q_NAMES),
    }
    if pa.types.is_fixed_size_list(field.type):
        dtype, shape = str(field.type.value_type), [field.type.list_size]
    else:
        dtype, shape = str(field.type), []
    dtype = {"double": "float64", "bool": "bool"}.get(dtype, dtype)
    return {"dtype": dtype, "shape": shape, "names": names.get(field.name)}


# --- content keys --------------------------------------------------------------------------------
@functools.cache
def _code_sha256(*modules: ModuleType) -> str:
    """The source of the modules that make a per-episode file: editing them changes its key, so a
    cached file never outlives the code that wrote it (read once a process)."""
    digest = hashlib.sha256()
    for module in modules:
        digest.update(Path(str(module.__file__)).read_bytes())
    return digest.hexdigest()


def _key(kind: str, parts: dict[str, Any]) -> str:
    blob = json.dumps({"kind": kind, **parts}, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()


def images_key(meta: dict[str, Any], frames_per_shard: int, attributes: dict[str, Any]) -> str:
    """Content key of an episode's image array: its prepared JPEGs (the images.parquet digest of
    episode.json ``meta``), the array layout and attributes, and the writer (imagestore's code,
    zarr's version)."""
    return _key(
        "episode-images",
        {
            "images_sha256": str(meta["images_sha256"]),
            "frames_per_shard": frames_per_shard,
            "attributes": attributes,
            "writer": _code_sha256(imagestore),
            "zarr": zarr.__version__,
        },
    )


def stats_key(meta: dict[str, Any], chunking: ChunkingConfig) -> str:
    """Content key of an episode's statistic sums and frame rows: its prepared low-dimensional
    frames (the frames.parquet digest of episode.json ``meta``), the window, and the code and
    numpy that compute them."""
    return _key(
        "episode-stats",
        {
            "frames_sha256": str(meta["frames_sha256"]),
            "chunking": [chunking.proprio_horizon, chunking.action_horizon, chunking.action_start],
            "code": _code_sha256(stats, poses, geometry),
            "numpy": np.__version__,
        },
    )


# --- the output folder -----------------------------------------------------------------------------
# Entries a shard folder may hold at its top (besides temporaries of an interrupted run).
_TOP_LEVEL = ("meta", "data", IMAGES_STORE)


def _check_updatable(root: Path) -> None:
    """Only a shard folder (or an empty one) is updated in place: never delete a stranger's files."""
    foreign = sorted(p.name for p in root.iterdir() if not is_temporary(p) and p.name not in _TOP_LEVEL)
    if foreign:
        raise SessionError(
            root,
            f"not a shard folder (it holds {', '.join(foreign[:3])}); refusing to update it",
            code="shards.foreign_output",
        )
    info_path = root / INFO_FILE
    if info_path.is_file():
        try:
            fmt = json.loads(info_path.read_text()).get("format")
        except (json.JSONDecodeError, AttributeError):
            fmt = None
        if fmt != DATASET_FORMAT_NAME:
            raise SessionError(
                info_path, f"format {fmt!r} is not {DATASET_FORMAT_NAME}", code="shards.foreign_output"
            )


def _prune(folder: Path, keep: set[str]) -> None:
    """Delete every entry of ``folder`` not in ``keep`` (stale episodes, temporaries, old layouts)."""
    if not folder.is_dir():
        return
    for entry in sorted(folder.iterdir()):
        if entry.name in keep:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _write_table(table: pa.Table, path: Path, **options: Any) -> None:
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, **options)


# --- per-episode files -----------------------------------------------------------------------------
def _ensure_images(
    root: Path, ep: _Episode, key: str, config: ShardsConfig, attributes: dict[str, Any]
) -> int:
    """The episode's image array under ``key`` (written only if missing); its JPEG byte count."""
    store = root / IMAGES_STORE
    if not (store / key / "zarr.json").is_file():
        data = _verified_bytes(ep, PREPARED_IMAGES_FILE, "images_sha256")
        jpegs = pq.read_table(pa.BufferReader(data), columns=["jpeg"]).column("jpeg").to_pylist()
        if len(jpegs) != int(ep.meta["length"]):
            raise SessionError(ep.path, "image count differs from frame count", code="shards.bad_episode")
        write_episode_array(
            store, key, jpegs, frames_per_shard=config.frames_per_shard, attributes=attributes
        )
    attrs = episode_array_attributes(store, key)
    if int(attrs["frames"]) != int(ep.meta["length"]):
        raise SessionError(store / key, "image count differs from frame count", code="shards.bad_episode")
    return int(attrs["jpeg_bytes"])


def _ensure_sums(root: Path, content: pa.Table, key: str, chunking: ChunkingConfig) -> EpisodeSums:
    """The episode's statistic sums under ``key`` (computed and stored only if missing)."""
    path = root / EPISODE_STATS_DIR / f"{key}.json"
    if path.is_file():
        cached: EpisodeSums = json.loads(path.read_text())["features"]
        return cached
    sums = episode_sums(*_poses(content), chunking)
    write_json_atomic(path, {"stats_key": key, "features": sums})
    return sums


# --- build -----------------------------------------------------------------------------------------
def _image_attributes(ref: dict[str, Any]) -> dict[str, Any]:
    return {
        "codec": "jpeg",
        "color": "RGB",
        "height": int(ref["image_height"]),
        "width": int(ref["image_width"]),
        "channels": 3,
    }


def build_shards(
    episode_dirs: Sequence[Path], out_dir: Path, config: ShardsConfig = ShardsConfig()
) -> dict[str, Any]:
    """Write or update the shard folder for ``episode_dirs``; returns ``meta/info.json``'s content."""
    episodes, skipped = _load_episodes(episode_dirs)
    out_dir = Path(out_dir)
    if out_dir.is_dir():
        _check_updatable(out_dir)
        return _update(out_dir, episodes, skipped, config)
    with atomic_dir(out_dir) as tmp:  # a new folder appears whole or not at all
        return _update(tmp, episodes, skipped, config)


def _update(
    root: Path, episodes: Sequence[_Episode], skipped: list[dict[str, str]], config: ShardsConfig
) -> dict[str, Any]:
    chunking = config.chunking
    tasks, task_index = _tasks(episodes)
    ref = episodes[0].meta
    attributes = _image_attributes(ref)
    previous = _previous_content(root)
    frame_tables: list[pa.Table] = []
    rows: list[dict[str, Any]] = []
    sums: list[tuple[str, EpisodeSums]] = []
    image_keys: list[str] = []
    jpeg_bytes = 0
    start = 0
    for i, ep in enumerate(episodes):
        keys = (images_key(ep.meta, config.frames_per_shard, attributes), stats_key(ep.meta, chunking))
        content = previous.get(keys[1])
        if content is None or content.num_rows != int(ep.meta["length"]):
            content = _content(_read_frames(ep))
        jpeg_bytes += _ensure_images(root, ep, keys[0], config, attributes)
        sums.append((str(ep.meta["embodiment"]), _ensure_sums(root, content, keys[1], chunking)))
        t = task_index[str(ep.meta["task_name"])]
        frame_tables.append(_placed(content, ep, i, t, start))
        rows.append(_episode_row(ep, i, t, start, keys))
        image_keys.append(keys[0])
        start += content.num_rows
    info = _info(episodes, skipped, tasks, config, attributes, jpeg_bytes, start)
    # The rewritten files, info.json last: it is what readers open first.
    (root / "data").mkdir(exist_ok=True)
    frames_table = pa.concat_tables(frame_tables).combine_chunks()
    described = json.dumps([[row["stats_key"], row["length"]] for row in rows], separators=(",", ":"))
    frames_table = frames_table.replace_schema_metadata(
        {**(FRAMES_SCHEMA.metadata or {}), FRAMES_EPISODES_METADATA.encode(): described.encode()}
    )
    _write_table(frames_table, root / FRAMES_FILE, row_group_size=FRAMES_ROW_GROUP, **PARQUET_OPTIONS)
    _write_table(pa.Table.from_pylist(rows, schema=EPISODES_SCHEMA), root / EPISODES_FILE, **PARQUET_OPTIONS)
    _write_table(tasks, root / TASKS_FILE, **PARQUET_OPTIONS)
    write_json_atomic(root / STATS_FILE, merge_sums(sums, chunking))
    write_store_group(root / IMAGES_STORE, image_keys)
    write_json_atomic(root / INFO_FILE, info)
    # Only now that nothing names them: episodes no longer present, temporaries, older layouts.
    _prune(root, set(_TOP_LEVEL))
    _prune(root / "data", {Path(FRAMES_FILE).name})
    stats_dir = Path(EPISODE_STATS_DIR).name
    _prune(
        root / "meta",
        {Path(f).name for f in (INFO_FILE, STATS_FILE, EPISODES_FILE, TASKS_FILE)} | {stats_dir},
    )
    _prune(root / EPISODE_STATS_DIR, {f"{row['stats_key']}.json" for row in rows})
    _prune(root / IMAGES_STORE, {"zarr.json", *image_keys})
    return info


def _info(
    episodes: Sequence[_Episode],
    skipped: list[dict[str, str]],
    tasks: pa.Table,
    config: ShardsConfig,
    attributes: dict[str, Any],
    jpeg_bytes: int,
    n_frames: int,
) -> dict[str, Any]:
    chunking = config.chunking
    ref = episodes[0].meta
    per_emb = {e: [ep for ep in episodes if ep.meta["embodiment"] == e] for e in EMBODIMENTS}
    per_shard = config.frames_per_shard
    return {
        "format": DATASET_FORMAT_NAME,
        "format_version": DATASET_FORMAT_VERSION,
        "fps": float(ref["fps"]),
        "episode_order": list(EPISODE_ORDER),
        "embodiments": list(EMBODIMENTS),
        "files": {
            "frames": FRAMES_FILE,
            "episodes": EPISODES_FILE,
            "tasks": TASKS_FILE,
            "stats": STATS_FILE,
            "episode_stats": f"{EPISODE_STATS_DIR}/<stats_key>.json",
            "images": f"{IMAGES_STORE}/<images_key>",
        },
        "features": {
            **{f.name: _feature_entry(f) for f in FRAMES_SCHEMA},
            "image.rgb": {
                "dtype": "jpeg",
                "shape": [attributes["height"], attributes["width"], 3],
                "names": ["height", "width", "channel"],
            },
        },
        "image_store": {
            **attributes,
            "layout": STORE_LAYOUT,
            "frames_per_shard": per_shard,
            "shard_files": sum(-(-int(ep.meta["length"]) // per_shard) for ep in episodes),
            "jpeg_quality": ref.get("jpeg_quality"),
            "bytes": jpeg_bytes,  # JPEG bytes in total
        },
        "chunking": {
            "proprio_horizon": chunking.proprio_horizon,
            "action_horizon": chunking.action_horizon,
            "action_start": chunking.action_start,
        },
        "hand_names": list(HAND_NAMES),
        "skipped_sessions": skipped,
        "totals": {
            "episodes": len(episodes),
            "frames": n_frames,
            "tasks": tasks.num_rows,
            "skipped_sessions": len(skipped),
            **{f"{e}_episodes": len(per_emb[e]) for e in EMBODIMENTS},
            **{f"{e}_frames": int(sum(int(ep.meta["length"]) for ep in per_emb[e])) for e in EMBODIMENTS},
        },
    }
