"""Shared helpers of the policy and training tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pyarrow.parquet as pq
import torch

from motiontrans.contract.types import Observation
from motiontrans.dataset.images import decode_bgr
from motiontrans.dataset.loader import ShardDataset
from motiontrans.dataset.prepare import PrepareConfig
from motiontrans.dataset.schema import EPISODES_FILE, FRAMES_FILE
from motiontrans.io import atomic_dir
from motiontrans.policy.checkpoint import write_policy_files
from motiontrans.policy.config import PolicyConfig
from motiontrans.policy.policy import build_model, policy_metadata


def raw_observation(dataset: ShardDataset, sample: int, ingest_root: Path) -> Observation:
    """The run-time inputs of one training sample: its raw camera frame (from the ingest store,
    RGB), its wrist poses and hand joints over the proprio history, its task."""
    rows = pq.read_table(dataset.root / FRAMES_FILE, columns=["source_frame_index", "episode_index"])
    episodes = pq.read_table(dataset.root / EPISODES_FILE).to_pydict()
    row = int(dataset.sample_rows[sample])
    episode = int(rows.column("episode_index")[row].as_py())
    source_frame = int(rows.column("source_frame_index")[row].as_py())
    session = episodes["session_id"][episodes["episode_index"].index(episode)]
    images = pq.read_table(ingest_root / session / "images.parquet").to_pydict()
    jpeg = images["jpeg"][images["image_index"].index(source_frame)]
    lo = int(dataset.sample_episode_start[sample])
    hist = np.clip(row + dataset.config.chunking.history_offsets(), lo, None)
    task_index = int(dataset.sample_task[sample])
    return Observation(
        image=cv2.cvtColor(decode_bgr(jpeg), cv2.COLOR_BGR2RGB),
        wrist_poses=dataset.T[hist],
        hand_joints=dataset.hand[hist],
        task=dataset.tasks["task_name"][dataset.tasks["task_index"].index(task_index)],
        embodiment=episodes["embodiment"][episodes["episode_index"].index(episode)],
    )


def write_random_checkpoint(
    dataset: ShardDataset, config: PolicyConfig, out: Path, prepare: PrepareConfig, seed: int = 0
) -> Path:
    torch.manual_seed(seed)
    model = build_model(config, dataset.config, len(dataset.tasks["task_name"]))
    meta = policy_metadata(dataset, config, prepare.transform(), pretrained=model.pretrained)
    with atomic_dir(out) as tmp:
        write_policy_files(tmp, model.state_dict(), model.state_dict(), meta)
    return out
