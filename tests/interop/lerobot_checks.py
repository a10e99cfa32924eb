"""The LeRobot side of tests/interop/lerobot_interop.sh, run with the interop venv's python (LeRobot
installed there, not in the project's venv; pytest never collects tests/interop).

``python lerobot_checks.py load REPO_ID`` loads ``$HF_LEROBOT_HOME/REPO_ID`` with LeRobotDataset,
iterates frames and a DataLoader batch and checks that no policy input holds NaN;
``python lerobot_checks.py stats REPO_ID [EPISODES FRAMES]`` pools the dataset's per-episode stats
with LeRobot's own ``aggregate_stats`` (the call that refused the old export) and checks the result
(and the dataset's size, when given). Each prints one line and exits non-zero on a failure.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import pandas as pd
import torch
from lerobot.datasets.compute_stats import aggregate_stats
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.utils import DEFAULT_EPISODES_PATH

try:  # 0.5 onwards
    from lerobot.utils.feature_utils import dataset_to_policy_features
except ImportError:  # 0.4
    from lerobot.datasets.utils import dataset_to_policy_features

# LeRobot renumbers these in its edits and (0.7.1) leaves the per-episode stats of a split's later
# episodes at their old numbers and offsets them again in a merge, while recomputing stats.json: for
# them the pooled episode stats and stats.json part ways on any dataset, ours or LeRobot's own.
REINDEXED = frozenset({"episode_index", "index", "task_index"})
VIDEO_BACKEND = "pyav"  # torchcodec needs FFmpeg's shared libraries, which the venv may not find


def _dataset(repo_id: str) -> LeRobotDataset:
    return LeRobotDataset(repo_id, video_backend=VIDEO_BACKEND)


def check_load(repo_id: str) -> str:
    dataset = _dataset(repo_id)
    inputs = [
        key
        for key, feature in dataset_to_policy_features(dataset.meta.features).items()
        if feature.type.name in ("STATE", "ACTION")
    ]
    frames = [dataset[i] for i in (0, 1, len(dataset) // 2, len(dataset) - 1)]
    for frame in frames:
        for key in inputs:
            if not torch.isfinite(frame[key]).all():
                raise SystemExit(f"{repo_id}: frame {int(frame['index'])}: {key} is not finite")
    batch = next(iter(torch.utils.data.DataLoader(dataset, batch_size=4, shuffle=False)))
    camera = dataset.meta.camera_keys[0]
    shapes = {key: tuple(batch[key].shape) for key in (*inputs, camera)}
    return (
        f"load {repo_id}: {dataset.meta.total_episodes} episodes, {len(dataset)} frames, "
        f"policy inputs {sorted(inputs)}, batch {shapes}"
    )


def _episode_stats(dataset: LeRobotDataset) -> list[dict[str, dict[str, Any]]]:
    """Every episode's stats the way dataset_tools reads them: its row of the episodes parquet
    through pandas, ``stats/<feature>/<stat>`` columns, camera stats back to (3, 1, 1)."""
    out = []
    for e in range(dataset.meta.total_episodes):
        meta = dataset.meta.episodes[e]
        path = dataset.root / DEFAULT_EPISODES_PATH.format(
            chunk_index=meta["meta/episodes/chunk_index"], file_index=meta["meta/episodes/file_index"]
        )
        df = pd.read_parquet(path)
        row = df[df["episode_index"] == e].iloc[0].to_dict()
        stats: dict[str, dict[str, Any]] = {}
        for key, value in row.items():
            parts = key.split("/")
            if parts[0] != "stats" or len(parts) != 3:
                continue
            _, feature, stat = parts
            if dataset.meta.features[feature]["dtype"] in ("image", "video") and stat != "count":
                value = np.array([np.ravel(np.stack(list(v)))[0] for v in value], dtype=np.float64)
                value = value.reshape(3, 1, 1)
            stats.setdefault(feature, {})[stat] = value
        out.append(stats)
    return out


def check_stats(repo_id: str, episodes: int | None = None, frames: int | None = None) -> str:
    dataset = _dataset(repo_id)
    size = (dataset.meta.total_episodes, dataset.meta.total_frames)
    if episodes is not None and size != (episodes, frames):
        raise SystemExit(
            f"{repo_id}: {dataset.meta.total_episodes} episodes, {dataset.meta.total_frames} frames; "
            f"expected {episodes}, {frames}"
        )
    pooled = aggregate_stats(_episode_stats(dataset))
    for feature, stats in pooled.items():
        if int(stats["count"][0]) != dataset.meta.total_frames:
            raise SystemExit(f"{repo_id}: {feature} count {stats['count']} != {dataset.meta.total_frames}")
        for name, value in stats.items():
            if not np.isfinite(value).all():
                raise SystemExit(f"{repo_id}: aggregate_stats {feature}/{name} is not finite")
        if feature in REINDEXED:
            continue
        written = dataset.meta.stats[feature]
        if not np.allclose(written["mean"], stats["mean"], rtol=1e-6, atol=1e-9):
            raise SystemExit(f"{repo_id}: meta/stats.json {feature} mean is not the pooled mean")
    frames_seen = dataset.meta.total_frames
    return f"aggregate_stats {repo_id}: {len(pooled)} features over {frames_seen} frames, finite"


if __name__ == "__main__":
    command, repo = sys.argv[1], sys.argv[2]
    if command == "load":
        print(check_load(repo))
    elif command == "stats":
        sizes = [int(v) for v in sys.argv[3:5]]
        print(check_stats(repo, *sizes) if sizes else check_stats(repo))
    else:
        raise SystemExit(f"unknown command {command!r}")
