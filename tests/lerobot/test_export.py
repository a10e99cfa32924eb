"""export-lerobot: the LeRobot v3.0 layout, checked against the documented spec with pyarrow, and
against the shards it comes from (row counts, shapes, tasks, stats, bytes)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import av
import numpy as np
import pyarrow.parquet as pq
import pytest

from motiontrans.dataset.imagestore import ImageStoreReader
from motiontrans.dataset.schema import STATE_NAMES
from motiontrans.dataset.stats import summarize
from motiontrans.errors import SessionError
from motiontrans.lerobot import layout as L
from motiontrans.lerobot.export import (
    ExportConfig,
    _file_groups,
    _hist_quantile,
    export_lerobot,
    next_state_actions,
)

KEY = "observation.images.zed_left"


def _fixed(table, name: str, width: int) -> np.ndarray:
    return table.column(name).combine_chunks().flatten().to_numpy().reshape(-1, width)


@pytest.fixture
def shards(make_shards: Callable[..., Path]) -> Path:
    return make_shards()


def test_jpeg_export_agrees_with_the_shards(shards: Path, tmp_path: Path) -> None:
    out = tmp_path / "lerobot"
    export_lerobot(shards, out, ExportConfig())
    info = json.loads((out / L.INFO_PATH).read_text())
    frames = pq.read_table(shards / "data/frames.parquet")
    episodes = pq.read_table(shards / "meta/episodes.parquet")
    shard_tasks = pq.read_table(shards / "meta/tasks.parquet")
    n = frames.num_rows

    assert list(info) == list(L.INFO_KEYS)
    assert info["codebase_version"] == "v3.0"
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (5, n, 3)
    assert info["splits"] == {"train": "0:5"}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] is None
    assert info["fps"] == 10 and info["chunks_size"] == 1000
    features = info["features"]
    assert features["observation.state"] == {"dtype": "float64", "shape": [15], "names": list(STATE_NAMES)}
    assert features["action"]["shape"] == [15]
    assert features[KEY] == {"dtype": "image", "shape": [32, 32, 3], "names": ["height", "width", "channels"]}
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert features[key] == L.DEFAULT_FEATURES[key]

    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    assert data.num_rows == n
    assert str(data.schema.field(KEY).type) == "struct<bytes: binary, path: string>"
    state = _fixed(frames, "state", 15)
    assert _fixed(data, "observation.state", 15).tobytes() == state.tobytes()  # bit for bit
    ends = np.asarray(episodes.column("dataset_to_index").to_numpy())
    assert np.array_equal(_fixed(data, "action", 15), next_state_actions(state, ends))
    images = ImageStoreReader(shards / "images.zarr")
    column = data.column(KEY).to_pylist()
    assert all(column[i]["bytes"] == bytes(images.get(i)) for i in range(n))  # JPEG as it is
    assert data.column("index").to_pylist() == list(range(n))
    assert data.column("embodiment").to_pylist() == frames.column("embodiment").to_pylist()
    weights = np.asarray(data.column("cotrain_weight").to_numpy(), dtype=np.float64)
    assert weights.mean() == pytest.approx(1.0, abs=1e-6)

    tasks = pq.read_table(out / L.DEFAULT_TASKS_PATH)
    assert tasks.column_names == ["task_index", "task"]
    assert tasks.column("task").to_pylist() == shard_tasks.column("prompt").to_pylist()
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]

    meta = pq.read_table(out / L.episodes_path(0, 0))
    for column_name in L.EPISODE_COLUMNS:
        assert column_name in meta.column_names
    assert meta.column("length").to_pylist() == episodes.column("length").to_pylist()
    assert meta.column("dataset_from_index").to_pylist() == episodes.column("dataset_from_index").to_pylist()
    prompts = shard_tasks.column("prompt").to_pylist()
    assert meta.column("tasks").to_pylist() == [
        [prompts[t]] for t in episodes.column("task_index").to_pylist()
    ]
    first = meta.slice(0, 1).to_pylist()[0]
    lo, hi = first["dataset_from_index"], first["dataset_to_index"]
    assert first["stats/observation.state/max"] == summarize(state[lo:hi])["max"]
    assert first["stats/observation.state/count"] == [hi - lo]

    stats = json.loads((out / L.STATS_PATH).read_text())
    expected = summarize(state)
    for name in ("min", "max", "mean", "std", "q01", "q10", "q50", "q90", "q99"):
        assert stats["observation.state"][name] == expected[name]
    assert stats["observation.state"]["count"] == [n]
    assert np.array(stats[KEY]["mean"]).shape == (3, 1, 1)
    assert all(0.0 <= v <= 1.0 for v in np.ravel(stats[KEY]["q50"]))

    again = tmp_path / "again"
    export_lerobot(shards, again, ExportConfig())
    for path in sorted(p for p in out.rglob("*") if p.is_file()):
        assert path.read_bytes() == (again / path.relative_to(out)).read_bytes(), path


def test_video_export_writes_av1_files_the_episodes_point_into(shards: Path, tmp_path: Path) -> None:
    out = tmp_path / "lerobot"
    info = export_lerobot(shards, out, ExportConfig(images="video"))
    assert info["video_path"] == L.DEFAULT_VIDEO_PATH
    assert info["features"][KEY]["dtype"] == "video"
    assert info["features"][KEY]["info"]["video.codec"] == "av1"
    data = pq.read_table(out / "data/chunk-000/file-000.parquet")
    assert KEY not in data.column_names
    video = out / L.video_path(KEY, 0, 0)
    with av.open(str(video)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name in ("libdav1d", "av1", "libaom-av1")
        decoded = sum(1 for _ in container.decode(stream))
    assert decoded == info["total_frames"]
    meta = pq.read_table(out / L.episodes_path(0, 0)).to_pylist()
    assert meta[0][f"videos/{KEY}/from_timestamp"] == 0.0
    assert meta[1][f"videos/{KEY}/from_timestamp"] == meta[0]["length"] / 10
    assert meta[-1][f"videos/{KEY}/to_timestamp"] == info["total_frames"] / 10


def test_files_take_whole_episodes_and_roll_over_into_chunks() -> None:
    # 3 episodes of 3, 4 and 5 frames at 0.6 MB a frame, 1 MB files: one file an episode (an
    # episode over the limit still gets a file of its own), 2 files a chunk
    groups = _file_groups(np.array([3, 4, 5]), np.full(12, 600_000), 1)
    assert [(g.episodes, g.start, g.stop) for g in groups] == [((0,), 0, 3), ((1,), 3, 7), ((2,), 7, 12)]
    assert [L.chunk_file(g.number, 2) for g in groups] == [(0, 0), (0, 1), (1, 0)]
    assert [g.episodes for g in _file_groups(np.array([3, 4, 5]), np.full(12, 1000), 1)] == [(0, 1, 2)]


def test_a_folder_without_shard_meta_is_refused_in_one_line(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(SessionError) as caught:
        export_lerobot(tmp_path / "empty", tmp_path / "out", ExportConfig())
    message = str(caught.value)
    assert "\n" not in message and "meta/info.json" in message
    assert not (tmp_path / "out").exists()


def test_image_quantiles_from_histograms_equal_numpys() -> None:
    rng = np.random.default_rng(3)
    values = rng.integers(0, 256, 997)
    counts = np.bincount(values, minlength=256)
    for q in (0.0, 0.01, 0.1, 0.5, 0.9, 0.99, 1.0):
        assert _hist_quantile(counts, q) == pytest.approx(float(np.quantile(values, q)), abs=1e-12)
