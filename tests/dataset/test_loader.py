"""The training loader: sample contents, padding, normalisation, ablation switches, batching."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from motiontrans.config import from_mapping
from motiontrans.dataset.chunking import ChunkingConfig
from motiontrans.dataset.images import decode_rgb_into
from motiontrans.dataset.imagestore import ImageStoreReader
from motiontrans.dataset.loader import LoaderConfig, ShardDataset, ThreadedLoader, make_dataloader
from motiontrans.dataset.schema import DATASET_FORMAT_VERSION
from motiontrans.errors import ConfigError, SessionError
from motiontrans.geometry import pose_matrix

RAW = {"normalizer": "identity"}  # un-normalised outputs for exact checks


@pytest.fixture
def shards(make_shards: Callable[..., Path]) -> Path:
    return make_shards()


def frame_arrays(root: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = pq.read_table(root / "data/frames.parquet").to_pydict()
    T = pose_matrix(np.asarray(t["wrist_position"]), np.asarray(t["wrist_quat_xyzw"]))
    return T, np.asarray(t["hand_joints"]), np.asarray(t["state"])


def expected_state(T: np.ndarray, hand: np.ndarray) -> np.ndarray:
    return np.concatenate([T[:3, 3], T[:2, :3].ravel(), hand])


def test_sample_keys_shapes_and_exact_relative_values(shards: Path) -> None:
    ds = ShardDataset(shards, from_mapping(LoaderConfig, RAW))
    T, hand, _ = frame_arrays(shards)
    s = ds[5]  # episode h-a (rows 0..22), current step 5
    assert s["image"].shape == (1, 3, 32, 32) and s["image"].dtype == torch.uint8
    assert s["proprio"].shape == (2, 15) and s["action"].shape == (16, 15)
    assert s["proprio"].dtype == torch.float32
    assert int(s["task_index"]) == 0 and int(s["embodiment"]) == 0 and int(s["index"]) == 5
    inv = np.linalg.inv(T[5])
    for j, row in enumerate(range(6, 22)):  # actions t+1 .. t+16
        np.testing.assert_allclose(s["action"][j].numpy(), expected_state(inv @ T[row], hand[row]), atol=1e-6)
    np.testing.assert_allclose(s["proprio"][0].numpy(), expected_state(inv @ T[4], hand[4]), atol=1e-6)
    np.testing.assert_allclose(s["proprio"][1].numpy(), [0, 0, 0, 1, 0, 0, 0, 1, 0, *hand[5]], atol=1e-6)
    assert not s["action_is_pad"].any() and not s["proprio_is_pad"].any()
    # the image is the current step's JPEG, decoded
    rgb = np.empty((32, 32, 3), np.uint8)
    decode_rgb_into(ImageStoreReader(shards / "images.zarr").get(5), rgb)
    np.testing.assert_array_equal(s["image"][0].permute(1, 2, 0).numpy(), rgb)


def test_padding_at_both_episode_edges(shards: Path) -> None:
    ds = ShardDataset(shards, from_mapping(LoaderConfig, RAW))
    first = ds[23]  # first step of episode h-b (rows 23..38)
    np.testing.assert_array_equal(first["proprio_is_pad"].numpy(), [True, False])
    np.testing.assert_array_equal(first["proprio"][0].numpy(), first["proprio"][1].numpy())  # edge repeated
    # 16 steps in the episode: t+1 .. t+15 exist, t+16 is past the end
    np.testing.assert_array_equal(first["action_is_pad"].numpy(), [False] * 15 + [True])
    near_end = ds[36]  # 2 steps before the end: actions t+1, t+2 exist, the rest padded
    np.testing.assert_array_equal(near_end["action_is_pad"].numpy(), [False, False] + [True] * 14)
    np.testing.assert_array_equal(near_end["action"][2].numpy(), near_end["action"][15].numpy())
    np.testing.assert_array_equal(near_end["action"][1].numpy(), near_end["action"][2].numpy())
    last = ds[38]
    assert last["action_is_pad"].all()
    np.testing.assert_allclose(
        last["action"][:, :9].numpy(), np.tile([0, 0, 0, 1, 0, 0, 0, 1, 0], (16, 1)), atol=1e-6
    )
    np.testing.assert_array_equal(ds[0]["image_is_pad"].numpy(), [False])


def test_batch_equals_the_single_samples(shards: Path) -> None:
    ds = ShardDataset(shards, LoaderConfig(image_history=2))
    idx = [0, 23, 70, 5, 38]
    batch = ds[idx]
    assert batch["image"].shape == (5, 2, 3, 32, 32)
    for b, i in enumerate(idx):
        single = ds[i]
        for key, value in single.items():
            torch.testing.assert_close(batch[key][b], value, rtol=0, atol=0)
    np.testing.assert_array_equal(ds[0]["image_is_pad"].numpy(), [True, False])


def test_absolute_pose_ablation(shards: Path) -> None:
    ds = ShardDataset(shards, LoaderConfig(pose="absolute", normalizer="identity"))
    _, _, state = frame_arrays(shards)
    s = ds[10]
    np.testing.assert_allclose(s["proprio"].numpy(), state[9:11], atol=1e-6)
    # episode h-a ends at row 22: later steps repeat it
    np.testing.assert_allclose(s["action"].numpy(), state[np.minimum(np.arange(11, 27), 22)], atol=1e-6)


def test_minmax_normalisation_unified_and_per_embodiment(shards: Path) -> None:
    raw = ShardDataset(shards, from_mapping(LoaderConfig, RAW))[np.arange(71)]
    for scope, rows in (("unified", slice(None)), ("per_embodiment", slice(0, 52))):
        ds = ShardDataset(shards, LoaderConfig(normalizer="minmax", stats_scope=scope))
        batch = ds[np.arange(71)]
        valid = ~batch["action_is_pad"][rows].numpy()
        action = batch["action"][rows].numpy()[valid]
        # positions and hand joints span [-1, 1] exactly over the valid steps (human rows: human stats)
        for dim in (*range(3), *range(9, 15)):
            assert action[:, dim].min() == pytest.approx(-1.0, abs=1e-5)
            assert action[:, dim].max() == pytest.approx(1.0, abs=1e-5)
        # rot6d left as is
        np.testing.assert_allclose(action[:, 3:9], raw["action"][rows].numpy()[valid][:, 3:9], atol=1e-6)
        back = ds.action_normalizer.unnormalize(
            batch["action"].numpy().astype(np.float64), batch["embodiment"].numpy()
        )
        np.testing.assert_allclose(back, raw["action"].numpy(), atol=1e-5)


def test_zscore_normalisation(shards: Path) -> None:
    ds = ShardDataset(shards, LoaderConfig(normalizer="zscore", normalize_rot6d=True))
    batch = ds[np.arange(71)]
    action = batch["action"].numpy()[~batch["action_is_pad"].numpy()]
    np.testing.assert_allclose(action.mean(axis=0), 0.0, atol=1e-5)
    np.testing.assert_allclose(action.std(axis=0), 1.0, atol=1e-4)


def test_task_subsets_and_single_embodiment(shards: Path) -> None:
    ds = ShardDataset(shards, LoaderConfig(tasks=("pick_cup",)))
    assert len(ds) == 23 + 16 + 8 and set(ds.sample_task.tolist()) == {0}
    human = ShardDataset(shards, LoaderConfig(embodiments=("human",)))
    assert len(human) == 52 and set(human.sample_embodiment.tolist()) == {0}
    np.testing.assert_allclose(human.sample_weight, 1.0)
    robot = ShardDataset(shards, LoaderConfig(embodiments=("robot",), tasks=("place_box",)))
    assert len(robot) == 11 and int(robot[0]["index"]) == 60
    with pytest.raises(ConfigError, match="unknown task"):
        ShardDataset(shards, LoaderConfig(tasks=("fold_towel",)))
    with pytest.raises(ConfigError, match="no episodes"):
        ShardDataset(shards, LoaderConfig(embodiments=("human",), tasks=("place_box",)))


def test_the_first_episodes_of_each_task(shards: Path) -> None:
    episodes = pq.read_table(shards / "meta/episodes.parquet").to_pydict()
    order = {sid: i for i, sid in zip(episodes["episode_index"], episodes["session_id"], strict=True)}
    one = ShardDataset(shards, LoaderConfig(episodes_per_task=1))
    assert one.selected_episodes.tolist() == sorted([order["h-a"], order["h-c"], order["r-a"]])
    human = ShardDataset(
        shards, LoaderConfig(embodiments=("human",), tasks=("pick_cup",), episodes_per_task=2)
    )
    assert human.selected_episodes.tolist() == sorted([order["h-a"], order["h-b"]])
    with pytest.raises(ConfigError, match=r"fewer selected episodes for wipe_table \(1\)"):
        ShardDataset(shards, LoaderConfig(embodiments=("human",), episodes_per_task=2))


def test_stats_follow_the_selection_and_the_window_when_asked(shards: Path) -> None:
    full = ShardDataset(shards, LoaderConfig(embodiments=("human",)))
    assert full.stats["features"]["state"]["unified"]["count"] == 71  # shard stats by default
    own = ShardDataset(shards, LoaderConfig(embodiments=("human",), stats_source="selection"))
    assert (
        own.stats["features"]["state"]["unified"]["count"] == 52
        and "robot" not in own.stats["features"]["state"]
    )
    short = ShardDataset(
        shards, LoaderConfig(chunking=ChunkingConfig(action_horizon=4), embodiments=("robot",))
    )
    assert short.stats["action_horizon"] == 4 and short[0]["action"].shape == (4, 15)
    assert short.stats["features"]["state"]["unified"]["count"] == 71  # still over the whole dataset


def test_loaders_deliver_every_sample_once(shards: Path) -> None:
    ds = ShardDataset(shards, LoaderConfig())
    expected = ds[np.arange(len(ds))]
    threaded = list(ThreadedLoader(ds, batch_size=16, num_workers=2, shuffle=False))
    assert [len(b["index"]) for b in threaded] == [16, 16, 16, 16, 7]
    got = {k: torch.cat([b[k] for b in threaded]) for k in expected}
    for key in expected:
        torch.testing.assert_close(got[key], expected[key], rtol=0, atol=0)
    shuffled = torch.cat([b["index"] for b in ThreadedLoader(ds, batch_size=16, seed=1)])
    assert sorted(shuffled.tolist()) == list(range(71)) and shuffled.tolist() != list(range(71))
    for workers in (0, 1):
        loader = make_dataloader(ds, batch_size=32, num_workers=workers, shuffle=True, seed=3)
        batches = list(loader)
        index = torch.cat([b["index"] for b in batches])
        assert sorted(index.tolist()) == list(range(71))
        again = ds[batches[0]["index"].numpy()]
        torch.testing.assert_close(batches[0]["action"], again["action"])
        assert torch.equal(batches[0]["image"], again["image"])


def test_config_maps_from_params() -> None:
    config = from_mapping(
        LoaderConfig,
        {"pose": "absolute", "stats_scope": "per_embodiment", "tasks": ["a"], "cotrain_alpha": None},
        where="loader",
    )
    assert config.tasks == ("a",) and config.cotrain_alpha is None
    with pytest.raises(ConfigError, match="pose representation"):
        from_mapping(LoaderConfig, {"pose": "quaternion"}, where="loader")
    with pytest.raises(ConfigError):
        from_mapping(LoaderConfig, {"embodiments": ["cat"]}, where="loader")


def test_batch_buffers_are_reused_only_when_nothing_holds_them(shards: Path) -> None:
    ds = ShardDataset(shards, LoaderConfig())
    held = [ds[[i] * 8] for i in range(4)]  # four live batches: four distinct buffers
    view = held[0]["image"][0]  # a view keeps its buffer alive after the batch dict is gone
    del held[0]
    for _ in range(3):
        ds[[9] * 8]  # dropped at once: its buffer is recycled
    for i, batch in enumerate(held, start=1):
        assert torch.equal(batch["image"], ds[[i] * 8]["image"])
    assert torch.equal(view, ds[0]["image"])
    assert len({b["image"].data_ptr() for b in held} | {view.data_ptr()}) == 4


def test_other_format_versions_are_refused(shards: Path) -> None:
    info = json.loads((shards / "meta/info.json").read_text())
    info["format_version"] = DATASET_FORMAT_VERSION - 1
    (shards / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(SessionError, match=f"expected motiontrans-shards v{DATASET_FORMAT_VERSION}"):
        ShardDataset(shards)


def test_robot_episodes_of_excluded_tasks_stay_out(shards: Path) -> None:
    # r-b is the one robot episode of pick_cup (8 samples of 71); the human pick_cup takes stay in
    ds = ShardDataset(shards, LoaderConfig(exclude_robot_tasks=("pick_cup",)))
    episodes = pq.read_table(shards / "meta/episodes.parquet").to_pydict()
    kept = {episodes["session_id"][i] for i in ds.selected_episodes.tolist()}
    assert kept == {"h-a", "h-b", "h-c", "r-a"} and len(ds) == 71 - 8
    with pytest.raises(ConfigError, match=r"loader\.exclude_robot_tasks: unknown task\(s\) fold_towel"):
        ShardDataset(shards, LoaderConfig(exclude_robot_tasks=("fold_towel",)))
    with pytest.raises(ConfigError, match="no episodes"):
        ShardDataset(
            shards, LoaderConfig(embodiments=("robot",), exclude_robot_tasks=("pick_cup", "place_box"))
        )


def test_the_exclusion_is_left_out_of_mappings_at_its_default() -> None:
    from motiontrans.config import to_mapping

    assert "exclude_robot_tasks" not in to_mapping(LoaderConfig())  # checkpoints stay byte-identical
    assert to_mapping(LoaderConfig(exclude_robot_tasks=("a",)))["exclude_robot_tasks"] == ["a"]
    assert from_mapping(LoaderConfig, to_mapping(LoaderConfig()), where="loader") == LoaderConfig()
