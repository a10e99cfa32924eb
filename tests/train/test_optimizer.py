"""The encoder's learning rate: scaled down for pretrained weights only."""

from __future__ import annotations

import pytest
import torch

from motiontrans.policy.model import DiffusionPolicy
from motiontrans.train.config import TrainConfig
from motiontrans.train.loop import _optimizer, encoder_lr
from tests.policy.conftest import TINY


@pytest.mark.parametrize(("pretrained", "expected"), [(True, 1e-4), (False, 1e-3)])
def test_encoder_lr_scale_applies_to_pretrained_weights_only(pretrained: bool, expected: float) -> None:
    config = TrainConfig(lr=1e-3, encoder_lr_scale=0.1)
    assert encoder_lr(config, pretrained) == pytest.approx(expected, rel=1e-12)
    torch.manual_seed(0)
    model = DiffusionPolicy(TINY, n_tasks=2, proprio_horizon=2, action_horizon=16)
    head, encoder = _optimizer(model, config, pretrained).param_groups
    assert head["base_lr"] == 1e-3
    assert encoder["base_lr"] == pytest.approx(expected, rel=1e-12)
    assert {id(p) for p in encoder["params"]} == {id(p) for p in model.encoder.parameters()}
