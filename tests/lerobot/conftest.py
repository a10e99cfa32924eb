"""Factories for the LeRobot tests: small shards (the dataset factories) and a small LeRobot v3.0
robot dataset written from the documented layout with pyarrow (LeRobot itself is not installed)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from scipy.spatial.transform import Rotation

from motiontrans.lerobot import layout as L
from motiontrans.lerobot.import_ import EE_NAMES, CameraInfo
from motiontrans.recording.schema import FRANKA_JOINTS, INSPIRE_JOINTS
from tests.dataset.conftest import (  # noqa: F401 - fixtures re-exported for these tests
    default_sessions,
    make_prepared,
    make_session,
    make_shards,
)

STATE_NAMES = [*FRANKA_JOINTS, *EE_NAMES, *INSPIRE_JOINTS]
ACTION_NAMES = [*EE_NAMES, *INSPIRE_JOINTS]
CAMERA = "observation.images.front"
ROBOT_FPS = 10
IMAGE_STRUCT = pa.struct([pa.field("bytes", pa.binary()), pa.field("path", pa.string())])


def robot_camera() -> CameraInfo:
    K = np.array([[40.0, 0.0, 16.0], [0.0, 40.0, 12.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [-2.2, 0.0, -1.57]).as_matrix()
    T[:3, 3] = [0.0, 0.4, 0.5]
    return CameraInfo(K, np.zeros(5), 32, 24, T)


def _image(i: int, episode: int, encoding: str) -> bytes:
    rng = np.random.default_rng(100 * episode + i)
    img = rng.integers(0, 255, (24, 32, 3), dtype=np.uint8)
    ok, buf = cv2.imencode(".jpg" if encoding == "jpeg" else ".png", img)
    assert ok
    return buf.tobytes()


def robot_episode(episode: int, n: int) -> dict[str, np.ndarray]:
    """(n, 20) states and (n, 13) actions of one smooth, deterministic episode (float64)."""
    rng = np.random.default_rng(episode)
    t = np.arange(n) / ROBOT_FPS
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]) + 0.1 * np.sin(t[:, None] + rng.uniform(0, 3, 7))
    position = np.array([0.45, 0.0, 0.3]) + 0.05 * np.sin(t[:, None] + rng.uniform(0, 3, 3))
    quat = Rotation.from_rotvec(
        np.pi * np.array([1.0, 0.0, 0.0]) + 0.1 * np.sin(t)[:, None] * [0, 1, 0]
    ).as_quat()
    hand = 0.5 + 0.3 * np.sin(t[:, None] + rng.uniform(0, 3, 6))
    state = np.concatenate([q, position, quat, hand], axis=1)
    action = np.concatenate([np.roll(position, -1, 0), np.roll(quat, -1, 0), np.roll(hand, -1, 0)], axis=1)
    return {"state": state, "action": action, "t": t}


def write_robot_dataset(
    root: Path,
    lengths: tuple[int, ...] = (6, 5),
    *,
    image_encoding: str = "jpeg",
    state_names: list[str] | None = None,
    codebase_version: str = L.CODEBASE_VERSION,
) -> dict[str, Any]:
    """A LeRobot v3.0 dataset of a Franka + Inspire hand, one data file; returns what it holds."""
    names = state_names if state_names is not None else STATE_NAMES
    tasks = ["Put the bread on the pad.", "Press the mouse."]
    columns: dict[str, list[Any]] = {
        k: [] for k in ("state", "action", "image", "t", "frame", "episode", "task")
    }
    episodes = []
    start = 0
    for e, n in enumerate(lengths):
        ep = robot_episode(e, n)
        columns["state"] += ep["state"][:, : len(names)].tolist()
        columns["action"] += ep["action"].tolist()
        columns["image"] += [{"bytes": _image(i, e, image_encoding), "path": None} for i in range(n)]
        columns["t"] += ep["t"].tolist()
        columns["frame"] += list(range(n))
        columns["episode"] += [e] * n
        columns["task"] += [e % 2] * n
        episodes.append(
            {
                "episode_index": e,
                "tasks": [tasks[e % 2]],
                "length": n,
                "data/chunk_index": 0,
                "data/file_index": 0,
                "dataset_from_index": start,
                "dataset_to_index": start + n,
                "meta/episodes/chunk_index": 0,
                "meta/episodes/file_index": 0,
            }
        )
        start += n
    total = start
    features = {
        "observation.state": {"dtype": "float64", "shape": [len(names)], "names": names},
        "action": {"dtype": "float64", "shape": [len(ACTION_NAMES)], "names": ACTION_NAMES},
        CAMERA: {"dtype": "image", "shape": [24, 32, 3], "names": list(L.IMAGE_NAMES)},
        **L.DEFAULT_FEATURES,
    }
    info = {
        "codebase_version": codebase_version,
        "robot_type": "franka_inspire",
        "total_episodes": len(lengths),
        "total_frames": total,
        "total_tasks": len(tasks),
        "chunks_size": L.DEFAULT_CHUNK_SIZE,
        "data_files_size_in_mb": L.DEFAULT_DATA_FILE_SIZE_IN_MB,
        "video_files_size_in_mb": L.DEFAULT_VIDEO_FILE_SIZE_IN_MB,
        "fps": ROBOT_FPS,
        "splits": {"train": f"0:{len(lengths)}"},
        "data_path": L.DEFAULT_DATA_PATH,
        "video_path": None,
        "features": features,
    }
    (root / "meta").mkdir(parents=True)
    (root / L.INFO_PATH).write_text(json.dumps(info, indent=4))
    pq.write_table(
        pa.table({"task_index": pa.array([0, 1], pa.int64()), "task": tasks}), root / L.DEFAULT_TASKS_PATH
    )
    (root / L.episodes_path(0, 0)).parent.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(episodes), root / L.episodes_path(0, 0))
    data = pa.table(
        {
            "observation.state": pa.array(columns["state"], pa.list_(pa.float64(), len(names))),
            "action": pa.array(columns["action"], pa.list_(pa.float64(), len(ACTION_NAMES))),
            CAMERA: pa.array(columns["image"], IMAGE_STRUCT),
            "timestamp": pa.array(columns["t"], pa.float32()),
            "frame_index": pa.array(columns["frame"], pa.int64()),
            "episode_index": pa.array(columns["episode"], pa.int64()),
            "index": pa.array(range(total), pa.int64()),
            "task_index": pa.array(columns["task"], pa.int64()),
        }
    )
    (root / L.data_path(0, 0)).parent.mkdir(parents=True)
    pq.write_table(data, root / L.data_path(0, 0))
    return {"columns": columns, "tasks": tasks, "lengths": lengths}


@pytest.fixture
def make_robot_dataset(tmp_path: Path) -> Callable[..., tuple[Path, dict[str, Any]]]:
    def make(name: str = "franka_demo", **kwargs: Any) -> tuple[Path, dict[str, Any]]:
        root = tmp_path / name
        return root, write_robot_dataset(root, **kwargs)

    return make
