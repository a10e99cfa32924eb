"""The export's per-episode stats as LeRobot's own editing and merging tools read and check them.

LeRobot 0.4.4 (``src/lerobot/datasets/dataset_tools.py``, used by ``lerobot-edit-dataset``
delete_episodes / split and by ``aggregate.py``'s merge) reads an episode's row of
``meta/episodes/*.parquet``, takes every ``stats/<feature>/<stat>`` column as a numpy array (image
and video stats reshaped to (3, 1, 1)) and passes the list to ``compute_stats.aggregate_stats``.
Its ``_assert_type_and_shape`` calls ``_validate_stat_value`` on every value: a numpy array (not
None), at least one dimension, ``count`` of shape (1,), and every other stat of a feature whose key
contains "image" of shape (3, 1, 1). ``aggregate_feature_stats`` then pools them: min of mins, max of
maxes, count-weighted means and variances (the parallel algorithm), count-weighted quantiles.

LeRobot is not a dependency (tests/interop/lerobot_interop.sh runs the real one), so those checks
are restated here from its source, and made stricter: every stat of the feature's own shape, finite,
``count`` the episode's length. Policies get every ``observation.*`` / ``action*`` feature that is
not a camera as an input (``datasets/utils.py`` ``dataset_to_policy_features``): those must be
finite on every frame.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

from motiontrans.lerobot import layout as L
from motiontrans.lerobot.export import FRANKA_KEY, FRANKA_VALID_KEY, ExportConfig, export_lerobot

Stats = dict[str, dict[str, Any]]


def _validate_stat_value(value: Any, key: str, feature_key: str) -> None:
    """compute_stats._validate_stat_value of LeRobot 0.4.4, word for word in its checks."""
    if not isinstance(value, np.ndarray):
        raise ValueError(
            f"Stats must be composed of numpy array, but key '{key}' of feature '{feature_key}' "
            f"is of type '{type(value)}' instead."
        )
    if value.ndim == 0:
        raise ValueError("Number of dimensions must be at least 1, and is 0 instead.")
    if key == "count" and value.shape != (1,):
        raise ValueError(f"Shape of 'count' must be (1), but is {value.shape} instead.")
    if "image" in feature_key and key != "count" and value.shape != (3, 1, 1):
        raise ValueError(f"Shape of quantile '{key}' must be (3,1,1), but is {value.shape} instead.")


def _assert_type_and_shape(stats_list: list[Stats]) -> None:
    for stats in stats_list:
        for feature_key, feature_stats in stats.items():
            for stat_key, stat_value in feature_stats.items():
                _validate_stat_value(stat_value, stat_key, feature_key)


def _aggregate_feature_stats(stats_ft_list: list[dict[str, Any]]) -> dict[str, Any]:
    """compute_stats.aggregate_feature_stats of LeRobot 0.4.4."""
    means = np.stack([s["mean"] for s in stats_ft_list])
    variances = np.stack([s["std"] ** 2 for s in stats_ft_list])
    counts = np.stack([s["count"] for s in stats_ft_list])
    total_count = counts.sum(axis=0)
    while counts.ndim < means.ndim:
        counts = np.expand_dims(counts, axis=-1)
    total_mean = (means * counts).sum(axis=0) / total_count
    total_variance = ((variances + (means - total_mean) ** 2) * counts).sum(axis=0) / total_count
    out = {
        "min": np.min(np.stack([s["min"] for s in stats_ft_list]), axis=0),
        "max": np.max(np.stack([s["max"] for s in stats_ft_list]), axis=0),
        "mean": total_mean,
        "std": np.sqrt(total_variance),
        "count": total_count,
    }
    for q in (k for k in stats_ft_list[0] if k.startswith("q") and k[1:].isdigit()):
        out[q] = (np.stack([s[q] for s in stats_ft_list]) * counts).sum(axis=0) / total_count
    return out


def _aggregate_stats(stats_list: list[Stats]) -> Stats:
    """compute_stats.aggregate_stats of LeRobot 0.4.4: check, then pool feature by feature."""
    _assert_type_and_shape(stats_list)
    keys = {key for stats in stats_list for key in stats}
    return {k: _aggregate_feature_stats([s[k] for s in stats_list if k in s]) for k in keys}


def _episode_stats(root: Path, features: dict[str, Any]) -> list[Stats]:
    """Every episode's stats as dataset_tools reads them (pandas row -> numpy arrays; a null cell
    stays None, which is what LeRobot then refuses)."""
    rows = pq.read_table(root / L.episodes_path(0, 0)).to_pylist()
    out: list[Stats] = []
    for row in rows:
        stats: Stats = {}
        for column, value in row.items():
            parts = column.split("/")
            if parts[0] != L.STATS_PREFIX or len(parts) != 3:
                continue
            _, feature, stat = parts
            array = None if value is None else np.asarray(value)
            if array is not None and features[feature]["dtype"] in ("image", "video") and stat != "count":
                array = array.astype(np.float64).reshape(3, 1, 1)
            stats.setdefault(feature, {})[stat] = array
        out.append(stats)
    return out


def _export(make_shards: Callable[..., Path], tmp_path: Path, config: ExportConfig) -> tuple[Path, dict]:
    out = tmp_path / "lerobot"
    export_lerobot(make_shards(), out, config)
    return out, json.loads((out / L.INFO_PATH).read_text())


CONFIGS = [
    pytest.param(ExportConfig(), id="default"),
    pytest.param(ExportConfig(include_franka_q=True), id="franka_q"),
    pytest.param(ExportConfig(images="video", include_franka_q=True), id="video+franka_q"),
]


@pytest.mark.parametrize("config", CONFIGS)
def test_every_episode_stat_passes_lerobots_checks_with_the_features_shape(
    make_shards: Callable[..., Path], tmp_path: Path, config: ExportConfig
) -> None:
    root, info = _export(make_shards, tmp_path, config)
    features = info["features"]
    stats_list = _episode_stats(root, features)
    _assert_type_and_shape(stats_list)  # what lerobot-edit-dataset refused on the old export
    lengths = pq.read_table(root / L.episodes_path(0, 0)).column("length").to_pylist()
    stats_features = {k for k, f in features.items() if f["dtype"] != L.STRING_DTYPE}
    for stats, length in zip(stats_list, lengths, strict=True):
        assert set(stats) == stats_features  # every numeric feature, in every episode
        for key, feature_stats in stats.items():
            dtype = features[key]["dtype"]
            shape = (3, 1, 1) if dtype in ("image", "video") else tuple(features[key]["shape"])
            assert sorted(feature_stats) == sorted(
                ["min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"]
            )
            assert feature_stats["count"].tolist() == [length]
            for name, value in feature_stats.items():
                if name != "count":
                    assert value.shape == shape, (key, name)
                    assert value.dtype == np.float64 and np.isfinite(value).all(), (key, name)


@pytest.mark.parametrize("config", CONFIGS)
def test_lerobots_aggregate_of_the_episode_stats_is_the_exports_stats(
    make_shards: Callable[..., Path], tmp_path: Path, config: ExportConfig
) -> None:
    root, info = _export(make_shards, tmp_path, config)
    stats_list = _episode_stats(root, info["features"])
    pooled = _aggregate_stats(stats_list)
    written = json.loads((root / L.STATS_PATH).read_text())
    assert set(written) == set(pooled)
    for key, stats in pooled.items():
        assert written[key]["count"] == [info["total_frames"]]
        assert np.array_equal(np.asarray(written[key]["min"]), stats["min"]), key
        assert np.array_equal(np.asarray(written[key]["max"]), stats["max"]), key
        np.testing.assert_allclose(np.asarray(written[key]["mean"]), stats["mean"], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.asarray(written[key]["std"]), stats["std"], rtol=1e-9, atol=1e-12)
    # and after deleting an episode (what delete_episodes and split aggregate): still numbers
    rest = _aggregate_stats(stats_list[1:])
    assert all(np.isfinite(v).all() for stats in rest.values() for v in stats.values())


@pytest.mark.parametrize("config", CONFIGS)
def test_no_policy_input_holds_nan(
    make_shards: Callable[..., Path], tmp_path: Path, config: ExportConfig
) -> None:
    root, info = _export(make_shards, tmp_path, config)
    data = pq.read_table(root / L.data_path(0, 0))
    inputs = [
        k
        for k, f in info["features"].items()
        if f["dtype"] not in ("image", "video") and k.startswith(("observation", "action"))
    ]
    expected = ["observation.state", "action"] + ([FRANKA_KEY] if config.include_franka_q else [])
    assert sorted(inputs) == sorted(expected)
    for key in inputs:
        values = data.column(key).combine_chunks().flatten().to_numpy()
        assert np.isfinite(values).all(), key


def test_franka_q_is_left_out_by_default(make_shards: Callable[..., Path], tmp_path: Path) -> None:
    root, info = _export(make_shards, tmp_path, ExportConfig())
    assert FRANKA_KEY not in info["features"] and FRANKA_VALID_KEY not in info["features"]
    data = pq.read_table(root / L.data_path(0, 0))
    assert FRANKA_KEY not in data.column_names and FRANKA_VALID_KEY not in data.column_names
    meta = json.loads((root / L.MOTIONTRANS_META_PATH).read_text())
    assert meta["franka_q"] is None


def test_included_franka_q_declares_its_fill_and_mask(
    make_shards: Callable[..., Path], tmp_path: Path
) -> None:
    shards = make_shards()
    root = tmp_path / "lerobot"
    export_lerobot(shards, root, ExportConfig(include_franka_q=True))
    info = json.loads((root / L.INFO_PATH).read_text())
    assert info["features"][FRANKA_KEY]["info"] == {
        "fill_value": 0.0,
        "filled_frames": "human (no arm): the fill value, and franka_q_valid 0",
        "mask": FRANKA_VALID_KEY,
    }
    assert info["features"][FRANKA_VALID_KEY] == {"dtype": "float32", "shape": [1], "names": None}
    data = pq.read_table(root / L.data_path(0, 0))
    frames = pq.read_table(shards / "data/frames.parquet")
    robot = np.asarray(frames.column("embodiment").to_pylist()) == "robot"
    arm = data.column(FRANKA_KEY).combine_chunks().flatten().to_numpy().reshape(-1, 7)
    shard_arm = np.asarray([q for q in frames.column("franka_q").to_pylist() if q is not None])
    assert arm[robot].tobytes() == shard_arm.tobytes()  # bit for bit on robot frames
    assert np.array_equal(arm[~robot], np.zeros(((~robot).sum(), 7)))
    valid = np.asarray(data.column(FRANKA_VALID_KEY).to_numpy())
    assert valid.dtype == np.float32 and valid.tolist() == robot.astype(np.float32).tolist()
    meta = json.loads((root / L.MOTIONTRANS_META_PATH).read_text())
    assert meta["layout_version"] == 3
    assert meta["franka_q"]["human_frames"] == "0.0 (a human episode has no arm); franka_q_valid is 0"
    again = tmp_path / "again"
    export_lerobot(shards, again, ExportConfig(include_franka_q=True))
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        assert path.read_bytes() == (again / path.relative_to(root)).read_bytes(), path
