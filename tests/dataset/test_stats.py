"""stats.json against a direct, loop-by-loop numpy computation."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from scipy.spatial.transform import Rotation

T_P, T_A, START = 2, 16, 1


def state_of(T: np.ndarray, hand: np.ndarray) -> np.ndarray:
    return np.concatenate([T[:3, 3], T[0, :3], T[1, :3], hand])


def direct_values(root: Path) -> dict[str, dict[str, np.ndarray]]:
    frames = pq.read_table(root / "data/frames.parquet").to_pydict()
    episodes = pq.read_table(root / "meta/episodes.parquet").to_pydict()
    state = np.asarray(frames["state"])
    values: dict[str, dict[str, list]] = {}
    for s, e, emb in zip(
        episodes["dataset_from_index"], episodes["dataset_to_index"], episodes["embodiment"], strict=True
    ):
        # rebuild the poses from position + quaternion; invert with a general matrix inverse
        poses = []
        for i in range(s, e):
            T = np.eye(4)
            T[:3, :3] = Rotation.from_quat(frames["wrist_quat_xyzw"][i]).as_matrix()
            T[:3, 3] = frames["wrist_position"][i]
            poses.append(T)
        hand = np.asarray(frames["hand_joints"][s:e])
        for scope in ("unified", emb):
            v = values.setdefault(
                scope, {"state": [], "proprio_relative": [], "action_absolute": [], "action_relative": []}
            )
            v["state"].extend(state[s:e])
            for t in range(e - s):
                inv = np.linalg.inv(poses[t])
                for h in range(-(T_P - 1), 1):
                    if t + h >= 0:
                        v["proprio_relative"].append(state_of(inv @ poses[t + h], hand[t + h]))
                for k in range(START, START + T_A):
                    if t + k < e - s:
                        v["action_relative"].append(state_of(inv @ poses[t + k], hand[t + k]))
                        v["action_absolute"].append(state[s + t + k])
    return {scope: {k: np.asarray(x) for k, x in v.items()} for scope, v in values.items()}


def test_stats_match_a_direct_computation(make_shards: Callable[..., Path]) -> None:
    root = make_shards()
    stats = json.loads((root / "meta/stats.json").read_text())
    assert (stats["proprio_horizon"], stats["action_horizon"], stats["action_start"]) == (T_P, T_A, START)
    direct = direct_values(root)
    assert set(stats["features"]["state"]) == {"unified", "human", "robot"}
    for scope, features in direct.items():
        for name, values in features.items():
            got = stats["features"][name][scope]
            assert got["count"] == len(values)
            np.testing.assert_allclose(got["mean"], values.mean(axis=0), atol=1e-12)
            np.testing.assert_allclose(got["std"], values.std(axis=0), atol=1e-12)
            np.testing.assert_allclose(got["min"], values.min(axis=0), atol=1e-12)
            np.testing.assert_allclose(got["max"], values.max(axis=0), atol=1e-12)
            # quantiles do not merge from per-episode sums: format 2 has none
            assert set(got) == {"count", "mean", "std", "min", "max"}
    # counts: every frame once; action steps only inside the episode (71 frames, lengths 23,16,13,8,11)
    lengths = [23, 16, 13, 8, 11]
    assert stats["features"]["state"]["unified"]["count"] == 71
    assert stats["features"]["proprio_relative"]["unified"]["count"] == 71 * 2 - 5
    assert stats["features"]["action_relative"]["unified"]["count"] == sum(
        min(16, n - 1 - t) for n in lengths for t in range(n)
    )


def test_merged_stats_are_exact_and_independent_of_the_episode_order() -> None:
    from motiontrans.dataset.chunking import ChunkingConfig
    from motiontrans.dataset.stats import _merge, episode_sums, merge_sums

    rng = np.random.default_rng(7)
    chunking = ChunkingConfig(T_P, T_A, START)
    parts = []
    for i, n in enumerate((5, 1, 17, 9, 30, 2)):
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, 3] = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-3, 4)
        parts.append(("human" if i % 2 else "robot", episode_sums(T, rng.normal(size=(n, 6)), chunking)))
    merged = merge_sums(parts, chunking)
    for order in (parts[::-1], parts[2:] + parts[:2], sorted(parts, key=lambda p: p[1]["state"]["sum"][0])):
        assert merge_sums(order, chunking) == merged  # equal floats, not close ones
    # a one-episode "merge" is that episode's own statistics
    one = _merge([parts[0][1]["state"]])
    assert one["count"] == 5 and one["min"] == parts[0][1]["state"]["min"]
    # large offsets do not wreck the spread: 1e8 + 1e-3 noise (a raw sum of squares would give a
    # variance of about +-1 for 1e-6; the centred sums keep the float64 limit of ~1e-5 relative)
    values = 1e8 + rng.normal(size=(40, 15)) * 1e-3
    halves = [
        {
            "count": 20,
            "sum": v.sum(0).tolist(),
            "m2": ((v - v.mean(0)) ** 2).sum(0).tolist(),
            "min": v.min(0).tolist(),
            "max": v.max(0).tolist(),
        }
        for v in (values[:20], values[20:])
    ]
    np.testing.assert_allclose(_merge(halves)["std"], values.std(axis=0), rtol=1e-3)
