"""The keypoint encoder (spatial softmax) and clean-chunk prediction."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from motiontrans.dataset.loader import ShardDataset
from motiontrans.policy.config import PolicyConfig
from motiontrans.policy.encoders import ENCODERS, KeypointCNN, SpatialSoftmax
from motiontrans.policy.policy import build_model
from tests.policy.conftest import TINY


def test_spatial_softmax_finds_a_peak_exactly() -> None:
    pool = SpatialSoftmax(channels=1, keypoints=1, height=3, width=5)
    with torch.no_grad():
        pool.heat.weight.fill_(1.0)
        pool.heat.bias.zero_()
    x = torch.full((1, 1, 3, 5), -1e4)
    x[0, 0, 2, 1] = 0.0  # row 2 of 3 (y = +1), column 1 of 5 (x = -0.5)
    assert pool(x).tolist() == [[-0.5, 1.0]]
    uniform = pool(torch.zeros(1, 1, 3, 5))  # no peak: the centre of the map
    assert torch.allclose(uniform, torch.zeros(1, 2), atol=1e-7)


def test_keypoints_move_with_the_image() -> None:
    """Where a feature is, not only whether: the same blob at two places gives other keypoints
    (a global average pool of a translation-equivariant CNN would give nearly the same)."""
    torch.manual_seed(0)
    net = KeypointCNN((8, 8), keypoints=4, image_size=32, out_features=8)
    left, right = torch.zeros(1, 3, 32, 32), torch.zeros(1, 3, 32, 32)
    left[..., 14:18, 8:12] = 1.0  # the same blob, 8 px apart (away from the zero padding)
    right[..., 14:18, 16:20] = 1.0
    features = [net.body(image) for image in (left, right)]
    pooled_change = (features[1].mean(dim=(2, 3)) - features[0].mean(dim=(2, 3))).abs().max()
    keypoint_change = (net.pool(features[1]) - net.pool(features[0])).abs().max()
    assert pooled_change < 1e-5  # the average pool cannot tell the two apart
    assert keypoint_change > 0.05  # the keypoints can


def test_keypoint_cnn_keeps_a_finer_last_map() -> None:
    net = KeypointCNN((8, 16, 16), keypoints=6, image_size=64, out_features=10)
    assert net.pool.coords.shape == (16 * 16, 2)  # 64 -> 32 -> 16 -> 16 (last stage stride 1)
    assert net(torch.zeros(2, 3, 64, 64)).shape == (2, 10)
    assert "keypoint_cnn" in ENCODERS


@pytest.mark.parametrize("prediction", ["epsilon", "sample"])
def test_the_loss_target_follows_the_prediction_type(colour_dataset: ShardDataset, prediction: str) -> None:
    config = dataclasses.replace(TINY, encoder="keypoint_cnn", keypoints=4, prediction=prediction)
    torch.manual_seed(0)
    model = build_model(config, colour_dataset.config, n_tasks=len(colour_dataset.tasks["task_name"]))
    batch = colour_dataset[np.arange(4)]
    # A U-Net that returns zeros: the loss is then the mean square of its target.
    model.unet.forward = lambda x, steps, cond: torch.zeros_like(x)  # type: ignore[method-assign]
    generator = torch.Generator().manual_seed(0)
    loss = model.loss(batch, generator)
    generator = torch.Generator().manual_seed(0)
    model.condition(batch, generator)  # the same draws, in the same order, as loss() makes
    noise = torch.randn(batch["action"].shape, generator=generator)
    target = batch["action"] if prediction == "sample" else noise
    keep = (~batch["action_is_pad"]).float()
    per_sample = (target.pow(2).mean(-1) * keep).sum(1) / keep.sum(1).clamp(min=1.0)
    assert loss.item() == pytest.approx((batch["weight"] * per_sample).mean().item(), rel=1e-6)
    assert model.train_scheduler.config.prediction_type == prediction
    assert model.inference_scheduler.config.prediction_type == prediction


def test_unknown_prediction_type_is_refused() -> None:
    with pytest.raises(ValueError, match="prediction"):
        PolicyConfig(prediction="v_prediction")  # type: ignore[arg-type]
