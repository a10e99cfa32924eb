"""The held-out validation split: the last N episodes of each task, at least one kept for training."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from motiontrans.dataset.loader import LoaderConfig, ShardDataset, validation_split
from motiontrans.errors import ConfigError

# Episode order is session order: h-a 0, h-b 1, h-c 2, h-d 3 (pick_cup x3, wipe_table x1),
# r-a 4, r-b 5 (place_box x2).
SPLIT_SESSIONS = (
    ("h-a", "human", "pick_cup", 22),
    ("h-b", "human", "pick_cup", 20),
    ("h-c", "human", "pick_cup", 18),
    ("h-d", "human", "wipe_table", 16),
    ("r-a", "robot", "place_box", 21),
    ("r-b", "robot", "place_box", 18),
)


@pytest.fixture
def split_shards(make_shards: Callable[..., Path]) -> Path:
    return make_shards(SPLIT_SESSIONS)


def _sessions(dataset: ShardDataset, rows: np.ndarray) -> list[str]:
    return [dataset.episodes["session_id"][i] for i in rows]


@pytest.mark.parametrize(
    ("held_out", "shots", "train", "validation"),
    [
        (0, 0, ["h-a", "h-b", "h-c", "h-d", "r-a", "r-b"], []),
        (1, 0, ["h-a", "h-b", "h-d", "r-a"], ["h-c", "r-b"]),  # wipe_table: its only episode stays
        (2, 0, ["h-a", "h-d", "r-a"], ["h-b", "h-c", "r-b"]),  # place_box keeps one of its two
        (1, 1, ["h-a", "h-d", "r-a"], ["h-c", "r-b"]),  # the shots first, h-b is neither
        (1, 2, ["h-a", "h-b", "r-a", "r-b"], ["h-c"]),  # place_box has just its 2 shots
    ],
)
def test_the_last_episodes_of_each_task_are_held_out(
    split_shards: Path, held_out: int, shots: int, train: list[str], validation: list[str]
) -> None:
    tasks = ("pick_cup", "place_box") if shots == 2 else ()  # wipe_table has 1 < 2 episodes
    config = LoaderConfig(validation_episodes_per_task=held_out, episodes_per_task=shots, tasks=tasks)
    dataset = ShardDataset(split_shards, config)
    assert _sessions(dataset, dataset.selected_episodes) == train
    assert _sessions(dataset, dataset.held_out_episodes) == validation
    assert set(dataset.sample_episode) == set(dataset.selected_episodes)  # no held-out sample trains
    held = validation_split(dataset)
    if not validation:
        assert held is None
        return
    assert held is not None and _sessions(held, held.selected_episodes) == validation
    assert set(held.sample_episode) == set(held.held_out_episodes)
    assert len(held) + len(dataset) == sum(
        dataset.episodes["length"][i] for i in (*dataset.selected_episodes, *held.selected_episodes)
    )
    # the training normalisers: the model sees validation inputs as it sees training inputs
    assert held.action_normalizer is dataset.action_normalizer
    assert held.proprio_normalizer is dataset.proprio_normalizer


def test_the_split_uses_the_training_stats_and_rejects_an_empty_validation(split_shards: Path) -> None:
    config = LoaderConfig(validation_episodes_per_task=1, stats_source="selection")
    dataset = ShardDataset(split_shards, config)
    everything = ShardDataset(split_shards, LoaderConfig(stats_source="selection"))
    # stats over the training episodes only: the held-out ones change them
    assert not np.array_equal(dataset.action_normalizer.scale, everything.action_normalizer.scale)
    held = validation_split(dataset)
    assert held is not None and held.action_normalizer is dataset.action_normalizer
    with pytest.raises(ConfigError, match="no task of the selection has an episode to hold out"):
        ShardDataset(
            split_shards, LoaderConfig(validation_episodes_per_task=1, tasks=("wipe_table",)), "validation"
        )
    with pytest.raises(ValueError, match="validation_episodes_per_task"):
        LoaderConfig(validation_episodes_per_task=-1)
