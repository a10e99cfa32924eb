"""stats.json against a direct, loop-by-loop numpy computation."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from scipy.spatial.transform import Rotation

from motiontrans.dataset.schema import STATS_QUANTILES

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
            for q in STATS_QUANTILES:
                key = f"q{round(q * 100):02d}"
                np.testing.assert_allclose(got[key], np.quantile(values, q, axis=0), atol=1e-12)
    # counts: every frame once; action steps only inside the episode (71 frames, lengths 23,16,13,8,11)
    lengths = [23, 16, 13, 8, 11]
    assert stats["features"]["state"]["unified"]["count"] == 71
    assert stats["features"]["proprio_relative"]["unified"]["count"] == 71 * 2 - 5
    assert stats["features"]["action_relative"]["unified"]["count"] == sum(
        min(16, n - 1 - t) for n in lengths for t in range(n)
    )
