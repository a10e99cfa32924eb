"""Overfit: a policy trained on ONE episode reproduces that episode's actions from its observations,
through ``Policy.from_checkpoint(dir).act(obs)`` with the raw run-time inputs (the camera frame from
the ingest store, the wrist poses and hand joints of the proprio history, the task name).

Tolerance, as the mean over every sample of the episode and every real (unpadded) step of its
T_A = 16 chunk: wrist position within 2.5 cm, wrist rotation within 15 degrees (geodesic angle),
hand joints within 0.25 rad (the largest of the 6 joints per step). Measured with this setup
(1500 steps, one core): 1.3 cm, 7.6 degrees, 0.12 rad; the same network untrained (its own initial
weights, same seed) is off by 9.3 cm, 120 degrees, 0.88 rad, and the test asserts that the untrained
errors are at least 3 times each tolerance, so a policy that learnt nothing cannot pass.

The setup is sized to about 30 s on one core: 32x32 shard images, a 16x16 encoder input and a
one-level U-Net (64 channels). A U-Net with resampling levels at these tiny widths learns the
identity part of the noise prediction far more slowly (measured: loss 0.24 vs 0.07 after 300 steps),
and the sampled chunk is only as good as the high-noise predictions, so it would need several times
the steps. Colour jitter is off (crops stay on): the test checks the pipeline, not the augmentation.
One episode of 80 raw robot frames gives 40 samples, so most chunks have few padded steps (padded
steps are masked out of the loss, and a chunk that is mostly padding samples poorly).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.dataset.prepare import prepare_session, write_prepared
from motiontrans.dataset.shards import ShardsConfig, build_shards
from motiontrans.policy.policy import Policy
from motiontrans.testing.dataset import textured_image, write_session
from motiontrans.train.config import TrainConfig
from motiontrans.train.loop import train
from tests.policy.conftest import SMALL, TINY
from tests.policy.helpers import raw_observation, write_random_checkpoint

POSITION_TOL_M = 0.025
ROTATION_TOL_DEG = 15.0
HAND_TOL_RAD = 0.25
UNTRAINED_FACTOR = 3.0

OVERFIT_POLICY = replace(TINY, down_dims=(64,), kernel_size=3, inference_steps=10)
OVERFIT = TrainConfig(
    policy=OVERFIT_POLICY,
    steps=1500,
    batch_size=16,
    lr=3e-3,
    warmup_steps=50,
    color_jitter=0.0,
    checkpoint_every=1500,
    num_workers=1,
)


@dataclass(frozen=True)
class Episode:
    shards: Path
    ingest: Path
    dataset: ShardDataset


@dataclass(frozen=True)
class ChunkErrors:
    position_m: float
    rotation_deg: float
    hand_rad: float


@pytest.fixture(scope="module")
def episode(tmp_path_factory: pytest.TempPathFactory) -> Episode:
    root = tmp_path_factory.mktemp("overfit")
    ingest, retarget = write_session(
        root / "ingest",
        root / "retarget",
        "r-one",
        kind="robot",
        task="place_box",
        n_frames=80,
        seed=0,
        image_fn=textured_image,
    )
    write_prepared(prepare_session(ingest, retarget, SMALL), root / "prepared" / "r-one")
    build_shards([root / "prepared" / "r-one"], root / "shards", ShardsConfig())
    return Episode(root / "shards", root / "ingest", ShardDataset(root / "shards", LoaderConfig()))


def chunk_errors(policy: Policy, episode: Episode) -> ChunkErrors:
    """Mean errors of ``act`` against the episode's recorded chunk, over all samples and real steps."""
    ds = episode.dataset
    positions, rotations, hands = [], [], []
    for sample in range(len(ds)):
        chunk = policy.act(raw_observation(ds, sample, episode.ingest))
        wanted = int(ds.sample_rows[sample]) + ds.config.chunking.action_offsets()
        real = wanted < int(ds.sample_episode_end[sample])  # padded steps are not the episode's
        truth, got = ds.T[wanted[real]], chunk.wrist_poses[real]
        positions.append(np.linalg.norm(got[:, :3, 3] - truth[:, :3, 3], axis=1))
        cos = (np.einsum("sij,sij->s", got[:, :3, :3], truth[:, :3, :3]) - 1.0) / 2.0
        rotations.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
        hands.append(np.abs(chunk.hand_joints[real] - ds.hand[wanted[real]]).max(axis=1))
    return ChunkErrors(
        position_m=float(np.concatenate(positions).mean()),
        rotation_deg=float(np.concatenate(rotations).mean()),
        hand_rad=float(np.concatenate(hands).mean()),
    )


@pytest.mark.slow
def test_a_policy_trained_on_one_episode_reproduces_its_actions(episode: Episode, tmp_path: Path) -> None:
    assert len(episode.dataset) == 40
    result = train(
        episode.shards, tmp_path / "model", OVERFIT, LoaderConfig(), SMALL.transform(), tmp_path / "state",
        progress=False,
    )  # fmt: skip
    assert result is not None
    trained = chunk_errors(Policy.from_checkpoint(tmp_path / "model", dataset=episode.shards), episode)
    # The run's own initial weights: train() seeds torch with OVERFIT.seed before building the model.
    untrained_dir = write_random_checkpoint(
        episode.dataset, OVERFIT_POLICY, tmp_path / "untrained", SMALL, seed=OVERFIT.seed
    )
    untrained = chunk_errors(Policy.from_checkpoint(untrained_dir), episode)

    assert trained.position_m < POSITION_TOL_M, (trained, untrained)
    assert trained.rotation_deg < ROTATION_TOL_DEG, (trained, untrained)
    assert trained.hand_rad < HAND_TOL_RAD, (trained, untrained)
    assert untrained.position_m > UNTRAINED_FACTOR * POSITION_TOL_M, untrained
    assert untrained.rotation_deg > UNTRAINED_FACTOR * ROTATION_TOL_DEG, untrained
    assert untrained.hand_rad > UNTRAINED_FACTOR * HAND_TOL_RAD, untrained
