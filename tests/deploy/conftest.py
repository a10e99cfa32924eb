"""Deployment tests: one tiny random checkpoint for the whole session (built with the dataset and
policy tests' factories), and a server on an OS-chosen loopback port."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from motiontrans.contract.types import Observation
from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.dataset.prepare import prepare_session, write_prepared
from motiontrans.dataset.shards import ShardsConfig, build_shards
from motiontrans.deploy.serve.local import LocalPolicy
from motiontrans.testing.dataset import textured_image, write_session
from tests.policy.conftest import SMALL, TINY
from tests.policy.helpers import write_random_checkpoint

SESSIONS = (("h-a", "human", "pick_cup", 24), ("r-a", "robot", "place_box", 20))


@pytest.fixture(scope="session")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("deploy_ckpt")
    prepared = []
    for i, (sid, kind, task, n) in enumerate(SESSIONS):
        ingest, retarget = write_session(
            root / "ingest",
            root / "retarget",
            sid,
            kind=kind,
            task=task,
            n_frames=n,
            seed=i,
            image_fn=textured_image,
        )
        out = root / "prepared" / sid
        write_prepared(prepare_session(ingest, retarget, SMALL), out)
        prepared.append(out)
    build_shards(prepared, root / "shards", ShardsConfig())
    dataset = ShardDataset(root / "shards", LoaderConfig())
    return write_random_checkpoint(dataset, TINY, root / "model", SMALL)


@pytest.fixture(scope="session")
def local_policy(checkpoint: Path) -> Iterator[LocalPolicy]:
    policy = LocalPolicy.from_checkpoint(checkpoint)
    yield policy
    policy.close()


def observation(seed: int = 0, task: str = "place_box", size: tuple[int, int] = (48, 64)) -> Observation:
    """A valid run-time observation for the tiny checkpoint (T_P = 2)."""
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[:, :3, 3] = [[0.1, 0.0, 0.5], [0.11, 0.0, 0.5]]
    return Observation(
        image=rng.integers(0, 256, (*size, 3), dtype=np.uint8),
        wrist_poses=poses,
        hand_joints=np.full((2, 6), 0.2),
        task=task,
        embodiment="robot",
    )
