"""The shard format: layout, tables, image store, determinism, atomicity."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from motiontrans.dataset import imagestore
from motiontrans.dataset.imagestore import (
    ImageStoreReader,
    read_episode_ends,
    read_with_zarr,
    store_episode_keys,
)
from motiontrans.dataset.prepare import PrepareConfig, read_prepared_jpegs
from motiontrans.dataset.schema import (
    DATASET_FORMAT_VERSION,
    EPISODES_SCHEMA,
    FRAMES_SCHEMA,
    STATE_NAMES,
    TASKS_SCHEMA,
)
from motiontrans.dataset.shards import build_shards, discover_episodes
from motiontrans.errors import SessionError
from motiontrans.geometry import pose_matrix


def files_of(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def fixed(table: pa.Table, name: str, width: int) -> np.ndarray:
    return table.column(name).combine_chunks().flatten().to_numpy().reshape(-1, width)


def test_layout_and_tables(make_shards: Callable[..., Path]) -> None:
    root = make_shards()
    names = set(files_of(root))
    for required in (
        "meta/info.json",
        "meta/stats.json",
        "meta/episodes.parquet",
        "meta/tasks.parquet",
        "data/frames.parquet",
        "images.zarr/zarr.json",
    ):
        assert required in names
    episodes_keys = pq.read_table(root / "meta/episodes.parquet", columns=["images_key", "stats_key"])
    image_keys = episodes_keys.column("images_key").to_pylist()
    stat_keys = episodes_keys.column("stats_key").to_pylist()
    assert store_episode_keys(root / "images.zarr") == image_keys
    # exactly the meta files, one image array (one shard file) and one sums file per episode
    assert names == {
        "meta/info.json",
        "meta/stats.json",
        "meta/episodes.parquet",
        "meta/tasks.parquet",
        "data/frames.parquet",
        "images.zarr/zarr.json",
        *(f"images.zarr/{k}/{f}" for k in image_keys for f in ("zarr.json", "c/0")),
        *(f"meta/episode_stats/{k}.json" for k in stat_keys),
    }
    assert len(set(image_keys)) == len(set(stat_keys)) == 5
    info = json.loads((root / "meta/info.json").read_text())
    assert info["format_version"] == DATASET_FORMAT_VERSION and info["fps"] == 10.0
    # lengths: 31 raw @30 Hz -> 23 steps, 22 -> 16, 18 -> 13; robot 21 @20 Hz -> 11, 15 -> 8
    assert info["totals"] == {
        "episodes": 5,
        "frames": 71,
        "tasks": 3,
        "skipped_sessions": 0,
        "human_episodes": 3,
        "robot_episodes": 2,
        "human_frames": 52,
        "robot_frames": 19,
    }
    assert info["features"]["state"] == {"dtype": "float64", "shape": [15], "names": list(STATE_NAMES)}
    assert info["features"]["image.rgb"]["shape"] == [32, 32, 3]

    episodes = pq.read_table(root / "meta/episodes.parquet")
    assert episodes.schema.equals(EPISODES_SCHEMA, check_metadata=False)
    ep = episodes.to_pydict()
    # sorted by (embodiment, task, session id), whatever order the sessions were made in
    assert ep["session_id"] == ["h-a", "h-b", "h-c", "r-b", "r-a"]
    assert ep["length"] == [23, 16, 13, 8, 11]
    assert ep["dataset_from_index"] == [0, 23, 39, 52, 60]
    assert ep["dataset_to_index"] == [23, 39, 52, 60, 71]
    np.testing.assert_array_equal(read_episode_ends(root / "images.zarr"), [23, 39, 52, 60, 71])
    assert ep["slowdown"] == [2.25, 2.25, 2.25, 1.0, 1.0]
    assert json.loads(ep["quality_json"][0])["ingest"]["quality"] == {
        "dropped_frames": 0,
        "repaired_timestamps": 0,
    }

    tasks = pq.read_table(root / "meta/tasks.parquet")
    assert tasks.schema.equals(TASKS_SCHEMA, check_metadata=False)
    assert tasks.to_pydict() == {
        "task_index": [0, 1, 2],
        "task_name": ["pick_cup", "place_box", "wipe_table"],
        "prompt": ["pick cup", "place box", "wipe table"],
        "embodiment": ["human+robot", "robot", "human"],
        "human_episodes": [2, 0, 1],
        "robot_episodes": [1, 1, 0],
    }
    assert ep["task_index"] == [0, 0, 2, 0, 1]

    frames = pq.read_table(root / "data/frames.parquet")
    assert frames.schema.equals(FRAMES_SCHEMA, check_metadata=False)
    np.testing.assert_array_equal(frames.column("index").to_numpy(), np.arange(71))
    T = pose_matrix(fixed(frames, "wrist_position", 3), fixed(frames, "wrist_quat_xyzw", 4))
    state = fixed(frames, "state", 15)
    np.testing.assert_array_equal(state[:, :3], T[:, :3, 3])
    np.testing.assert_array_equal(state[:, 3:9], T[:, :2, :3].reshape(-1, 6))
    np.testing.assert_array_equal(state[:, 9:], fixed(frames, "hand_joints", 6))


def test_images_are_the_prepared_jpeg_bytes(tmp_path: Path, make_shards: Callable[..., Path]) -> None:
    root = make_shards(frames_per_shard=16)  # episodes of 23, 16, 13, 8, 11 frames -> 6 shard files
    assert len(list((root / "images.zarr").glob("*/c/*"))) == 6
    assert json.loads((root / "meta/info.json").read_text())["image_store"]["shard_files"] == 6
    reader = ImageStoreReader(root / "images.zarr")
    assert reader.n_files == 6
    expected = []
    for sid in ["h-a", "h-b", "h-c", "r-b", "r-a"]:
        expected.extend(read_prepared_jpegs(tmp_path / "prepared" / sid).to_pylist())
    assert len(reader) == len(expected) == 71
    for i, jpeg in enumerate(expected):
        assert bytes(reader.get(i)) == jpeg
    for i in (0, 15, 16, 22, 23, 70):  # any zarr 3 reader sees the same bytes
        assert read_with_zarr(root / "images.zarr", i) == expected[i]
    with pytest.raises(IndexError):
        reader.get(71)


def test_corrupt_shard_index_is_detected(make_shards: Callable[..., Path]) -> None:
    root = make_shards()
    shard = root / "images.zarr" / store_episode_keys(root / "images.zarr")[2] / "c/0"
    data = bytearray(shard.read_bytes())
    data[-10] ^= 0xFF
    shard.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="checksum"):
        ImageStoreReader(root / "images.zarr")


def test_same_inputs_give_byte_identical_shards(
    tmp_path: Path,
    make_prepared: Callable[..., Path],
    default_sessions: tuple[tuple[str, str, str, int], ...],
) -> None:
    sessions = list(enumerate(default_sessions))
    dirs = [make_prepared(sid, kind=k, task=t, n_frames=n, seed=i) for i, (sid, k, t, n) in sessions]
    build_shards(dirs, tmp_path / "a")
    build_shards(list(reversed(dirs)), tmp_path / "b")
    a, b = files_of(tmp_path / "a"), files_of(tmp_path / "b")
    assert a.keys() == b.keys() and a == b
    # and re-preparing the same sessions gives the same episode bytes
    again = [
        make_prepared(sid, kind=k, task=t, n_frames=n, seed=i, root=tmp_path / "prepared2")
        for i, (sid, k, t, n) in sessions
    ]
    for first, second in zip(dirs, again, strict=True):
        assert files_of(first) == files_of(second)


def test_a_new_folder_appears_whole_or_not_at_all(
    tmp_path: Path, make_shards: Callable[..., Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    make_shards()
    dirs = discover_episodes([tmp_path / "prepared"])

    def crash(*args: object, **kwargs: object) -> None:
        raise RuntimeError("disk full")

    monkeypatch.setattr("motiontrans.dataset.shards.write_episode_array", crash)
    with pytest.raises(RuntimeError):
        build_shards(dirs, tmp_path / "fresh")  # nothing appears under the final name
    assert not (tmp_path / "fresh").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp leftovers


def test_duplicate_and_inconsistent_episodes_are_refused(
    tmp_path: Path, make_prepared: Callable[..., Path]
) -> None:
    a = make_prepared("s1", root=tmp_path / "p1")
    b = make_prepared("s1", root=tmp_path / "p2")
    with pytest.raises(SessionError) as info:
        build_shards([a, b], tmp_path / "out")
    assert info.value.code == "shards.duplicate" and info.value.session_id == "s1"
    c = make_prepared("s2", config=PrepareConfig(image_width=16, image_height=16))
    with pytest.raises(SessionError) as info:
        build_shards([a, c], tmp_path / "out")
    assert info.value.code == "shards.inconsistent" and "image_width" in str(info.value)
    d = make_prepared("s3", task="pick_cup", prompt="grab the cup")
    e = make_prepared("s4", task="pick_cup", prompt="pick up the cup")
    with pytest.raises(SessionError, match="prompt"):
        build_shards([d, e], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_discover_accepts_episode_folders_and_folders_of_them(
    tmp_path: Path, make_prepared: Callable[..., Path]
) -> None:
    a = make_prepared("s1")
    make_prepared("s2")
    assert discover_episodes([tmp_path / "prepared"]) == [tmp_path / "prepared/s1", tmp_path / "prepared/s2"]
    assert discover_episodes([a]) == [a]
    with pytest.raises(SessionError):
        discover_episodes([tmp_path / "nope"])


def test_image_store_layout_check_rejects_other_arrays(tmp_path: Path) -> None:
    import zarr

    zarr.open_group(str(tmp_path / "s.zarr"), mode="w", zarr_format=3)
    zarr.create_array(str(tmp_path / "s.zarr/ep"), shape=(4,), chunks=(2,), dtype="uint8")
    with pytest.raises(ValueError, match="not a motiontrans-episode-arrays image store"):
        imagestore.ImageStoreReader(tmp_path / "s.zarr")
    imagestore.write_store_group(tmp_path / "s.zarr", ["ep"])
    with pytest.raises(ValueError, match="variable-length"):
        imagestore.ImageStoreReader(tmp_path / "s.zarr")


def test_robot_episodes_keep_franka_q_and_t_base_camera(
    tmp_path: Path, make_shards: Callable[..., Path]
) -> None:
    from motiontrans.recording.schema import FRANKA_JOINTS
    from motiontrans.testing.dataset import franka_q, robot_base_camera

    root = make_shards()
    info = json.loads((root / "meta/info.json").read_text())
    assert info["features"]["franka_q"] == {"dtype": "float64", "shape": [7], "names": list(FRANKA_JOINTS)}
    episodes = pq.read_table(root / "meta/episodes.parquet").to_pydict()
    frames = pq.read_table(root / "data/frames.parquet").to_pydict()
    for e, sid in enumerate(episodes["session_id"]):
        rows = range(episodes["dataset_from_index"][e], episodes["dataset_to_index"][e])
        arm = [frames["franka_q"][i] for i in rows]
        if episodes["embodiment"][e] == "human":  # a human episode has neither
            assert episodes["T_base_camera"][e] is None and arm == [None] * len(rows)
            continue
        seed = {"r-a": 3, "r-b": 4}[sid]  # the factory's seed: the session's place in DEFAULT_SESSIONS
        assert episodes["T_base_camera"][e] == robot_base_camera(seed).reshape(-1).tolist()
        # 20 Hz raw, 10 fps policy: step k samples raw sample 2k exactly
        raw = franka_q(2 * len(rows), 20.0, seed=seed)
        assert np.asarray(arm).tobytes() == raw[::2][: len(rows)].tobytes()
