"""The policy: shapes, the shared transform path (bit for bit against the loader), the weighted
loss, and checkpoints that fail with one line naming the file."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.dataset.poses import state_from_pose
from motiontrans.errors import ConfigError, SessionError
from motiontrans.policy.checkpoint import EMA_WEIGHTS_FILE, METADATA_FILE, WEIGHTS_FILE
from motiontrans.policy.config import PolicyConfig
from motiontrans.policy.model import weighted_masked_mse
from motiontrans.policy.policy import Policy, build_model
from motiontrans.policy.unet1d import ConditionalUnet1D
from tests.policy.conftest import SMALL, TINY
from tests.policy.helpers import raw_observation, write_random_checkpoint


def test_unet_keeps_the_chunk_shape() -> None:
    torch.manual_seed(0)
    unet = ConditionalUnet1D(15, 12, down_dims=(16, 32, 64), step_embedding_dim=16)
    x = torch.randn(3, 16, 15)
    out = unet(x, torch.tensor([0, 5, 9]), torch.randn(3, 12))
    assert out.shape == x.shape
    with pytest.raises(ValueError, match="divisible"):
        unet(torch.randn(1, 10, 15), torch.tensor([0]), torch.randn(1, 12))


def test_model_shapes_and_loss(colour_dataset: ShardDataset) -> None:
    torch.manual_seed(0)
    model = build_model(TINY, colour_dataset.config, n_tasks=len(colour_dataset.tasks["task_name"]))
    batch = colour_dataset[np.arange(4)]
    cond = model.condition(batch)
    assert cond.shape == (4, TINY.image_features + TINY.proprio_features + TINY.task_embedding_dim)
    loss = model.loss(batch, torch.Generator().manual_seed(0), jitter=0.2)
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    assert all(p.grad is not None for p in model.parameters())
    chunk = model.sample(batch, torch.Generator().manual_seed(0))
    assert chunk.shape == (4, 16, 15)


def test_weighted_loss_on_a_hand_made_batch() -> None:
    pred = torch.zeros(2, 4, 3)
    target = torch.zeros(2, 4, 3)
    target[0, :, :] = 1.0  # sample 0: error 1 on every step
    target[0, 3, :] = 100.0  # ... but its last step is padded
    target[1, 0, 0] = 3.0  # sample 1: one value off by 3 -> step mse 3, mean over 4 steps 0.75
    is_pad = torch.tensor([[False, False, False, True], [False, False, False, False]])
    weight = torch.tensor([0.5, 2.0])
    loss = weighted_masked_mse(pred, target, is_pad, weight)
    assert loss.item() == pytest.approx((0.5 * 1.0 + 2.0 * 0.75) / 2)
    all_pad = torch.ones(2, 4, dtype=torch.bool)
    assert weighted_masked_mse(pred, target, all_pad, weight).item() == 0.0


@pytest.mark.parametrize("sample", [0, 7, -3])
def test_act_inputs_are_the_loaders_tensors_bit_for_bit(
    colour_dataset: ShardDataset, tmp_path: Path, sample: int
) -> None:
    sample = sample % len(colour_dataset)
    ckpt = write_random_checkpoint(colour_dataset, TINY, tmp_path / "model", SMALL)
    policy = Policy.from_checkpoint(ckpt, dataset=colour_dataset.root)
    got = policy.inputs(raw_observation(colour_dataset, sample, tmp_path / "ingest"))
    want = colour_dataset[sample]
    for key in ("image", "proprio", "task_index", "embodiment"):
        assert got[key][0].dtype == want[key].dtype, key
        assert torch.equal(got[key][0], want[key]), key
    assert want["image"].float().std() > 1  # colour frames, not flat


def test_act_output_path_inverts_the_loaders_actions(colour_dataset: ShardDataset, tmp_path: Path) -> None:
    ckpt = write_random_checkpoint(colour_dataset, TINY, tmp_path / "model", SMALL)
    policy = Policy.from_checkpoint(ckpt)
    sample = 5
    low = colour_dataset.get_lowdim(np.asarray([sample]))
    row = int(colour_dataset.sample_rows[sample])
    chunk = policy.transform.actions(
        low["action"][0].astype(np.float64), colour_dataset.T[row], int(low["embodiment"][0])
    )
    end = int(colour_dataset.sample_episode_end[sample])
    rows = np.clip(row + colour_dataset.config.chunking.action_offsets(), None, end - 1)
    want = state_from_pose(colour_dataset.T[rows], colour_dataset.hand[rows])
    # float32 normalised actions: the inverse is exact up to float32 rounding
    np.testing.assert_allclose(chunk.states, want, atol=1e-5)
    np.testing.assert_allclose(
        chunk.wrist_poses[:, :3, :3] @ chunk.wrist_poses[:, :3, :3].transpose(0, 2, 1),
        np.broadcast_to(np.eye(3), (16, 3, 3)),
        atol=1e-9,
    )


def test_act_returns_an_absolute_chunk(colour_dataset: ShardDataset, tmp_path: Path) -> None:
    ckpt = write_random_checkpoint(colour_dataset, TINY, tmp_path / "model", SMALL)
    obs = raw_observation(colour_dataset, 3, tmp_path / "ingest")
    first = Policy.from_checkpoint(ckpt, seed=1).act(obs)
    again = Policy.from_checkpoint(ckpt, seed=1).act(obs)
    assert first.wrist_poses.shape == (16, 4, 4) and first.hand_joints.shape == (16, 6)
    np.testing.assert_array_equal(first.states, again.states)  # deterministic for a seed
    with pytest.raises(ConfigError, match="unknown task 'fly'"):
        Policy.from_checkpoint(ckpt).act(
            type(obs)(obs.image, obs.wrist_poses, obs.hand_joints, task="fly", embodiment="robot")
        )


def _one_line(exc: pytest.ExceptionInfo[SessionError], path: Path) -> None:
    message = str(exc.value)
    assert "\n" not in message and str(path) in message


def test_bad_checkpoints_are_one_line_errors_naming_the_file(
    colour_dataset: ShardDataset, tmp_path: Path
) -> None:
    ckpt = write_random_checkpoint(colour_dataset, TINY, tmp_path / "model", SMALL)
    ema = ckpt / EMA_WEIGHTS_FILE
    data = ema.read_bytes()
    ema.write_bytes(data[: len(data) // 2])  # truncated
    with pytest.raises(SessionError, match="corrupt or truncated") as exc:
        Policy.from_checkpoint(ckpt)
    _one_line(exc, ema)
    ema.write_bytes(b"\x00" * 7)
    with pytest.raises(SessionError, match="corrupt or truncated") as exc:
        Policy.from_checkpoint(ckpt)
    _one_line(exc, ema)
    Policy.from_checkpoint(ckpt, ema=False)  # the raw weights are still fine

    (ckpt / WEIGHTS_FILE).unlink()
    with pytest.raises(SessionError, match="missing") as exc:
        Policy.from_checkpoint(ckpt, ema=False)
    _one_line(exc, ckpt / WEIGHTS_FILE)

    meta_path = ckpt / METADATA_FILE
    meta = json.loads(meta_path.read_text())
    for change, match in (
        ({"format_version": 99}, "expected motiontrans-policy v1"),
        ({"dataset": {**meta["dataset"], "format_version": 0}}, "dataset format v0"),
    ):
        meta_path.write_text(json.dumps({**meta, **change}))
        with pytest.raises(SessionError, match=match) as exc:
            Policy.from_checkpoint(ckpt)
        _one_line(exc, meta_path)
    meta_path.write_text(json.dumps(meta)[:100])
    with pytest.raises(SessionError, match="corrupt or truncated JSON") as exc:
        Policy.from_checkpoint(ckpt)
    _one_line(exc, meta_path)


def test_a_checkpoint_of_another_dataset_or_model_is_refused(
    colour_dataset: ShardDataset, tmp_path: Path, make_shards
) -> None:
    ckpt = write_random_checkpoint(colour_dataset, TINY, tmp_path / "model", SMALL)
    other = make_shards()
    with pytest.raises(SessionError, match="trained on dataset") as exc:
        Policy.from_checkpoint(ckpt, dataset=other)
    _one_line(exc, ckpt / METADATA_FILE)
    wider = write_random_checkpoint(
        colour_dataset, PolicyConfig(**{**TINY.__dict__, "image_features": 8}), tmp_path / "wider", SMALL
    )
    (ckpt / EMA_WEIGHTS_FILE).write_bytes((wider / EMA_WEIGHTS_FILE).read_bytes())
    with pytest.raises(SessionError, match="do not fit the model") as exc:
        Policy.from_checkpoint(ckpt)
    _one_line(exc, ckpt / EMA_WEIGHTS_FILE)


def test_dinov2_without_transformers_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "transformers", None)  # as if it were not installed
    config = PolicyConfig(encoder="dinov2_small", image_size=28)
    with pytest.raises(ConfigError, match="needs the 'transformers' package"):
        build_model(config, LoaderConfig(), n_tasks=2)
    with pytest.raises(ConfigError, match="unknown image encoder 'vit_huge'"):
        PolicyConfig(encoder="vit_huge")
